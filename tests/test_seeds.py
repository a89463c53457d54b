"""loop.train_seeds: seed k's run is `train`'s with seed k (up to batched rounding), in its
own folder, resumable together or alone; one seed's NaN saves the others."""
import dataclasses
import shutil

import jax
import numpy as np
import pytest

from hiker_jax import checkpoint, configs
from hiker_jax.rl import actor_critic
from hiker_jax.rl.loop import TrainingDiverged, load_config, train, train_seeds
from hiker_jax.rl.trainer import make_trainer
from toy_env import small_config, toy_setup


@pytest.fixture(scope="module")
def kw():
    env, demos = toy_setup()
    config = small_config("skill1", hidden=(8,))  # DyKAN, 4 iterations
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    return dict(config=config, env=env, demos=demos, agent=agent, progress=False, say=lambda m: None)


def _close(a, b, exact=False):
    for x, y in zip(jax.tree.leaves(jax.device_get(a)), jax.tree.leaves(jax.device_get(b)), strict=True):
        np.testing.assert_allclose(x, y, rtol=0 if exact else 1e-4, atol=0 if exact else 1e-5)


def _restore(run_dir, kw):
    trainer, ckpt = make_trainer(kw["config"], kw["env"], kw["agent"], 4, True), checkpoint.Checkpointer(run_dir)
    state = ckpt.restore(jax.eval_shape(trainer.init, jax.random.PRNGKey(0)))
    ckpt.close()
    return state


def test_seeds_in_one_program_are_the_runs_each_seed_makes_alone(kw, tmp_path):
    dirs = [str(tmp_path / f"s{k}") for k in (0, 1)]
    together = train_seeds(run_dirs=dirs, seeds=[0, 1], **kw)
    for k in (0, 1):
        alone = train(**dict(kw, config=dataclasses.replace(kw["config"], seed=k)), run_dir=str(tmp_path / f"a{k}"))
        _close(together[k].state, alone.state)
        _close(*([[r[m] for m in ("success/mean", "loss", "bc_loss", "disc_bce")] for r in run.history]
                 for run in (together[k], alone)))
        assert load_config(dirs[k]).seed == k and len(together[k].history) == 4
        _close(_restore(dirs[k], kw), together[k].state, exact=True)  # a plain run's checkpoint
    assert not all(map(np.allclose, *(jax.tree.leaves(together[k].state.params) for k in (0, 1))))
    with pytest.raises(configs.ConfigError, match="one distinct run directory per seed"):
        train_seeds(run_dirs=[str(tmp_path / "x")] * 2, seeds=[0, 1], **kw)
    assert not (tmp_path / "x").exists()


def test_seeds_resume_together_exactly_and_alone_closely(kw, tmp_path):
    whole = train_seeds(run_dirs=[str(tmp_path / "w0"), str(tmp_path / "w1")], seeds=[0, 1], **kw)
    dirs = [str(tmp_path / f"p{k}") for k in (0, 1)]
    train_seeds(run_dirs=dirs, seeds=[0, 1], stop_after_iterations=2, **kw)
    shutil.copytree(dirs[1], tmp_path / "p1_alone")
    for k, resumed in enumerate(train_seeds(run_dirs=dirs, resume=True, **kw)):  # seeds read from the runs
        _close(whole[k].state, resumed.state, exact=True)
    _close(train(**dict(kw, config=dataclasses.replace(kw["config"], seed=1)), run_dir=str(tmp_path / "p1_alone"),
                 resume=True).state, whole[1].state)
    with pytest.raises(configs.ConfigError, match="beyond their seeds"):
        train_seeds(run_dirs=dirs, resume=True, **dict(kw, config=dataclasses.replace(kw["config"], gamma=0.5)))


def test_a_nan_in_one_seed_stops_all_and_saves_the_others(kw, tmp_path):
    dirs = [str(tmp_path / "s0"), str(tmp_path / "s1")]
    train_seeds(run_dirs=dirs, seeds=[0, 1], stop_after_iterations=2, **kw)
    state = _restore(dirs[1], kw)  # seed 1's checkpoint 2 with a NaN log std
    shutil.rmtree(tmp_path / "s1" / "checkpoints")
    ckpt = checkpoint.Checkpointer(dirs[1])
    ckpt.save(2, state.replace(params=dict(state.params, log_std=np.nan * state.params["log_std"])))
    ckpt.close()
    with pytest.raises(TrainingDiverged, match=r"s1: .*is nan at iteration 2 .*Saved the other runs at iteration 3 .*s0$"):
        train_seeds(run_dirs=dirs, resume=True, **kw)
    assert [checkpoint.Checkpointer(d).latest_step() for d in dirs] == [3, 2]
