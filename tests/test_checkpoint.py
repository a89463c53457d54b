"""Checkpoints: a resumed run reproduces the uninterrupted run exactly; a NaN loss stops
the run and keeps the last good checkpoint; a fresh run never overwrites an old one."""
import dataclasses
import os

import jax
import numpy as np
import pytest

from hiker_jax import checkpoint, configs
from hiker_jax.rl import actor_critic
from hiker_jax.rl.loop import TrainingDiverged, train
from toy_env import small_config, toy_setup

QUIET = dict(progress=False, say=lambda message: None)


@pytest.fixture(scope="module")
def setup():
    env, demos = toy_setup()
    config = small_config("skill1", hidden=(8, 8), total_env_steps=4 * 8 * 4)  # 4 iterations
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    return env, demos, config, agent


def _leaves(state):  # every array of the training state
    return jax.tree.leaves(jax.device_get(state))


def test_resume_reproduces_uninterrupted_run(setup, tmp_path):
    env, demos, config, agent = setup
    whole = train(config, str(tmp_path / "whole"), env=env, demos=demos, agent=agent, **QUIET)
    part = train(config, str(tmp_path / "part"), env=env, demos=demos, agent=agent,
                 stop_after_iterations=2, **QUIET)
    assert int(part.state.iteration) == 2
    assert checkpoint.Checkpointer(str(tmp_path / "part")).latest_step() == 2
    resumed = train(config, str(tmp_path / "part"), env=env, demos=demos, agent=agent, resume=True, **QUIET)
    assert int(resumed.state.iteration) == 4 and int(resumed.state.env_steps) == 4 * 8 * 4
    for a, b in zip(_leaves(whole.state), _leaves(resumed.state), strict=True):
        np.testing.assert_array_equal(a, b)
    # iterations 3 and 4 log the same numbers (all but the wall-clock rate)
    def numbers(row):  # NaN (no episode ended) compared as None
        return {k: (None if v != v else v) for k, v in row.items() if k != "steps_per_second"}

    assert [numbers(r) for r in whole.history[2:]] == [numbers(r) for r in resumed.history]
    # one CSV: header + 2 rows + 2 after resume
    with open(tmp_path / "part" / "metrics.csv") as f:
        assert len(f.read().strip().splitlines()) == 1 + 4
    for name in ("config.json", "reward_curves.png", "tensorboard"):
        assert os.path.exists(tmp_path / "part" / name)


def test_fresh_run_refuses_to_overwrite(setup, tmp_path):
    env, demos, config, agent = setup
    train(config, str(tmp_path / "run"), env=env, demos=demos, agent=agent, stop_after_iterations=2, **QUIET)
    saved = {name: (tmp_path / "run" / name).read_bytes() for name in ("config.json", "metrics.csv")}
    other = dataclasses.replace(config, seed=config.seed + 1, learning_rate=config.learning_rate / 2)
    with pytest.raises(FileExistsError, match="--resume"):
        train(other, str(tmp_path / "run"), env=env, demos=demos, agent=agent, **QUIET)
    # the refused run touched nothing of the one there: a --resume still pairs its own config
    assert {name: (tmp_path / "run" / name).read_bytes() for name in saved} == saved


@pytest.mark.parametrize("source, match", [
    ("missing", "no such directory"),
    ("empty", r"neither a run directory \(no config.json\) nor an exported policy"),
])
def test_bad_init_from_is_refused_before_anything_is_written(setup, tmp_path, source, match):
    env, demos, config, agent = setup
    (tmp_path / "empty").mkdir()
    finetune = dataclasses.replace(config, init_from=str(tmp_path / source))
    with pytest.raises(configs.ConfigError, match=f"^init_from={tmp_path / source}: {match}"):
        train(finetune, str(tmp_path / "run"), env=env, demos=demos, agent=agent, **QUIET)
    assert not (tmp_path / "run").exists()


def test_nan_loss_stops_and_keeps_last_good_checkpoint(setup, tmp_path):
    """Two good iterations (checkpoint 2), then corrupted demonstrations: the losses turn
    NaN in iteration 2 (the total, of which BC is a term, may be named first); it stops."""
    env, demos, config, agent = setup
    train(config, str(tmp_path / "nan"), env=env, demos=demos, agent=agent, stop_after_iterations=2, **QUIET)
    corrupted = dataclasses.replace(demos, obs=np.full_like(demos.obs, np.nan))
    with pytest.raises(TrainingDiverged, match=r"(bc_loss|loss) is nan at iteration 2 .*checkpoints/2$"):
        train(config, str(tmp_path / "nan"), env=env, demos=corrupted, agent=agent, resume=True, **QUIET)
    assert checkpoint.Checkpointer(str(tmp_path / "nan")).latest_step() == 2
    # the kept checkpoint is good: with clean data the run continues from it to the end
    resumed = train(config, str(tmp_path / "nan"), env=env, demos=demos, agent=agent, resume=True, **QUIET)
    assert int(resumed.state.iteration) == 4
    assert all(np.isfinite(x).all() for x in jax.tree.leaves(jax.device_get(resumed.state.params)))


def test_zero_size_leaves_round_trip(tmp_path):
    # MJX's Data carries zero-size arrays (e.g. `act`); orbax alone refuses to save them.
    state = {"act": jax.numpy.zeros((6, 0), jax.numpy.float32), "qpos": jax.numpy.arange(12.0).reshape(6, 2),
             "step": jax.numpy.int32(3)}
    ckpt = checkpoint.Checkpointer(str(tmp_path))
    ckpt.save(1, state)
    restored = ckpt.restore(jax.eval_shape(lambda: state))
    ckpt.close()
    assert restored["act"].shape == (6, 0) and restored["act"].dtype == np.float32
    np.testing.assert_array_equal(restored["qpos"], state["qpos"])
    assert int(restored["step"]) == 3


def test_max_minutes_stops_with_a_checkpoint(setup, tmp_path):
    env, demos, config, agent = setup
    timed = dataclasses.replace(config, max_minutes=1e-6)  # out of time after the first iteration
    result = train(timed, str(tmp_path / "run"), env=env, demos=demos, agent=agent, **QUIET)
    assert int(result.state.iteration) == 1
    assert checkpoint.Checkpointer(str(tmp_path / "run")).latest_step() == 1
    assert len(result.history) == 1  # the partial log interval is written too


def test_export_of_a_chosen_checkpoint(setup, tmp_path):
    """policy_io loads a named iteration or the one with the best training success."""
    import csv

    from hiker_jax import policy_io

    env, demos, config, agent = setup
    config = dataclasses.replace(config, checkpoint_every_iterations=1, keep_checkpoints=4)
    run = tmp_path / "run"
    train(config, str(run), env=env, demos=demos, agent=agent, **QUIET)
    assert policy_io.checkpoint_iterations(str(run)) == [1, 2, 3, 4]
    # give the logged rows known successes: iteration 2 is the best
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    for row, success in zip(rows, (0.2, 0.9, 0.5, 0.9 - 1e-6), strict=True):
        row["success/mean"] = str(success)
    with open(run / "metrics.csv", "w", newline="") as f:
        (writer := csv.DictWriter(f, fieldnames=list(rows[0]))).writeheader()
        writer.writerows(rows)
    assert policy_io.best_checkpoint(str(run)) == 2
    # rows before every world has run one episode cap (here 24 decisions = 3 iterations of 8)
    # are skipped: their windowed success counts only the short episodes
    assert policy_io.best_checkpoint(str(run), episode_cap=24) == 4
    second, latest = policy_io.load_policy(str(run), checkpoint=2), policy_io.load_policy(str(run))
    assert (second.step, latest.step) == (2, 4)
    assert any(not np.array_equal(a, b) for a, b in
               zip(jax.tree.leaves(second.actor_params), jax.tree.leaves(latest.actor_params)))
    out = tmp_path / "export"
    assert policy_io.main(["--run", str(run), "--out", str(out), "--checkpoint", "2"]) == 0
    assert policy_io.load_policy(str(out)).step == 2
    with pytest.raises(SystemExit):  # 4 iterations of 8 decisions: none after a skill episode cap
        policy_io.main(["--run", str(run), "--out", str(tmp_path / "y"), "--checkpoint", "best"])
    with pytest.raises(policy_io.PolicyLoadError, match="exported policy"):
        policy_io.load_policy(str(out), checkpoint=2)
    with pytest.raises(policy_io.PolicyLoadError, match="iteration 7"):
        policy_io.load_policy(str(run), checkpoint=7)
    with pytest.raises(SystemExit):
        policy_io.main(["--run", str(run), "--out", str(tmp_path / "x"), "--checkpoint", "last"])
