"""Benchmark: env steps/s of our training loop against (a) a pure rollout of the same
environment with a random policy and (b) Brax's own PPO on the same environment, same
number of worlds, same rollout/minibatch/epoch shape, an MLP of the config's hidden sizes.

  ours   the jitted training iteration (rollout + GAE + PPO/BC/GAIL minibatch epochs +
         grid update), called from Python with the metrics fetched every iteration, as
         hiker_jax.rl.loop does;
  (a)    jit(lax.scan over unroll steps of the vmapped env with fresh auto-resets), random
         uniform actions: the most our loop could do;
  (b)    brax.training.agents.ppo.train, its own per-epoch timing ("training/sps") of
         epochs 3 and 4 (its first two epochs compile), no evaluation.
Compile time is excluded from every rate (and reported). Prints a table and the ratios
ours/(a) (target >= 0.7) and ours/(b) (target > 1), writes JSON with --json.

    python bench/train.py --config skill1 --num-envs 1024 --iterations 20 --json out/train.json
    python bench/train.py --num-envs 2 --unroll 4 --minibatches 2 --iterations 2   # CPU smoke
    python bench/train.py --config skill2 --num-envs 2048 --minibatches 40 --iterations 4 \
        --skip-brax --skip-rollout                                      # our loop alone
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from hiker_jax import _quiet_mjx  # noqa: E402,F401  (before brax, which imports mujoco.mjx)
from brax.envs.wrappers.training import VmapWrapper  # noqa: E402

from hiker_jax import configs  # noqa: E402
from hiker_jax.rl import actor_critic, parallel, rollout  # noqa: E402
from hiker_jax.rl.bc import Demonstrations  # noqa: E402
from hiker_jax.rl.loop import load_lab_demos, make_lab_env  # noqa: E402
from hiker_jax.rl.trainer import make_trainer  # noqa: E402


def _demos(config, env):
    """The chain's demonstration file if present, else start states with random actions
    (same array sizes matter for speed, not the content); says which."""
    try:
        return load_lab_demos(config), "file " + config.demos
    except FileNotFoundError:
        state = jax.jit(VmapWrapper(env).reset)(jax.random.split(jax.random.PRNGKey(1), 4096))
        n = state.obs.shape[0]
        subtask = np.asarray(state.info["subtask"]).copy()
        subtask[: len(config.subtasks)] = config.subtasks
        actions = np.asarray(jax.random.uniform(jax.random.PRNGKey(2), (n, env.action_size), minval=-1, maxval=1))
        return (Demonstrations(np.asarray(state.obs, np.float32), actions.astype(np.float32),
                               subtask.astype(np.int32), np.zeros(n, bool)),
                "synthetic (no demonstration file)")


def bench_ours(config, env, iterations: int) -> dict:
    demos, demo_source = _demos(config, env)
    mesh = parallel.make_mesh()
    configs.check_batch(config, config.num_envs, mesh.size)
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=iterations + 1)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
    init, iteration, _ = parallel.compile_trainer(trainer, mesh)
    demos_device = parallel.put_replicated(demos.as_jax(), mesh)
    t0 = time.perf_counter()
    state = init(jax.random.PRNGKey(0))
    state, metrics = iteration(state, demos_device)  # compiles
    jax.device_get(metrics)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(iterations):
        state, metrics = iteration(state, demos_device)
        jax.device_get(metrics)  # the training loop fetches metrics every iteration
    seconds = time.perf_counter() - t0
    steps = iterations * trainer.steps_per_iteration
    return {"steps_per_s": steps / seconds, "seconds": seconds, "env_steps": steps,
            "compile_s": compile_s, "demos": demo_source, "devices": mesh.size}


def bench_rollout(config, env, iterations: int) -> dict:
    venv = VmapWrapper(env)
    n, unroll = config.num_envs, config.unroll_length

    @jax.jit
    def run(state, key):
        def body(carry, key):
            state = carry
            k_action, k_reset = jax.random.split(key)
            action = jax.random.uniform(k_action, (n, env.action_size), minval=-1.0, maxval=1.0)
            return rollout.step_with_fresh_reset(venv, state, action, k_reset), state.reward

        state, rewards = jax.lax.scan(body, state, jax.random.split(key, unroll))
        return state, jnp.sum(rewards)

    t0 = time.perf_counter()
    state = jax.jit(venv.reset)(jax.random.split(jax.random.PRNGKey(0), n))
    state, total = run(state, jax.random.PRNGKey(1))
    jax.device_get(total)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for key in jax.random.split(jax.random.PRNGKey(2), iterations):
        state, total = run(state, key)
        jax.device_get(total)
    seconds = time.perf_counter() - t0
    steps = iterations * n * unroll
    return {"steps_per_s": steps / seconds, "seconds": seconds, "env_steps": steps, "compile_s": compile_s}


@contextlib.contextmanager
def _jax_device_put_replicated():
    """Brax 0.14.2's PPO still calls jax.device_put_replicated, which jax 0.10 removed from
    its public namespace; lend it jax's own implementation for the duration of the call."""
    try:
        jax.device_put_replicated  # noqa: B018
        yield
        return
    except AttributeError:
        pass
    from jax._src import api

    jax.device_put_replicated = api.device_put_replicated
    try:
        yield
    finally:
        del jax.device_put_replicated


def bench_brax_ppo(config, env, iterations: int) -> dict:
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo_train

    n, unroll, num_mb = config.num_envs, config.unroll_length, config.num_minibatches
    per_update = n * unroll  # one unroll of every world per update, as ours
    rates = []
    network_factory = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=tuple(config.hidden),
        value_hidden_layer_sizes=tuple(config.hidden),
    )
    t0 = time.perf_counter()
    with _jax_device_put_replicated():
        _run_brax_ppo(ppo_train, env, config, iterations, per_update, network_factory, rates)
    wall = time.perf_counter() - t0
    if len(rates) < 4:
        raise RuntimeError(f"Brax PPO reported {len(rates)} timed epochs; expected 4")
    return {"steps_per_s": float(np.mean(rates[2:])), "epoch_steps_per_s": rates,
            "env_steps": 2 * iterations * per_update, "total_wall_s": wall}


def _run_brax_ppo(ppo_train, env, config, iterations, per_update, network_factory, rates):
    n, unroll, num_mb = config.num_envs, config.unroll_length, config.num_minibatches
    ppo_train.train(
        environment=env,
        # four epochs of `iterations` updates: Brax compiles in its first two (the second
        # call recompiles), so the rate is the mean of the last two
        num_timesteps=4 * iterations * per_update,
        num_envs=n,
        episode_length=getattr(env, "max_steps", 1000),
        unroll_length=unroll,
        batch_size=n // num_mb,
        num_minibatches=num_mb,
        num_updates_per_batch=config.num_epochs,
        learning_rate=config.learning_rate,
        entropy_cost=config.entropy_cost,
        discounting=config.gamma,
        gae_lambda=config.gae_lambda,
        clipping_epsilon=config.clip_epsilon,
        normalize_observations=config.normalize_observations,
        max_grad_norm=config.max_grad_norm,
        network_factory=network_factory,
        num_evals=5,
        run_evals=False,
        seed=0,
        progress_fn=lambda step, metrics: rates.append(float(metrics["training/sps"])) if "training/sps" in metrics else None,
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="skill1", help="config name (train.py --list)")
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--unroll", type=int, default=None, help="default: the config's unroll_length")
    p.add_argument("--minibatches", type=int, default=None, help="default: the config's num_minibatches")
    p.add_argument("--iterations", type=int, default=20, help="timed iterations (after one to compile)")
    p.add_argument("--backend", default="auto", choices=configs.BACKENDS)
    p.add_argument("--skip-brax", action="store_true")
    p.add_argument("--skip-rollout", action="store_true",
                   help="time our loop only (e.g. to compare num_minibatches in short calls)")
    p.add_argument("--json", help="write the results here")
    args = p.parse_args(argv)

    overrides = {"num_envs": args.num_envs, "backend": args.backend}
    if args.unroll:
        overrides["unroll_length"] = args.unroll
    if args.minibatches:
        overrides["num_minibatches"] = args.minibatches
    config = configs.with_overrides(configs.get(args.config), overrides)
    if config.backend == "auto":
        config = configs.with_overrides(
            config, {"backend": "mjx" if jax.default_backend() != "cpu" else "mujoco"})
    env = make_lab_env(config)

    results = {"config": config.name, "backend": config.backend, "num_envs": config.num_envs,
               "unroll_length": config.unroll_length, "num_minibatches": config.num_minibatches,
               "num_epochs": config.num_epochs, "iterations": args.iterations,
               "device": str(jax.devices()[0].device_kind), "jax": jax.__version__,
               "host": platform.node()}
    def measured(key, r):
        results[key] = r
        print(f"  {key}: {r['steps_per_s']:,.0f} env steps/s (compile {r.get('compile_s', float('nan')):.1f} s)", flush=True)

    measured("ours", bench_ours(config, env, args.iterations))
    if not args.skip_rollout:
        measured("pure_rollout", bench_rollout(config, env, args.iterations))
    if not args.skip_brax:
        measured("brax_ppo", bench_brax_ppo(config, env, args.iterations))
    ours = results["ours"]["steps_per_s"]
    if "pure_rollout" in results:
        results["ratio_ours_over_rollout"] = ours / results["pure_rollout"]["steps_per_s"]
    if "brax_ppo" in results:
        results["ratio_ours_over_brax_ppo"] = ours / results["brax_ppo"]["steps_per_s"]

    print(f"\n{config.name} on {results['device']} ({config.backend}), {config.num_envs} worlds x "
          f"{config.unroll_length} steps, {config.num_minibatches} minibatches x {config.num_epochs} epochs, "
          f"{args.iterations} timed iterations")
    print(f"{'':24s} {'env steps/s':>14s} {'compile s':>10s}")
    for key, label in (("ours", "ours (train iteration)"), ("pure_rollout", "(a) pure rollout"),
                       ("brax_ppo", "(b) Brax PPO (MLP)")):
        if key in results:
            r = results[key]
            print(f"{label:24s} {r['steps_per_s']:14.1f} {r.get('compile_s', float('nan')):10.1f}")
    if "ratio_ours_over_rollout" in results:
        print(f"ours / pure rollout = {results['ratio_ours_over_rollout']:.3f}   (target >= 0.70)")
    if "ratio_ours_over_brax_ppo" in results:
        print(f"ours / Brax PPO     = {results['ratio_ours_over_brax_ppo']:.3f}   (target > 1)")
    print(f"demonstrations: {results['ours']['demos']}")
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
