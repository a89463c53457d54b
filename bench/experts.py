"""Benchmark: success of the scripted experts (envs/lab/experts.py).

Cells: each manipulation's expert on its skill episodes (subtasks 1..7) and the
long-horizon expert on evaluation cases 1..7, at each noise level. Per noise level two
jitted, vmapped programs: one for all seven subtasks (episode i -> subtask 1 + i % 7) and
one for all seven cases, so --episodes N gives exactly N episodes per cell. With
--pool-worlds W > 0 (the default on an accelerator) W worlds play the episodes as a pool
(hiker_jax.evaluation.make_pool_runner: a world whose episode ends starts the next one),
so the run costs the sum of the episode lengths instead of the batch times its slowest
episode; with 0, one world per episode runs a lax.while_loop to the episode cap with
per-world done masking (envs/lab/experts_rollout.rollout_cells). Episode i resets from
split(key, 7 N)[i] either way. Prints the tables (success %, mean decisions of the
successful episodes), wall times (compile and run), writes JSON.

    python bench/experts.py --episodes 1000 --json out/experts.json           # GPU, MJX, pooled
    python bench/experts.py --episodes 4 --backend mujoco --noise 0.5         # CPU smoke
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import time

import jax

from envs.lab import LabEnv
from envs.lab.experts import scripted_policy
from envs.lab.experts_rollout import rollout_cells
from envs.lab.physics import mjx_matmul_precision

GROUPS = (1, 2, 3, 4, 5, 6, 7)


def pooled_cells(envs, policy, episodes: int, key: jax.Array, worlds: int, chunk: int = 200,
                 expected_length=None, label: str = "", deadline: float | None = None) -> dict:
  """rollout_cells' results (same episodes: episode i plays envs[i % K] from
  split(key, K * episodes)[i]) from a pool of `worlds` worlds. expected_length: cell
  index -> a number; the pool starts the cells expected to run longest first. Prints the
  compile time and, every 30 s, the episodes ended (a run cut short still says where it was).
  deadline (time.perf_counter()): play stops there (evaluation.play_pool); the cells then
  count the episodes not ended as failures (`success`, a lower bound), give the bound with
  them as successes (`success_at_most`) and list them (`unfinished`: index in the cell,
  decisions played so far); `complete` says whether every episode ended."""
  import jax.numpy as jnp
  import numpy as np

  from hiker_jax.evaluation import DEFAULT_TAIL_WORLDS, Actor, longest_first, make_pool_runner, play_pool

  n = episodes * len(envs)
  which = jnp.arange(n, dtype=jnp.int32) % len(envs)
  keys = jax.random.split(key, n)
  actor = Actor(init=jax.vmap(policy.init),
                act=lambda state, memory, k: jax.vmap(policy.step)(state, memory))
  order = None if expected_length is None else longest_first(np.asarray(which), expected_length)
  runner = make_pool_runner(envs[0], actor, [e.reset for e in envs], keys, which, worlds, order=order)
  t0 = time.perf_counter()
  last = [t0]

  def report(finished):  # every 30 s, so that a run cut short says where it was
    if time.perf_counter() - last[0] > 30:
      last[0] = time.perf_counter()
      print(f"[{label}] {finished}/{n} episodes ended {last[0] - t0:.0f} s after the start (compile included)", flush=True)

  print(f"[{label}] compiling; {n} episodes on {min(worlds, n)} worlds", flush=True)
  run = play_pool(runner, key, n, chunk, report, tail_worlds=DEFAULT_TAIL_WORLDS.get(envs[0].backend),
                  deadline=deadline)
  compile_s, wall = run.compile_s, run.wall_s
  print(f"[{label}] compiled in {compile_s:.1f} s, played in {wall:.1f} s"
        + "".join(f", the last {n - ended} on {w} worlds" for w, ended in run.tail_moves), flush=True)
  if not run.complete:
    print(f"[{label}] stopped at the deadline with {int(run.ended.sum())}/{n} episodes ended", flush=True)
  success, length, pointer = run.success, run.length, run.pointer
  which = np.asarray(which)
  cells = []
  for i in range(len(envs)):
    mine = which == i
    ok, ended = success[mine], run.ended[mine]
    # where each failed episode stopped: its index in the cell (keys[i + k * len(envs)] is
    # episode k of cell i), decisions played (the cap: timed out) and the manipulation it was on
    failed = [dict(episode=int(k), decisions=int(d), subtask=int(s))
              for k, (o, e, d, s) in enumerate(zip(ok, ended, length[mine], pointer[mine])) if e and not o]
    cell = dict(episodes=int(mine.sum()), success=float(ok.mean()),
                mean_decisions=float(length[mine][ok].mean()) if ok.any() else None,
                max_decisions=int(length[mine].max()),
                max_success_decisions=int(length[mine][ok].max()) if ok.any() else None, failed=failed)
    if not run.complete:
      ages = run.playing_age[mine]
      cell.update(ended=int(ended.sum()), success_at_most=float((ok | ~ended).mean()),
                  unfinished=[dict(episode=int(k), decisions_so_far=int(a))
                              for k, (e, a) in enumerate(zip(ended, ages)) if not e])
    cells.append(cell)
  return dict(cells=cells, compile_s=compile_s, wall_s=wall, worlds=min(worlds, n),
              tail_worlds=DEFAULT_TAIL_WORLDS.get(envs[0].backend), tail_from=run.tail_from, tail_moves=run.tail_moves,
              complete=run.complete, env_steps=int(length.sum()), decision_cap=envs[0].max_steps)


def run_cells(kind: str, noise: float, episodes: int, backend: str, seed: int,
              max_decisions: int | None = None, pool_worlds: int = 0, deadline: float | None = None) -> dict:
  """kind 'subtask' or 'case': success per group at one noise level, one compiled program."""
  if kind == "subtask":
    envs = [LabEnv(subtasks=(g,), noise_cm=noise, backend=backend) for g in GROUPS]
  else:
    envs = [LabEnv(case=g, noise_cm=noise, backend=backend) for g in GROUPS]
  key = jax.random.fold_in(jax.random.PRNGKey(seed), int(noise * 100))
  if pool_worlds > 0 and max_decisions is None:
    # case g chains g manipulations: its episodes start first
    longest = (lambda i: GROUPS[i]) if kind == "case" else None
    r = pooled_cells(envs, scripted_policy(envs[0]), episodes, key, pool_worlds,
                     expected_length=longest, label=f"{kind} noise {noise} cm", deadline=deadline)
  else:
    r = rollout_cells(envs, scripted_policy(envs[0]), episodes, key, steps=max_decisions)
  cells = {str(g): c for g, c in zip(GROUPS, r.pop("cells"))}
  return dict(kind=kind, noise_cm=noise, cells=cells, **r)


def label_of(kind):
  return "manipulation" if kind == "subtask" else "case"


def table(results, kind, noises):
  label = label_of(kind)
  head = f"{label:>12} | " + " | ".join(f"{n:>4.1f} cm" for n in noises)
  lines = [head, "-" * len(head)]
  for g in GROUPS:
    row = []
    for n in noises:
      c = results[(kind, n)]["cells"][str(g)]
      # a cell cut at the deadline: at least its success (its unfinished episodes as failures)
      row.append(f"{100 * c['success']:6.1f}%" if not c.get("unfinished") else f">={100 * c['success']:.1f}%".rjust(7))
    lines.append(f"{g:>12} | " + " | ".join(row))
  return "\n".join(lines)


def main():
  ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  ap.add_argument("--episodes", type=int, default=1000, help="episodes per cell")
  ap.add_argument("--noise", type=float, nargs="+", default=[0.5, 1.0, 1.5, 2.0], help="noise levels, cm")
  ap.add_argument("--backend", default="mjx", choices=("mjx", "mujoco"))
  ap.add_argument("--only", choices=("subtask", "case"), default=None, help="run one table only")
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--max-decisions", type=int, default=None,
                  help="stop episodes after this many decisions (default: the env's cap, 800 / 2400); "
                       "an episode not done by then counts as a failure")
  ap.add_argument("--pool-worlds", type=int, default=None,
                  help="worlds of the episode pool (default on an accelerator 8192 for the skill "
                       "episodes, 2048 for the long-horizon cases, whose episodes are up to 15x longer: "
                       "the pool keeps its width until its last episode ends; 0 on a CPU); "
                       "0: one world per episode, run to the slowest episode's end")
  ap.add_argument("--json", default=None, help="write results here")
  ap.add_argument("--deadline-s", type=float, default=None,
                  help="pooled runs: stop playing this many seconds after the start and write what "
                       "ended (cells then give a lower and an upper bound); set it below an outer "
                       "time limit so that a cut run keeps its episodes")
  args = ap.parse_args()
  on_cpu = jax.default_backend() == "cpu"
  pool_worlds = {k: args.pool_worlds if args.pool_worlds is not None else
                 0 if on_cpu else (8192 if k == "subtask" else 2048) for k in ("subtask", "case")}
  kinds = ("subtask", "case") if args.only is None else (args.only,)
  device = jax.devices()[0]
  results = {}
  t_all = time.perf_counter()

  def write_json():  # after every program, so a run cut short keeps what it measured
    if not args.json:
      return
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    payload = dict(backend=args.backend, device=device.device_kind, platform=platform.platform(),
                   mjx_matmul_precision=mjx_matmul_precision() if args.backend == "mjx" else None,
                   episodes_per_cell=args.episodes, seed=args.seed, pool_worlds=pool_worlds,
                   total_wall_s=time.perf_counter() - t_all, results=[results[k] for k in results])
    with open(args.json, "w") as f:
      json.dump(payload, f, indent=1)

  deadline = None if args.deadline_s is None else t_all + args.deadline_s
  for kind in kinds:
    for n in args.noise:
      if deadline is not None and time.perf_counter() >= deadline:
        print(f"[{kind} noise {n} cm] not run: the deadline has passed", flush=True)
        continue
      r = run_cells(kind, n, args.episodes, args.backend, args.seed, args.max_decisions, pool_worlds[kind],
                    deadline)
      results[(kind, n)] = r
      print(f"[{kind} noise {n} cm] {r['worlds']} worlds, cap {r['decision_cap']}: compile {r['compile_s']:.1f} s, run {r['wall_s']:.1f} s, "
            f"{r['env_steps'] / r['wall_s']:.0f} env steps/s", flush=True)
      write_json()
  total = time.perf_counter() - t_all
  print(f"\nbackend {args.backend}, device {device.device_kind}, {args.episodes} episodes per cell, "
        f"total wall {total:.1f} s" + (f", MJX matmul precision {mjx_matmul_precision()}" if args.backend == "mjx" else ""))
  for kind in kinds:
    title = ("skill episodes: success of each manipulation's expert" if kind == "subtask"
             else "long horizon: success of the chaining expert per evaluation case")
    noises = [n for n in args.noise if (kind, n) in results]
    if not noises:
      continue
    print(f"\n{title}\n{table(results, kind, noises)}")
    recorded = [n for n in noises if all("failed" in c for c in results[(kind, n)]["cells"].values())]
    if kind == "case" and recorded:  # pooled runs record failures; a long-horizon episode ends
      # before its cap only on success or non-finite physics
      early = {n: sum(f["decisions"] < results[(kind, n)]["decision_cap"] for c in results[(kind, n)]["cells"].values()
                      for f in c["failed"]) for n in recorded}
      print("  failed episodes that ended before the cap (non-finite physics): "
            + ", ".join(f"{k} at {n} cm" for n, k in early.items()))
    for n in noises:  # where the failures stopped (pooled runs record them)
      for g, c in results[(kind, n)]["cells"].items():
        if c.get("failed"):
          at = collections.Counter((f["subtask"], f["decisions"] >= results[(kind, n)]["decision_cap"])
                                   for f in c["failed"])
          print(f"  {n} cm, {label_of(kind)} {g}: {len(c['failed'])} failed; " + ", ".join(
              f"{m} on manipulation {s}{' (timed out)' if t else ''}" for (s, t), m in sorted(at.items())))
        if c.get("unfinished"):
          ages = sorted(u["decisions_so_far"] for u in c["unfinished"] if u["decisions_so_far"] > 0)
          waiting = len(c["unfinished"]) - len(ages)
          print(f"  {n} cm, {label_of(kind)} {g}: at the deadline "
                + (f"{len(ages)} still playing, after {', '.join(map(str, ages))} decisions "
                   f"(successes here took at most {c['max_success_decisions'] or '-'}); " if ages else "")
                + (f"{waiting} not played; " if waiting else "")
                + f"success {100 * c['success']:.1f}-{100 * c['success_at_most']:.1f}%")
  if args.json:
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
  main()
