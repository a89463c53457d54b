"""The planner's DAgger labels (hiker_jax.planner_dagger, hiker_jax.oracle; its timeout: test_hierarchy)."""
import dataclasses

import jax
import numpy as np
import pytest

from envs.lab.observation import OBS_LAYOUT
from hiker_jax import configs, evaluation, hierarchy, planner_dagger

HOME = OBS_LAYOUT["home"].start  # distance from the gripper to its start


@pytest.fixture(scope="module")
def case2():
    """Case 2 (Push, then the button), shipped HIKER skills: episode 0 driven by the oracle,
    episode 1 by the shipped planner."""
    h = evaluation.load_method("hiker")
    return planner_dagger.label_hierarchy(h, cases=(2,), episodes=2, noise_cm=0.0, seed=3, oracle_fraction=0.5,
                                          progress=lambda line: None)


def test_labels_keep_the_finishing_skill_until_the_grip_is_home(case2):
    starts = np.flatnonzero(case2["episode_start"])
    rows = slice(starts[0], starts[1])  # the oracle-driven episode
    label, pointer, obs = case2["manip"][rows], case2["subtask"][rows], case2["obs"][rows].astype(np.float32)
    assert label[0] == pointer[0] == 6
    moved = int(np.argmax(pointer == 7))
    assert moved > 0 and np.all(label[:moved] == 6)  # manipulation 6's skill acts until it is done
    handover = moved + int(np.argmax(label[moved:] == 7))
    assert handover > moved and np.all(label[moved:handover] == 6)  # ... and on through its return
    assert np.all(label[handover:] == 7)  # then the button's skill, to the end
    assert obs[handover, HOME] <= 0.10 + 1e-3 < obs[moved:handover - 1, HOME].min()  # the return radius


def test_the_file_trains_the_planner_on_the_labels_chains(case2, tmp_path):
    from envs.lab import demos as lab_demos

    path = str(tmp_path / "pd.npz")
    lab_demos.save(path, case2)
    config = dataclasses.replace(configs.get("planner"), demos=path)
    loaded = hierarchy.load_planner_demos(config)
    chain = np.where(case2["manip"] % 2 == 1, 1, 2)
    np.testing.assert_array_equal(loaded.actions[:, 0], np.where(chain == 1, 1.0, -1.0))
    meta = lab_demos.load(path).meta["planner_dagger"]
    assert meta["oracle_fraction"] == 0.5 and meta["cases"]["2"]["oracle_success"] == 1.0
    assert 0.0 <= meta["cases"]["2"]["agreement"] <= 1.0


def test_oracle_driven_steps_execute_the_labelled_skill(case2):
    h = evaluation.load_method("hiker")
    rows = slice(0, int(np.flatnonzero(case2["episode_start"])[1]))
    obs = jax.numpy.asarray(case2["obs"][rows].astype(np.float32))
    chain = np.where(case2["manip"][rows] % 2 == 1, 0, 1)
    each = np.clip(np.stack([np.asarray(s.mean(obs)) for s in h.skills], axis=1), -1, 1)
    # (obs is stored in float16)
    np.testing.assert_allclose(case2["actions"][rows], each[np.arange(len(chain)), chain], atol=2e-2)
    assert np.abs(each[:, 0] - each[:, 1]).max() > 0.5  # the other skill would act otherwise


def test_cli_errors_name_the_problem(capsys):
    for args, named in ((["--checkpoint", "no/dir"], "no/dir: no such directory"),
                        (["--cases", "9"], "cases [9] invalid; give one or more of 1..7"),
                        (["--with", "nothere.npz"], "demonstration file 'nothere.npz' does not exist"),
                        (["--oracle-fraction", "2"], "oracle_fraction (2.0) in [0, 1]"),
                        (["--handover-timeout", "-1"], "--handover-timeout must be >= 0, got -1")):
        with pytest.raises(SystemExit):
            planner_dagger.main(args + ["--out", "x.npz"])
        # the message line (the usage lines above it name every flag)
        assert named in capsys.readouterr().err.strip().splitlines()[-1]
