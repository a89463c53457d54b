"""Expert demonstrations: record (CLI) and load.

Record successful scripted-expert episodes (envs/lab/experts.py) as compact arrays in ONE
compressed .npz (no pickle):

    python -m envs.lab.demos --subtasks 1 3 5 7 --episodes 20 --noise 0.5 --out chain1.npz
    python -m envs.lab.demos --cases 1 2 3 4 5 6 7 --episodes 3 --noise 0.5 --out planner.npz
    python -m envs.lab.demos --subtasks 2 4 6 --episodes 200 --start-bank BANK.npz --out played2.npz

With --start-bank (skill demos) a share (--played-fraction, default 1) of the episodes
starts from scenes a chain played (envs/lab/start_bank.py; manipulation 1 keeps placed
ones). --apart-fraction: LabEnv(apart_start_fraction=...).

`--episodes` counts successful episodes per subtask (per case with --cases). An episode
that fails is dropped and replaced by one from a fresh key; keys are derived from --seed,
the subtask/case and the attempt round only, so the same command (same code, backend and
library versions) writes the same arrays, bit for bit.

Arrays, N = total decisions, rows of one episode contiguous, episodes in key order:
  obs            (N, OBS_SIZE) float16|float32  noisy state S the expert acted on
  actions        (N, 4) float32                 the expert's action
  subtask        (N,) int8   skill demos: the episode's subtask; case demos: the
                             long-horizon pointer info["subtask"] of that step (1..7)
  manip          (N,) int8   the manipulation the expert acted on (1..7)
  chain          (N,) int8   HIKER's dual-chain label of `manip`: 1 for 1,3,5,7, 2 for 2,4,6
  episode_start  (N,) bool   first row of an episode
  episode_group  (E,) int8   each episode's subtask (skill demos) or case (case demos)
  meta_json      () str      metadata: noise_cm, seed, backend, kind ("subtasks"|"cases"),
                             groups, episodes per group, attempts, obs layout, obs dtype,
                             scene file hash, library versions, the command line
`load(path)` returns a frozen `Demos`, raises `DemoFileError` (naming the path, the
problem and the command that makes it) for a missing or malformed file and warns when it
was recorded in another version of assets/lab.xml.

obs float16 (the default, --obs-dtype): its rounding (relative 2^-11, < 0.4 mm on any
distance in the lab) is far below the 0.5 cm noise of S (tested, with the expert's actions
from rounded S).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import shlex
import sys
import warnings
import zipfile
from typing import Optional, Sequence

import numpy as np

DATA_DIR = os.path.join(os.path.dirname(__file__), "data")
FORMAT_VERSION = 1
DEFAULT_SETS = {
    "chain1.npz": "python -m envs.lab.demos --subtasks 1 3 5 7 --episodes 10 --noise 0.5 --seed 0 --out envs/lab/data/chain1.npz",
    "chain2.npz": "python -m envs.lab.demos --subtasks 2 4 6 --episodes 10 --noise 0.5 --seed 0 --out envs/lab/data/chain2.npz",
    "planner.npz": "python -m envs.lab.demos --cases 1 2 3 4 5 6 7 --episodes 1 --noise 0.5 --seed 0 --out envs/lab/data/planner.npz",
}
ARRAYS = {  # name -> (dtypes allowed, trailing shape; None = OBS_SIZE)
    "obs": (("float16", "float32"), (None,)),
    "actions": (("float32",), (4,)),
    "subtask": (("int8",), ()),
    "manip": (("int8",), ()),
    "chain": (("int8",), ()),
    "episode_start": (("bool",), ()),
}


class DemoFileError(ValueError):
  """A demonstration file is missing or malformed."""


@dataclasses.dataclass(frozen=True)
class Demos:
  """Loaded demonstrations (see module docstring for the arrays)."""

  obs: np.ndarray
  actions: np.ndarray
  subtask: np.ndarray
  manip: np.ndarray
  chain: np.ndarray
  episode_start: np.ndarray
  episode_group: np.ndarray
  meta: dict
  path: str

  @property
  def num_steps(self) -> int:
    return int(self.obs.shape[0])

  @property
  def num_episodes(self) -> int:
    return int(self.episode_start.sum())

  def episodes(self):
    """Yields (start, stop) row ranges of the episodes."""
    starts = np.flatnonzero(self.episode_start)
    stops = np.append(starts[1:], self.num_steps)
    return list(zip(starts.tolist(), stops.tolist()))


def _command_for(path: str) -> str:
  name = os.path.basename(path)
  if name in DEFAULT_SETS:
    return DEFAULT_SETS[name].replace("envs/lab/data/" + name, path)
  # a name we do not know: the command for each kind of file (skill chains, a planner's)
  return (f"python -m envs.lab.demos --subtasks 1 3 5 7 --episodes 20 --noise 0.5 --out {path} "
          f"(chain 2: --subtasks 2 4 6; a planner's long-horizon demos: --cases 1 2 3 4 5 6 7)")


def default_path(name: str) -> str:
  """Path of a shipped set: 'chain1', 'chain2' or 'planner'."""
  valid = sorted(n[:-4] for n in DEFAULT_SETS)
  if name not in valid:
    raise ValueError(f"unknown demonstration set {name!r}; valid: {', '.join(valid)}")
  return os.path.join(DATA_DIR, name + ".npz")


def load(path: str) -> Demos:
  """Loads a demonstration file (allow_pickle=False). Raises DemoFileError."""
  from envs.lab.observation import OBS_SIZE

  remake = f"make it with: {_command_for(path)}"
  if not os.path.isfile(path):
    raise DemoFileError(f"demonstration file {path!r} does not exist; {remake}")
  if not zipfile.is_zipfile(path):
    raise DemoFileError(f"demonstration file {path!r} is not an .npz archive (or is truncated); {remake}")
  try:
    with np.load(path, allow_pickle=False) as z:
      data = {k: z[k] for k in z.files}
  except Exception as e:
    if isinstance(e, ValueError) and "allow_pickle" in str(e):  # an object array: loading it would unpickle
      raise DemoFileError(f"demonstration file {path!r} holds pickled (object) arrays, which are not "
                          f"loaded; {remake}") from e
    raise DemoFileError(f"demonstration file {path!r} could not be read ({e}); {remake}") from e  # damaged
  missing = [k for k in (*ARRAYS, "episode_group", "meta_json") if k not in data]
  if missing:
    raise DemoFileError(f"demonstration file {path!r} lacks array(s) {missing}; {remake}")
  n = data["obs"].shape[0] if data["obs"].ndim else -1
  for name, (dtypes, trail) in ARRAYS.items():
    a = data[name]
    shape = (n,) + tuple(OBS_SIZE if t is None else t for t in trail)
    if a.dtype.name not in dtypes or a.shape != shape:
      raise DemoFileError(
          f"demonstration file {path!r}: array {name!r} has shape {a.shape} dtype {a.dtype}, expected "
          f"shape {shape} dtype {' or '.join(dtypes)}; {remake}")
  try:
    meta = json.loads(str(data["meta_json"]))
  except json.JSONDecodeError as e:
    raise DemoFileError(f"demonstration file {path!r}: meta_json is not valid JSON ({e}); {remake}") from e
  starts = data["episode_start"]
  if n > 0 and not starts[0]:
    raise DemoFileError(f"demonstration file {path!r}: episode_start[0] must be True; {remake}")
  if data["episode_group"].shape != (int(starts.sum()),) or data["episode_group"].dtype != np.int8:
    raise DemoFileError(f"demonstration file {path!r}: episode_group must be int8 with one entry per "
                        f"episode ({int(starts.sum())}), got {data['episode_group'].shape} "
                        f"{data['episode_group'].dtype}; {remake}")
  if meta.get("obs_size") != OBS_SIZE:
    raise DemoFileError(f"demonstration file {path!r} was recorded with obs_size {meta.get('obs_size')}, "
                        f"the environment now has {OBS_SIZE}; {remake}")
  if meta.get("scene_sha256_16") != _scene_hash():
    warnings.warn(f"demonstration file {path!r} was recorded in another version of the lab scene "
                  f"(assets/lab.xml {meta.get('scene_sha256_16')}, now {_scene_hash()}); to match the "
                  f"current scene, {remake}", stacklevel=2)
  return Demos(obs=data["obs"], actions=data["actions"], subtask=data["subtask"], manip=data["manip"],
               chain=data["chain"], episode_start=starts, episode_group=data["episode_group"],
               meta=meta, path=path)


# ----------------------------------------------------------------------------- recording
def _scene_hash() -> str:
  from envs.lab import scene

  with open(scene.ASSET, "rb") as f:
    return hashlib.sha256(f.read()).hexdigest()[:16]


def record(subtasks: Optional[Sequence[int]] = None, cases: Optional[Sequence[int]] = None,
           episodes: int = 20, noise_cm: float = 0.5, seed: int = 0, backend: str = "mujoco",
           obs_dtype: str = "float16", max_rounds: int = 10, nthread: Optional[int] = None,
           command: str = "", start_bank: Optional[str] = None, played_start_fraction: float = 1.0,
           apart_start_fraction: float = 0.0) -> dict:
  """Runs the expert until `episodes` successes per subtask (or case): the arrays `save`
  writes. Deterministic in (arguments, code, library versions)."""
  import jax

  from envs.lab import LabEnv
  from envs.lab.experts import scripted_policy
  from envs.lab.experts_rollout import make_rollout
  from envs.lab.start_bank import StartBank

  if (subtasks is None) == (cases is None):
    raise ValueError("give exactly one of subtasks= (skill demos) or cases= (long-horizon demos)")
  if episodes < 1:
    raise ValueError(f"episodes must be >= 1, got {episodes}")
  if obs_dtype not in ("float16", "float32"):
    raise ValueError(f"obs_dtype must be float16 or float32, got {obs_dtype!r}")
  kind = "subtasks" if cases is None else "cases"
  if start_bank is not None and kind == "cases":
    raise ValueError("start_bank= is for skill demos (subtasks=); long-horizon episodes play their own starts")
  if apart_start_fraction > 0 and kind == "cases":
    raise ValueError("apart_start_fraction= is for skill demos (subtasks=)")
  bank = None if start_bank is None else StartBank.load(start_bank)
  groups = tuple(int(g) for g in (subtasks if cases is None else cases))
  rows, episode_group, attempts = {}, [], {}
  for g in groups:
    env = (LabEnv(subtasks=(g,), noise_cm=noise_cm, backend=backend, nthread=nthread, start_bank=bank,
                  played_start_fraction=played_start_fraction, apart_start_fraction=apart_start_fraction)
           if kind == "subtasks"
           else LabEnv(case=g, noise_cm=noise_cm, backend=backend, nthread=nthread))
    run = make_rollout(env, scripted_policy(env), record=True)
    kept, tried = 0, 0
    for rnd in range(max_rounds):
      key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), g), rnd)
      out = jax.device_get(run(jax.random.split(key, episodes)))
      tried += episodes
      for i in np.flatnonzero(out["success"]):
        if kept == episodes:
          break
        add_episode(rows, out, i)
        episode_group.append(g)
        kept += 1
      if kept == episodes:
        break
    if kept < episodes:
      raise RuntimeError(f"{kind[:-1]} {g}: only {kept} of {episodes} successful episodes in "
                         f"{tried} attempts at noise {noise_cm} cm")
    attempts[str(g)] = tried
  meta = dict(kind=kind, groups=list(groups), episodes_per_group=episodes, attempts_per_group=attempts,
              noise_cm=noise_cm, seed=seed, backend=backend, command=command)
  if bank is not None:
    meta.update(start_bank=start_bank, played_start_fraction=played_start_fraction)
  if apart_start_fraction > 0:
    meta.update(apart_start_fraction=apart_start_fraction)
  return pack(rows, episode_group, obs_dtype, meta)


def add_episode(rows: dict, out: dict, i: int) -> None:
  """Appends episode i of a recorded rollout (experts_rollout.make_rollout) to `rows`."""
  n = int(out["length"][i])
  for name, key in (("obs", "obs"), ("actions", "action"), ("subtask", "pointer"), ("manip", "manip")):
    rows.setdefault(name, []).append(out[key][:n, i])
  rows.setdefault("episode_start", []).append(np.arange(n) == 0)


def pack(rows: dict, episode_group: Sequence[int], obs_dtype: str, meta: dict) -> dict:
  """The arrays `save` writes from per-episode rows {obs, actions, subtask, manip,
  episode_start: [(L_e, ...)]} and each episode's group; meta_json: `meta` + format facts."""
  import jax
  import mujoco

  from envs.lab.observation import OBS_LAYOUT, OBS_SIZE

  cat = lambda k, dtype: np.concatenate(rows[k]).astype(dtype)  # noqa: E731
  arrays = dict(obs=cat("obs", obs_dtype), actions=cat("actions", np.float32), subtask=cat("subtask", np.int8),
                manip=cat("manip", np.int8), episode_start=cat("episode_start", bool),
                episode_group=np.asarray(episode_group, np.int8))
  arrays["chain"] = np.where(arrays["manip"] % 2 == 1, 1, 2).astype(np.int8)
  meta = dict(meta, format_version=FORMAT_VERSION, obs_dtype=obs_dtype, obs_size=OBS_SIZE,
              obs_layout={k: [v.start, v.stop] for k, v in OBS_LAYOUT.items()},
              scene_sha256_16=_scene_hash(), mujoco=mujoco.__version__, jax=jax.__version__,
              num_steps=int(arrays["obs"].shape[0]), num_episodes=len(episode_group))
  arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True))
  return arrays


def save(path: str, arrays: dict) -> None:
  """Writes the arrays as a compressed .npz (the format of np.savez_compressed) with fixed
  zip timestamps, so equal arrays give equal bytes (np.savez_compressed stamps the time)."""
  d = os.path.dirname(os.path.abspath(path))
  os.makedirs(d, exist_ok=True)
  tmp = path + ".tmp"
  with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
    for name in sorted(arrays):
      info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
      info.compress_type = zipfile.ZIP_DEFLATED
      with zf.open(info, "w", force_zip64=True) as f:
        np.lib.format.write_array(f, np.asanyarray(arrays[name]), allow_pickle=False)
  os.replace(tmp, path)


def main(argv: Optional[Sequence[str]] = None) -> None:
  ap = argparse.ArgumentParser(prog="python -m envs.lab.demos", description=__doc__.split("\n\n")[0])
  grp = ap.add_mutually_exclusive_group(required=True)
  grp.add_argument("--subtasks", type=int, nargs="+", help="skill demos: subtasks 1..7")
  grp.add_argument("--cases", "--case", type=int, nargs="+", dest="cases",
                   help="long-horizon (planner) demos: evaluation cases 1..7")
  ap.add_argument("--episodes", type=int, default=20, help="successful episodes per subtask / case")
  ap.add_argument("--noise", type=float, default=0.5, help="observation noise n in cm")
  ap.add_argument("--seed", type=int, default=0)
  ap.add_argument("--backend", default="mujoco", choices=("mujoco", "mjx"))
  ap.add_argument("--obs-dtype", default="float16", choices=("float16", "float32"))
  ap.add_argument("--nthread", type=int, default=None, help="C MuJoCo threads (default: all cores)")
  ap.add_argument("--start-bank", default=None, help="skill demos: start from this bank's played scenes")
  ap.add_argument("--played-fraction", type=float, default=1.0, help="share of episodes started from the bank")
  ap.add_argument("--apart-fraction", type=float, default=0.0,
                  help="skill demos: share of placed starts with home drawn apart from the hand")
  ap.add_argument("--out", required=True, help="output .npz path")
  args = ap.parse_args(argv)
  if args.start_bank is not None and args.cases:
    ap.error("--start-bank is for skill demos (--subtasks); long-horizon episodes play their own starts")
  if not (math.isfinite(args.noise) and args.noise >= 0):
    ap.error(f"--noise {args.noise:g}: give a noise level in cm >= 0")
  if args.episodes < 1:
    ap.error(f"--episodes {args.episodes}: give at least 1")
  if not 0.0 <= args.played_fraction <= 1.0:
    ap.error(f"--played-fraction {args.played_fraction}: give a share in [0, 1]")
  if not 0.0 <= args.apart_fraction <= 1.0:
    ap.error(f"--apart-fraction {args.apart_fraction}: give a share in [0, 1]")
  if args.apart_fraction > 0 and args.cases:
    ap.error("--apart-fraction is for skill demos (--subtasks)")
  from envs.lab.tasks import SUBTASKS

  for name, vals in (("subtasks", args.subtasks), ("cases", args.cases)):
    bad = [v for v in (vals or []) if v not in SUBTASKS]
    if bad or (vals and len(set(vals)) != len(vals)):
      ap.error(f"--{name} {vals}: give distinct values from 1..7")
  argv_list = list(sys.argv[1:] if argv is None else argv)
  command = "python -m envs.lab.demos " + " ".join(shlex.quote(a) for a in argv_list)
  from envs.lab.start_bank import StartBankError

  try:
    arrays = record(subtasks=args.subtasks, cases=args.cases, episodes=args.episodes, noise_cm=args.noise,
                    seed=args.seed, backend=args.backend, obs_dtype=args.obs_dtype, nthread=args.nthread,
                    command=command, start_bank=args.start_bank, played_start_fraction=args.played_fraction,
                    apart_start_fraction=args.apart_fraction)
  except StartBankError as e:
    ap.error(str(e))
  save(args.out, arrays)
  meta = json.loads(str(arrays["meta_json"]))
  print(f"wrote {args.out}: {meta['num_episodes']} episodes, {meta['num_steps']} decisions, "
        f"{os.path.getsize(args.out) / 1024:.0f} KiB; attempts {meta['attempts_per_group']}")


if __name__ == "__main__":
  main()
