"""Skill evaluation (hiker_jax.skill_eval): exact episode counts per manipulation, the same
numbers from a run directory's export as from the policy in memory, clear CLI errors."""
import jax
import pytest

from hiker_jax import configs, policy_io, skill_eval
from hiker_jax.rl import normalize


@pytest.fixture(scope="module")
def policy():
    config = configs.with_overrides(configs.get("skill1"), {"hidden": (8,)})
    stats = normalize.init(52)
    return policy_io.init_policy(config, 52, 4, jax.random.PRNGKey(0), obs_stats=stats)


def _last_error_line(capsys) -> str:
    """The message of an argparse error (its usage lines above name every flag)."""
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_counts_and_export_round_trip(policy, tmp_path):
    cells = skill_eval.evaluate_skill(policy, (1, 7), 0.5, episodes=3, backend="mujoco", max_decisions=6)
    assert cells[1]["episodes"] == 3 and cells[7]["episodes"] == 3
    # the shipped skill model 1 presses the button within 150 decisions: a result that depends on
    # the weights (success and its mean length), the same again from the policy exported and reloaded
    shipped = policy_io.load_policy("hiker_jax/checkpoints/hiker/skill1")
    first = skill_eval.evaluate_skill(shipped, (7,), 0.5, episodes=3, backend="mujoco", max_decisions=150)
    assert first[7]["success"] > 0 and first[7]["mean_decisions"] is not None
    policy_io.export_policy(shipped, str(tmp_path / "p"))
    again = skill_eval.evaluate_skill(policy_io.load_policy(str(tmp_path / "p")), (7,), 0.5, episodes=3,
                                      backend="mujoco", max_decisions=150)
    assert first[7] == again[7]


def test_a_missing_policy_is_named(tmp_path, capsys):
    with pytest.raises(SystemExit):
        skill_eval.main(["--policy", str(tmp_path / "missing")])
    assert str(tmp_path / "missing") in _last_error_line(capsys)


@pytest.mark.parametrize("bad, message", [
    (["--noise", "-1"], "--noise must be >= 0 cm, got [-1.0]"),
    (["--episodes", "0"], "--episodes must be > 0, got 0"),
    (["--subtasks", "8"], "--subtasks must be in 1..7, got [8]"),
])
def test_cli_errors(policy, tmp_path, capsys, bad, message):
    policy_io.export_policy(policy, str(tmp_path / "p"))
    with pytest.raises(SystemExit):
        skill_eval.main(["--policy", str(tmp_path / "p"), *bad])
    assert message in _last_error_line(capsys)


def test_smaller_exports_shrink_and_act_like_the_float32_policy(tmp_path):
    import os

    import numpy as np

    config = configs.get("roman_skill7")  # a 3 x 256 MLP, the size this is for
    policy = policy_io.init_policy(config, 52, 4, jax.random.PRNGKey(1), obs_stats=normalize.init(52))
    sizes = {}
    for dtype in ("float32", "float16", "int8"):
        policy_io.export_policy(policy, str(tmp_path / dtype), weights_dtype=dtype)
        sizes[dtype] = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(tmp_path / dtype) for f in fs)
    assert sizes["float16"] < 0.6 * sizes["float32"] and sizes["int8"] < 0.35 * sizes["float32"]
    obs = jax.random.normal(jax.random.PRNGKey(2), (64, 52))
    for dtype in ("float16", "int8"):
        small = policy_io.load_policy(str(tmp_path / dtype))
        assert all(x.dtype == np.float32 for x in jax.tree.leaves(small.actor_params))
        np.testing.assert_allclose(np.asarray(small.mean(obs)), np.asarray(policy.mean(obs)), atol=2e-2)
    with pytest.raises(ValueError, match="weights_dtype"):
        policy_io.export_policy(policy, str(tmp_path / "bad"), weights_dtype="int4")


def built_envs(monkeypatch) -> list:
    """Every envs.lab.LabEnv built from here on, in order (skill_eval builds one per manipulation)."""
    import envs.lab

    built, real = [], envs.lab.LabEnv

    def recording(*args, **kwargs):
        built.append(real(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(envs.lab, "LabEnv", recording)
    return built


def test_the_arm_is_the_robot_of_every_episode_and_a_bad_robot_errors(policy, monkeypatch, capsys):
    """robot="panda" builds every manipulation's env with the Franka arm (issue 10's fine-tunes
    are chosen this way) and plays the same episode counts; an unknown robot is an error in the
    API and the CLI."""
    built = built_envs(monkeypatch)
    arm = skill_eval.evaluate_skill(policy, (1, 7), 0.5, episodes=2, backend="mujoco", max_decisions=4,
                                    robot="panda")
    assert [env.robot for env in built] == ["panda", "panda"] and arm[1]["episodes"] == 2 == arm[7]["episodes"]
    with pytest.raises(ValueError, match="robot"):
        skill_eval.evaluate_skill(policy, (1,), 0.5, episodes=2, backend="mujoco", max_decisions=4, robot="ur5")
    with pytest.raises(SystemExit):
        skill_eval.main(["--policy", "hiker_jax/checkpoints/hiker/skill1", "--robot", "ur5"])
    assert "invalid choice: 'ur5'" in _last_error_line(capsys)


def test_apart_starts_build_every_env_with_home_apart_and_exclude_a_bank(policy, monkeypatch, tmp_path, capsys):
    built = built_envs(monkeypatch)
    cells = skill_eval.evaluate_skill(policy, (1, 7), 0.5, episodes=2, backend="mujoco", max_decisions=4,
                                      apart_starts=True)
    assert [env.apart_start_fraction for env in built] == [1.0, 1.0] and cells[1]["episodes"] == 2
    with pytest.raises(SystemExit):  # refused before the bank is read (it need not exist)
        skill_eval.main(["--policy", "hiker_jax/checkpoints/hiker/skill1", "--apart-starts",
                         "--start-bank", str(tmp_path / "bank.npz")])
    assert "give --start-bank or --apart-starts, not both" in _last_error_line(capsys)


def test_episode_ends_sort_every_episode_and_an_idle_hand_never_meets_the_objective():
    """analysis.skill_episode_ends: a hand that never moves leaves the rack where it was
    placed, so each Pick & Place episode is "never met", with the rack still at its start's
    distance from the pad; manipulation 7 has no object, hence no distance."""
    import numpy as np

    from envs.lab import LabEnv, tasks
    from hiker_jax import analysis

    class Idle:
        def mean(self, obs):
            return jax.numpy.zeros(4)

    ends = analysis.skill_episode_ends(Idle(), 4, episodes=2, seed=3)
    assert ends["counts"] == {"success": 0, "met, undone before back": 0, "met, never back": 0, "never met": 2}
    assert list(ends["length"]) == [LabEnv(subtasks=(4,), backend="mujoco").max_steps] * 2
    env = LabEnv(subtasks=(4,), backend="mujoco")
    f = env.facts(env.reset(jax.random.PRNGKey(0)))
    start_gap = float(np.linalg.norm(np.asarray(tasks.rack_pad_goal(env.scene)) - np.asarray(f.rack_handle)))
    np.testing.assert_allclose(ends["object_to_goal_end_m"], start_gap, atol=2e-3)
    assert np.all(np.isnan(analysis.skill_episode_ends(Idle(), 7, episodes=1)["object_to_goal_end_m"]))
