"""Benchmark: the lab on MJX (GPU) against C MuJoCo on all host cores, same scene.

MJX: jit(lax.scan over env steps of vmap(LabEnv.step)) with random actions, for each
world count; compile time is excluded from the rate and reported. C MuJoCo: raw physics
through mujoco.rollout with one thread per host core (persistent MjData per thread),
random controls, from the same start states. Prints a table and the ratios, writes JSON.

    python bench/env.py --worlds 1024 4096 16384 32768 --steps 100 --json out/env.json
    python bench/env.py --worlds 4 --steps 5          # CPU smoke run (seconds)
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from envs.lab import LabEnv


def bench_mjx(env: LabEnv, worlds: int, steps: int, seed: int = 0) -> dict:
  reset = jax.jit(jax.vmap(env.reset))
  vstep = jax.vmap(env.step)

  @jax.jit
  def run(state, key):
    def body(carry, _):
      state, key = carry
      key, k = jax.random.split(key)
      a = jax.random.uniform(k, (worlds, env.action_size), minval=-1.0, maxval=1.0)
      return (vstep(state, a), key), ()

    (state, key), _ = jax.lax.scan(body, (state, key), None, length=steps)
    return state, key

  state = reset(jax.random.split(jax.random.PRNGKey(seed), worlds))
  jax.block_until_ready(state)
  t0 = time.perf_counter()
  compiled = run.lower(state, jax.random.PRNGKey(1)).compile()
  compile_s = time.perf_counter() - t0
  state, key = compiled(state, jax.random.PRNGKey(1))  # warm-up
  jax.block_until_ready(state)
  t0 = time.perf_counter()
  state, key = compiled(state, key)
  jax.block_until_ready(state)
  wall = time.perf_counter() - t0
  env_sps = worlds * steps / wall
  return dict(backend="mjx", worlds=worlds, env_steps=steps, wall_s=wall, compile_s=compile_s,
              env_steps_per_s=env_sps, physics_steps_per_s=env_sps * env.scene.substeps)


def bench_mujoco(env: LabEnv, worlds: int, physics_steps: int, nthread: int, seed: int = 0) -> dict:
  m = env.scene.model
  spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
  states = np.asarray(jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(seed), worlds))
                      .pipeline_state.physics.raw) if env.backend == "mujoco" else None
  if states is None:
    raise ValueError("bench_mujoco needs a mujoco-backend env")
  states = np.ascontiguousarray(states).view(np.float64)
  rng = np.random.default_rng(seed)
  ctrl = rng.uniform(-1, 1, (worlds, physics_steps, m.nu))
  ctrl = np.repeat(ctrl[:, :: env.scene.substeps], env.scene.substeps, axis=1)[:, :physics_steps]
  datas = [mujoco.MjData(m) for _ in range(nthread)]
  with mj_rollout.Rollout(nthread=nthread) as pool:
    pool.rollout(m, datas, states, ctrl[:, :10])  # warm-up
    t0 = time.perf_counter()
    pool.rollout(m, datas, states, ctrl)
    wall = time.perf_counter() - t0
  assert mujoco.mj_stateSize(m, spec) == states.shape[1]
  return dict(backend="mujoco", worlds=worlds, physics_steps=physics_steps, threads=nthread,
              wall_s=wall, physics_steps_per_s=worlds * physics_steps / wall)


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096, 16384, 32768])
  p.add_argument("--steps", type=int, default=50, help="env steps per MJX measurement")
  p.add_argument("--subtasks", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7])
  p.add_argument("--c-worlds", type=int, default=None, help="C MuJoCo batch (default 32 x cores)")
  p.add_argument("--c-physics-steps", type=int, default=None, help="default: 20 x --steps, max 1000")
  p.add_argument("--threads", type=int, default=os.cpu_count(), help="C MuJoCo threads (all cores)")
  p.add_argument("--json", type=str, default=None)
  args = p.parse_args(argv)

  cores = os.cpu_count()
  device = str(jax.devices()[0].device_kind) if jax.devices() else "none"
  print(f"host: {platform.node()} {cores} cores | jax {jax.__version__} on {jax.default_backend()} "
        f"({device}) | mujoco {mujoco.__version__}")
  mjx_env = LabEnv(subtasks=tuple(args.subtasks), backend="mjx", noise_cm=0.5)
  c_env = LabEnv(subtasks=tuple(args.subtasks), backend="mujoco", noise_cm=0.5, nthread=args.threads)
  m = mjx_env.scene.model
  print(f"scene: nq {m.nq} nv {m.nv} contact pairs {m.npair} | physics dt {m.opt.timestep} s, "
        f"{mjx_env.scene.substeps} physics steps per env step")

  rows = []
  c_worlds = args.c_worlds or 32 * args.threads
  c_steps = args.c_physics_steps or min(1000, 20 * args.steps)
  c = bench_mujoco(c_env, c_worlds, c_steps, args.threads)
  rows.append(c)
  print(f"  C MuJoCo {c_worlds} worlds, {args.threads} threads: {c['physics_steps_per_s']:,.0f} physics steps/s", flush=True)
  for w in args.worlds:
    rows.append(bench_mjx(mjx_env, w, args.steps))
    print(f"  MJX {w} worlds: compile {rows[-1]['compile_s']:.1f} s, "
          f"{rows[-1]['physics_steps_per_s']:,.0f} physics steps/s", flush=True)

  print(f"\n{'backend':<8} {'worlds':>7} {'threads':>7} {'compile s':>9} {'env steps/s':>12} "
        f"{'physics steps/s':>15} {'vs C all cores':>14}")
  for r in rows:
    ratio = r["physics_steps_per_s"] / c["physics_steps_per_s"]
    r["ratio_vs_c_all_cores"] = ratio
    print(f"{r['backend']:<8} {r['worlds']:>7} {r.get('threads', ''):>7} "
          f"{r.get('compile_s', float('nan')):>9.1f} {r.get('env_steps_per_s', float('nan')):>12.0f} "
          f"{r['physics_steps_per_s']:>15.0f} {ratio:>13.2f}x")
  best = max(r["physics_steps_per_s"] for r in rows if r["backend"] == "mjx")
  print(f"\nbest MJX: {best:,.0f} physics steps/s = {best / c['physics_steps_per_s']:.2f}x C MuJoCo on "
        f"{args.threads} threads (targets: >= 1,000,000 and >= 3x)")
  if args.json:
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w") as f:
      json.dump(dict(host=platform.node(), cores=cores, device=device, jax=jax.__version__,
                     mujoco=mujoco.__version__, npair=int(m.npair), physics_dt=float(m.opt.timestep),
                     substeps=mjx_env.scene.substeps, rows=rows), f, indent=1)


if __name__ == "__main__":
  main()
