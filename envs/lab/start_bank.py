"""Played starts: skill episodes that begin where the long-horizon chain leaves the scene.

Skill episodes normally start from placed scenes (starts.py): the earlier manipulations'
results put in exactly (the vial upright in its hole, the rack square on its pad). In the
hierarchy a skill starts from what the previous manipulation left, which is never exact,
and the evaluations show it: HIKER's skills fail a manipulation 2-4x as often when it
follows another one as when it starts the case (RESULTS.md, "Where the long-horizon
episodes end"). A start bank holds such played scenes, recorded from the long-horizon
scripted expert, so skill training can start a share of its episodes from them:

    python -m envs.lab.start_bank --episodes 200 --noise 0.5 1.0 1.5 2.0 --out runs/starts/expert.npz
    env = LabEnv(subtasks=(2, 4, 6), start_bank=StartBank.load(path), played_start_fraction=0.5)

Each entry is the scene at the first step of a long-horizon episode in which the scene's
progress pointer reaches manipulation m (m = 2..7; manipulation 1 always starts a case):
  qpos     (N, nq) float32  the true configuration then (velocities are not kept: a
                            played start begins at rest, as placed starts do)
  home     (N, 3)  float32  the long-horizon episode's start of the gripper, which S
                            shows as "home" and to which the case must return
  subtask  (N,)    int32    m
`StartBank.sample` picks an entry of a given manipulation uniformly, inside jit.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

MANIPULATIONS = 8  # pointer values 0..7 index the per-manipulation tables (0 unused)


class StartBankError(ValueError):
  """A missing or malformed start-bank file; the message names the path and the fix."""


@dataclasses.dataclass(frozen=True)
class StartBank:
  qpos: np.ndarray  # (N, nq) float32
  home: np.ndarray  # (N, 3) float32
  subtask: np.ndarray  # (N,) int32, 2..7
  meta: dict = dataclasses.field(default_factory=dict, compare=False)

  def __post_init__(self):
    n = len(self.subtask)
    if self.qpos.ndim != 2 or self.qpos.shape[0] != n or self.home.shape != (n, 3):
      raise StartBankError(f"start bank arrays disagree: qpos {self.qpos.shape}, home "
                           f"{self.home.shape}, subtask {self.subtask.shape}")
    if n and (self.subtask.min() < 2 or self.subtask.max() > 7):
      raise StartBankError(f"start bank subtasks must lie in 2..7, got {sorted(set(self.subtask.tolist()))}")

  def __len__(self) -> int:
    return len(self.subtask)

  def counts(self) -> dict[int, int]:
    """{manipulation: entries}."""
    return {m: int((self.subtask == m).sum()) for m in range(2, 8)}

  # ------------------------------------------------------------------ sampling (jit)
  def sample(self, subtask: jax.Array, key: jax.Array):
    """subtask () int32 -> (qpos (nq,), home (3,), available () bool): a uniform entry
    of that manipulation; available is False (and the arrays are row 0's) when the bank
    has none."""
    order = np.argsort(self.subtask, kind="stable")
    counts = np.bincount(self.subtask, minlength=MANIPULATIONS)[:MANIPULATIONS]
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    qpos, home = jnp.asarray(self.qpos[order]), jnp.asarray(self.home[order])
    count = jnp.asarray(counts, jnp.int32)[subtask]
    pick = jax.random.randint(key, (), 0, jnp.maximum(count, 1))
    row = jnp.where(count > 0, jnp.asarray(offsets, jnp.int32)[subtask] + pick, 0)
    return qpos[row], home[row], count > 0

  # ------------------------------------------------------------------ file
  def save(self, path: str) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez_compressed(tmp, qpos=self.qpos.astype(np.float32), home=self.home.astype(np.float32),
                        subtask=self.subtask.astype(np.int32), meta_json=np.asarray(json.dumps(self.meta)))
    os.replace(tmp, path)

  @classmethod
  def load(cls, path: str) -> "StartBank":
    make = "python -m envs.lab.start_bank --out " + path
    if not os.path.exists(path):
      raise StartBankError(f"start bank {path!r} not found; make it with: {make}")
    try:
      with np.load(path, allow_pickle=False) as f:
        bank = cls(qpos=np.asarray(f["qpos"], np.float32), home=np.asarray(f["home"], np.float32),
                   subtask=np.asarray(f["subtask"], np.int32), meta=json.loads(str(f["meta_json"])))
    except (KeyError, ValueError, OSError) as e:
      raise StartBankError(f"start bank {path!r} is malformed ({e}); remake it with: {make}") from None
    return bank


# ---------------------------------------------------------------------- recording
def record(env, episodes: int, key: jax.Array, noise_levels: Sequence[float] = (0.5,),
           successful_only: bool = True, policy=None, step_env=None) -> StartBank:
  """Play `episodes` long-horizon episodes per noise level on `env` (a LabEnv with case= or
  cases=) and keep, per episode, the scene at the first step the pointer reaches each
  manipulation after the one it started at. successful_only: keep entries of episodes
  that finished only (a failed episode's later scenes may be half-done).
  policy: who plays, in experts_rollout.make_rollout's init / act interface (default the
  scripted expert); step_env: the env its actions step (default env; a learned hierarchy
  passes the wrapper that turns its planner's output into the hand's action)."""
  from envs.lab.experts import scripted_policy
  from envs.lab.experts_rollout import make_rollout

  if not env.long_horizon:
    raise ValueError("record needs a long-horizon LabEnv (case= or cases=)")
  from envs.lab import noise as noise_mod

  policy = scripted_policy(env) if policy is None else policy
  step_env = env if step_env is None else step_env
  # One program for every level: the level is per-world data of the reset (a host-exact
  # table row), so episode i of level j is the one a rollout of level j alone would play
  # from key split(fold_in(key, j), episodes)[i].
  table = noise_mod.levels(noise_levels)
  keys = jnp.concatenate([jax.random.split(jax.random.fold_in(key, j), episodes)
                          for j in range(len(noise_levels))])
  level_of = jnp.repeat(jnp.arange(len(noise_levels), dtype=jnp.int32), episodes)
  reset = jax.vmap(lambda k, j: env.reset_to(k, noise_cm=noise_mod.pick(table, j)))
  run = make_rollout(step_env, policy, reset=lambda ks: reset(ks, level_of), record_starts=True)
  out = jax.device_get(run(keys))
  taken = out["start_taken"]  # (n, 8) bool
  if successful_only:
    taken = taken & out["success"][:, None]
  worlds, manip = np.nonzero(taken)  # row-major: level, then episode, then manipulation
  return StartBank(qpos=out["start_qpos"][worlds, manip].astype(np.float32),
                   home=out["start_home"][worlds].astype(np.float32), subtask=manip.astype(np.int32))


def load_for_cli(p: argparse.ArgumentParser, path: str, subtasks: Sequence[int],
                 leave_out_missing: bool = True) -> tuple:
  """(StartBank, subtasks) for a CLI's --start-bank: a missing or malformed file is p.error
  naming it; manipulations without played starts are left out with a message
  (leave_out_missing) or are an error."""
  try:
    bank = StartBank.load(path)
  except StartBankError as e:
    p.error(str(e))
  none = [s for s in subtasks if bank.counts().get(s, 0) == 0]
  if none and not leave_out_missing:
    p.error(f"{path} has no played starts of manipulation(s) {none}; pick --subtasks")
  if none:
    print(f"no played starts of manipulation(s) {none} in {path}: left out")
  subtasks = tuple(s for s in subtasks if s not in none)
  if not subtasks:
    p.error(f"{path} has no played starts of the manipulations asked for")
  return bank, subtasks


def recording_parser(prog: str, description: str) -> argparse.ArgumentParser:
  """The arguments of every bank recorder (this module's and hiker_jax.hierarchy_starts):
  --cases --episodes --noise --backend --seed --out; parse with parse_recording_args."""
  p = argparse.ArgumentParser(prog=prog, description=description)
  p.add_argument("--cases", type=int, nargs="+", default=[7], help="long-horizon cases played (default 7)")
  p.add_argument("--episodes", type=int, default=200, help="episodes per noise level")
  p.add_argument("--noise", type=float, nargs="+", default=[0.5], metavar="CM")
  p.add_argument("--backend", choices=("auto", "mjx", "mujoco"), default="auto")
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--out", required=True)
  return p


def parse_recording_args(p: argparse.ArgumentParser, argv: Optional[Sequence[str]]) -> argparse.Namespace:
  """Parsed and checked (a one-line error otherwise); backend "auto" resolved."""
  a = p.parse_args(argv)
  if a.episodes < 1:
    p.error(f"--episodes must be >= 1, got {a.episodes}")
  if not all(n >= 0 for n in a.noise):  # NaN too
    p.error(f"--noise must be >= 0 cm, got {a.noise}")
  if any(c not in range(1, 8) for c in a.cases):
    p.error(f"--cases must be in 1..7, got {a.cases}")
  if a.backend == "auto":
    a.backend = "mjx" if jax.default_backend() != "cpu" else "mujoco"
  return a


def save_recorded(bank: StartBank, a: argparse.Namespace, prog: str, argv: Optional[Sequence[str]],
                  seconds: float, **meta) -> None:
  """Save `bank` to a.out with the recording's settings and command as its metadata; say so."""
  meta = dict(meta, cases=a.cases, episodes=a.episodes, noise_cm=a.noise, seed=a.seed, backend=a.backend,
              command=f"{prog} " + " ".join(sys.argv[1:] if argv is None else argv))
  bank = dataclasses.replace(bank, meta=meta)
  bank.save(a.out)
  print(f"wrote {a.out}: {len(bank)} played starts {bank.counts()} in {seconds:.0f} s")


def main(argv: Optional[Sequence[str]] = None) -> int:
  prog = "python -m envs.lab.start_bank"
  p = recording_parser(prog, __doc__.split("\n\n")[0])
  a = parse_recording_args(p, argv)
  from envs.lab import LabEnv

  t0 = time.perf_counter()
  bank = record(LabEnv(cases=tuple(a.cases), backend=a.backend), a.episodes, jax.random.PRNGKey(a.seed), a.noise)
  save_recorded(bank, a, prog, argv, time.perf_counter() - t0)
  return 0


if __name__ == "__main__":
  sys.exit(main())
