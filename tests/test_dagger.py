"""DAgger labels (hiker_jax.dagger): the learner's policy drives, the expert labels."""
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv, demos as lab_demos
from envs.lab.experts import scripted_policy
from envs.lab.experts_rollout import make_rollout
from envs.lab.observation import OBS_LAYOUT
from hiker_jax import dagger


@dataclasses.dataclass(frozen=True, eq=False)
class IdlePolicy:
    """A learner that never moves."""

    source: str = "idle"
    step: int = 0

    def mean(self, obs):
        return jnp.zeros(obs.shape[:-1] + (4,))


@pytest.fixture(scope="module")
def env():
    return LabEnv(subtasks=(7,), noise_cm=0.0, backend="mujoco", nthread=1)


@pytest.fixture(scope="module")
def idle_labels():
    return dagger.label_rollouts(IdlePolicy(), subtasks=(7,), episodes=2, noise_cm=0.0, seed=3, nthread=1)


def test_the_driver_acts_and_the_expert_labels(env):
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    idle = jax.device_get(make_rollout(env, scripted_policy(env), steps=12, record=True,
                                       driver=lambda obs, a: jnp.zeros_like(a))(keys))
    expert = jax.device_get(make_rollout(env, scripted_policy(env), steps=12, record=True)(keys))
    for k in ("obs", "action"):
        np.testing.assert_array_equal(idle[k][0], expert[k][0])
    # the expert's hand moves, the idle one stays
    b = OBS_LAYOUT["button"].start
    moved = lambda out: np.abs(np.diff(out["obs"][[0, -1], :, b:b + 3], axis=0)).max()  # noqa: E731
    assert moved(idle) < 1e-3 < moved(expert)
    assert np.abs(idle["action"][1:]).max() > 0.1  # labels still say go


def test_every_learner_episode_is_kept_with_expert_labels(env, idle_labels):
    meta = json.loads(str(idle_labels["meta_json"]))
    assert meta["dagger"]["learner_success"] == {"7": 0.0}  # idle never presses it
    assert idle_labels["obs"].shape[0] == 2 * env.max_steps  # failures run to the cap
    assert int(idle_labels["episode_start"].sum()) == 2 and idle_labels["episode_start"][env.max_steps]
    assert set(idle_labels["manip"].tolist()) == {7} and set(idle_labels["chain"].tolist()) == {1}
    first = jax.device_get(make_rollout(env, scripted_policy(env), steps=1, record=True)(
        jax.random.split(jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(3), 7), 0), 2)))
    np.testing.assert_allclose(idle_labels["actions"][[0, env.max_steps]], first["action"][0], atol=1e-6)


def test_merged_file_loads_with_the_expert_rows_first(idle_labels, tmp_path):
    expert = lab_demos.load(lab_demos.default_path("chain1"))
    path = str(tmp_path / "dagger.npz")
    lab_demos.save(path, dagger.merge([expert], idle_labels))
    merged = lab_demos.load(path)
    n = expert.obs.shape[0]
    assert merged.obs.shape[0] == n + idle_labels["obs"].shape[0]
    np.testing.assert_array_equal(merged.actions[:n], expert.actions)
    np.testing.assert_array_equal(merged.actions[n:], idle_labels["actions"])
    assert merged.meta["merged_first"][0]["num_steps"] == n and merged.meta["dagger"]["policy"] == "idle"


def test_cli_errors_name_the_problem(capsys):
    skill = ["--policy", "hiker_jax/checkpoints/hiker/skill2"]
    for args, named in ((["--policy", "no/dir"], "no/dir: no such directory"),
                        (skill + ["--episodes", "0"], "--episodes must be >= 1, got 0"),
                        (skill + ["--start-bank", "nb.npz"], "start bank 'nb.npz' not found")):
        with pytest.raises(SystemExit):
            dagger.main(args + ["--out", "x.npz"])
        # the message line (usage lines above it)
        assert named in capsys.readouterr().err.strip().splitlines()[-1]


def test_label_gap_is_measured_against_the_learners_own_actions(idle_labels):
    """The idle learner acts 0: the gap is the labels' mean square."""
    meta = json.loads(str(idle_labels["meta_json"]))
    expected = np.mean(np.square(np.clip(idle_labels["actions"], -1, 1)), axis=0)
    np.testing.assert_allclose(meta["dagger"]["label_mse"]["7"], expected, rtol=1e-3, atol=1e-5)
