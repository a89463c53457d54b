"""Played starts (envs/lab/start_bank.py): scenes the long-horizon expert leaves, recorded
on C MuJoCo, restore as skill-episode starts that are what they claim to be."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv, tasks
from envs.lab.experts import scripted_policy
from envs.lab.experts_rollout import make_rollout
from envs.lab.start_bank import StartBank, StartBankError, record


@pytest.fixture(scope="module")
def bank():
    return record(LabEnv(case=7, backend="mujoco"), episodes=2, key=jax.random.PRNGKey(0), noise_levels=(0.5, 2.0))


def test_bank_holds_each_later_manipulation_and_its_scene_is_at_that_manipulation(bank):
    """Two case-7 episodes per level, all finished by the expert: one entry per episode for
    each of manipulations 2..7, and each entry's scene has the lab's progress pointer at
    its manipulation (everything before it done, it not)."""
    assert bank.counts() == {m: 4 for m in range(2, 8)}
    lh = LabEnv(case=7, backend="mujoco")
    for qpos, m in zip(bank.qpos, bank.subtask):
        f = tasks.facts(lh.scene, lh.thresholds, lh.physics.init(jnp.asarray(qpos)).view)
        pointer = lh._advance(jnp.int32(1), tasks.predicates(lh.scene, lh.thresholds, f), jnp.float32(0))
        assert int(pointer) == m


def test_one_program_for_all_levels_plays_each_level_as_alone(bank):
    """record plays every noise level in one rollout, the level per-world data; its 2.0 cm
    entries are those of a rollout at the constant level 2.0 from the same keys: the same
    episodes and manipulations, the scenes equal up to float32 rounding (the two programs
    fuse the noise arithmetic differently: ~1e-7 m after hundreds of steps)."""
    env = LabEnv(case=7, backend="mujoco")
    reset = jax.vmap(lambda k: env.reset_to(k, noise_cm=2.0))
    out = jax.device_get(make_rollout(env, scripted_policy(env), reset=reset, record_starts=True)(
        jax.random.split(jax.random.fold_in(jax.random.PRNGKey(0), 1), 2)))
    worlds, manip = np.nonzero(out["start_taken"] & out["success"][:, None])
    alone = out["start_qpos"][worlds, manip]
    np.testing.assert_allclose(bank.qpos[-len(alone):], alone, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(bank.subtask[-len(alone):], manip)
    np.testing.assert_array_equal(bank.home[-len(alone):], out["start_home"][worlds])


def test_skill_episodes_start_from_the_bank_and_the_expert_solves_them(bank):
    env = LabEnv(subtasks=(2, 4, 6), backend="mujoco", start_bank=bank, played_start_fraction=1.0)
    keys = jax.random.split(jax.random.PRNGKey(3), 6)
    state = jax.jit(jax.vmap(env.reset))(keys)
    qpos = np.asarray(state.pipeline_state.physics.view.qpos)
    home = np.asarray(state.pipeline_state.episode.start)
    for q, h, m in zip(qpos, home, np.asarray(state.info["subtask"])):
        rows = np.flatnonzero((bank.subtask == m) & np.all(bank.qpos == q, axis=1))
        assert rows.size, f"manipulation {m}: start not in the bank"
        np.testing.assert_array_equal(h, bank.home[rows[0]])  # home is the chain's, not where the hand is
    out = make_rollout(env, scripted_policy(env))(keys)
    assert np.all(np.asarray(out["success"])), np.asarray(out["subtask"])


def test_fraction_zero_is_the_placed_start_bit_for_bit(bank):
    keys = jax.random.split(jax.random.PRNGKey(4), 4)
    placed = jax.vmap(LabEnv(subtasks=(1, 3, 5, 7), backend="mujoco").reset)(keys)
    banked = jax.vmap(LabEnv(subtasks=(1, 3, 5, 7), backend="mujoco", start_bank=bank,
                             played_start_fraction=0.0).reset)(keys)
    for a, b in zip(jax.tree.leaves(placed), jax.tree.leaves(banked)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_file_round_trip_and_clear_errors(bank, tmp_path):
    path = str(tmp_path / "bank.npz")
    dataclasses.replace(bank, meta={"note": "test"}).save(path)
    back = StartBank.load(path)
    np.testing.assert_array_equal(back.qpos, bank.qpos)
    np.testing.assert_array_equal(back.subtask, bank.subtask)
    assert back.meta == {"note": "test"}
    with pytest.raises(StartBankError, match="python -m envs.lab.start_bank"):
        StartBank.load(str(tmp_path / "missing.npz"))
    with pytest.raises(ValueError, match="skill episodes"):
        LabEnv(case=7, backend="mujoco", start_bank=bank)
    with pytest.raises(ValueError, match="played_start_fraction"):
        LabEnv(subtasks=(2,), backend="mujoco", start_bank=bank, played_start_fraction=1.5)


def test_skill_eval_from_played_starts_leaves_out_manipulation_1(bank, tmp_path, capsys):
    import json

    from hiker_jax import skill_eval

    path, out = str(tmp_path / "bank.npz"), str(tmp_path / "eval.json")
    bank.save(path)
    assert skill_eval.main(["--policy", "hiker_jax/checkpoints/hiker/skill1", "--episodes", "2", "--backend",
                            "mujoco", "--start-bank", path, "--json", out]) == 0
    assert "manipulation(s) [1]" in capsys.readouterr().out
    result = json.load(open(out))
    assert result["start_bank"] == path
    assert sorted(k for k in result["results"]["0.5"] if not k.startswith("_")) == ["3", "5", "7"]


def test_start_shift_finds_the_hand_away_from_home_in_played_starts(bank):
    """Placed starts put the hand at home (S's home distance is the same in every episode);
    a chain hands over wherever the last manipulation left the hand, so the played starts'
    home distance lies above the placed one, and start_shift ranks entries by |shift|."""
    from envs.lab.observation import OBS_LAYOUT, OBS_SIZE
    from hiker_jax import analysis
    from hiker_jax.policy_io import load_policy

    policy = load_policy("hiker_jax/checkpoints/hiker/skill1")
    placed = analysis.first_states(policy, 7, episodes=8)
    played = analysis.first_states(policy, 7, episodes=8, start_bank=bank)
    names = analysis.obs_names(OBS_LAYOUT, OBS_SIZE)
    home = names.index("home.d")
    assert np.ptp(placed[:, home]) < 1e-4 and played[:, home].min() > placed[:, home].max()
    rows = analysis.start_shift(placed, played, names, top=OBS_SIZE)
    assert [r["name"] for r in rows].index("home.d") < OBS_SIZE // 2
    shifts = [abs(r["shift"]) for r in rows]
    assert shifts == sorted(shifts, reverse=True)
    with pytest.raises(ValueError, match="names"):
        analysis.start_shift(placed, played, names[:-1])


def test_a_learned_hierarchy_records_its_own_handover_scenes(tmp_path, capsys):
    """hiker_jax.hierarchy_starts: the shipped HIKER hierarchy plays case 7; every scene it
    records is one where the lab's pointer has just reached its manipulation m (m - 1 done,
    m not; the pointer from manipulation 1 stops at or before m: the lab latches progress,
    so a manipulation done earlier may have been undone since, as the shipped hierarchy
    does to the drawer now and then), failed episodes count (so the earlier manipulations
    have at least as many entries as the later ones), and the file says how it was made."""
    from hiker_jax import hierarchy_starts

    path = str(tmp_path / "hiker.npz")
    assert hierarchy_starts.main(["--method", "hiker", "--episodes", "3", "--noise", "0.5", "--backend", "mujoco",
                                  "--out", path]) == 0
    bank = StartBank.load(path)
    counts = [bank.counts()[m] for m in range(2, 8)]
    assert 1 <= counts[0] <= 3 and counts == sorted(counts, reverse=True)
    assert bank.meta["method"] == "hiker" and "hierarchy_starts" in bank.meta["command"]
    lh = LabEnv(case=7, backend="mujoco")
    for qpos, m in zip(bank.qpos, bank.subtask):
        f = tasks.facts(lh.scene, lh.thresholds, lh.physics.init(jnp.asarray(qpos)).view)
        p = tasks.predicates(lh.scene, lh.thresholds, f)
        assert int(lh._advance(jnp.int32(m - 1), p, jnp.float32(0))) == m
        assert int(lh._advance(jnp.int32(1), p, jnp.float32(0))) <= m
    with pytest.raises(SystemExit):
        hierarchy_starts.main(["--method", "hiker", "--checkpoint", str(tmp_path / "none"), "--out", path])
    assert str(tmp_path / "none") in capsys.readouterr().err


def test_demos_from_played_starts_begin_at_bank_scenes(bank, tmp_path, capsys):
    """python -m envs.lab.demos --start-bank: each recorded Pick & Place episode starts from a
    scene of the bank (S's home entry is noise-free: its distance is that scene's hand-to-home
    distance), and the file says which bank it used; --start-bank with --cases is an error."""
    from envs.lab import demos
    from envs.lab.observation import OBS_LAYOUT

    path, out = str(tmp_path / "bank.npz"), str(tmp_path / "played.npz")
    bank.save(path)
    demos.main(["--subtasks", "4", "--episodes", "2", "--start-bank", path, "--out", out])
    d = demos.load(out)
    assert d.meta["start_bank"] == path and d.meta["played_start_fraction"] == 1.0
    lh = LabEnv(case=7, backend="mujoco")
    grip = np.stack([np.asarray(tasks.facts(lh.scene, lh.thresholds, lh.physics.init(jnp.asarray(q)).view).grip)
                     for q in bank.qpos[bank.subtask == 4]])
    bank_d = np.linalg.norm(grip - bank.home[bank.subtask == 4], axis=1)
    first_d = np.asarray(d.obs[d.episode_start, OBS_LAYOUT["home"].start], np.float64)
    assert bank_d.min() > 0.05  # the chain hands over away from home, unlike a placed start
    for x in first_d:
        assert np.abs(bank_d - x).min() < 2e-3, (x, bank_d)
    with pytest.raises(SystemExit):
        demos.main(["--cases", "7", "--start-bank", path, "--out", out])
    assert "--start-bank is for skill demos" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--episodes", "0"], "--episodes must be >= 1, got 0"),
    (["--noise", "-1"], "--noise must be >= 0 cm, got [-1.0]"),
    (["--noise", "nan"], "--noise must be >= 0 cm, got [nan]"),
])
def test_recording_arguments_name_the_bad_flag(argv, message, tmp_path, capsys):
  from envs.lab import start_bank

  with pytest.raises(SystemExit):
    start_bank.main(argv + ["--out", str(tmp_path / "bank.npz")])
  assert capsys.readouterr().err.strip().splitlines()[-1].endswith(message)
  assert not (tmp_path / "bank.npz").exists()
