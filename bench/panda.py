"""Benchmark: physics steps/s of the lab with the Panda arm against the floating hand,
measured in the same run on the same backend, world count and actions.

Both robots run the full env step, jit(lax.scan over env steps of vmap(LabEnv.step)),
random actions (the same for both), from their reset states; compile time is excluded
from the rate and reported. On C MuJoCo the arm costs one mujoco.rollout callback per
physics step (its controller runs in JAX between physics steps) where the hand needs
one per env step, so the ratio there includes that callback overhead.

    python bench/panda.py --backend mjx --worlds 1024 4096 --steps 50 --json out/panda.json   # GPU
    python bench/panda.py --backend mujoco --worlds 16 --steps 20                              # CPU
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys

import jax
import mujoco

from envs.lab import LabEnv

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from env import bench_mjx as bench_env_step  # noqa: E402  (bench/env.py)


def bench(env: LabEnv, worlds: int, steps: int, seed: int = 0) -> dict:
  """Env steps/s and physics steps/s of env over `worlds` worlds, `steps` env steps:
  bench/env.py's jit(lax.scan(vmap(step))) timing (uniform random actions from fixed keys,
  so both robots get the same ones), on the env's own backend."""
  return dict(bench_env_step(env, worlds, steps, seed), robot=env.robot, backend=env.backend)


def main(argv=None):
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--backend", choices=("mjx", "mujoco"), default="mjx")
  p.add_argument("--worlds", type=int, nargs="+", default=[1024, 4096])
  p.add_argument("--steps", type=int, default=50, help="env steps per measurement (20 physics steps each)")
  p.add_argument("--subtasks", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7])
  p.add_argument("--json", type=str, default=None)
  args = p.parse_args(argv)

  device = jax.devices()[0]
  print(f"host: {platform.node()} {os.cpu_count()} cores | jax {jax.__version__} on {device.platform} "
        f"({device.device_kind}) | mujoco {mujoco.__version__} | backend {args.backend}")
  rows = []
  for w in args.worlds:
    for robot in ("hand", "panda"):
      env = LabEnv(subtasks=tuple(args.subtasks), noise_cm=0.5, backend=args.backend, robot=robot)
      rows.append(bench(env, w, args.steps))
      r = rows[-1]
      print(f"  {robot:<5} {w:>6} worlds: compile {r['compile_s']:6.1f} s, {r['physics_steps_per_s']:>12,.0f} physics steps/s",
            flush=True)
    hand, arm = rows[-2], rows[-1]
    arm["vs_hand"] = arm["physics_steps_per_s"] / hand["physics_steps_per_s"]
    print(f"  panda / hand at {w} worlds: {arm['vs_hand']:.2f}x", flush=True)
  if args.json:
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    with open(args.json, "w") as f:
      json.dump(dict(host=platform.node(), cores=os.cpu_count(), device=f"{device.device_kind} ({device.platform})",
                     jax=jax.__version__, mujoco=mujoco.__version__, backend=args.backend, rows=rows), f, indent=1)


if __name__ == "__main__":
  main()
