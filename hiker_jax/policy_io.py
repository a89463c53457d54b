"""Trained actors for inference: load them from a training run or a small exported copy.

A `Policy` is what acting needs and nothing more: the run's config, the actor network's
parameters and grid state (DyKAN / KAN collections), the log-std and the observation
normaliser. `mean(obs)` is the deterministic action (the policy mean) used by the frozen
skills inside the planner's environment and by evaluation.

Two on-disk forms, both a directory with the run's `config.json`:
  run directory    RUN/config.json + RUN/checkpoints/<iteration>/ (the full training
                   state of hiker_jax.checkpoint; the latest iteration is used)
  exported policy  DIR/config.json + DIR/policy.msgpack (flax.serialization: actor,
                   log_std, actor_state, obs_stats) + DIR/policy.json (where it came
                   from). Small (one file of arrays): what is shipped under
                   hiker_jax/checkpoints/. Exports made before 2026-12-22 hold the same
                   arrays as an orbax directory DIR/policy/; they still load, and
                   `--repack DIR` rewrites one in the one-file form, bit for bit.
A hierarchy (what evaluate.py loads) is DIR/planner/ + DIR/skill1/ .. DIR/skillK/
(exported policies, K = 2 for HIKER, 7 for ROMAN), or a planner's run directory whose
config names its skills' directories. Export a trained hierarchy for shipping with

    python -m hiker_jax.policy_io --planner-run runs/planner_seed0 --out hiker_jax/checkpoints/hiker
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import sys
import tempfile
from typing import Any, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
from flax import serialization

from hiker_jax import cli, configs
from hiker_jax.rl import normalize

POLICY_FILE = "policy.msgpack"  # an export's arrays
POLICY_SUBDIR = "policy"  # the same arrays in an export's older (orbax) form


class PolicyLoadError(FileNotFoundError):
    """A policy directory is missing or does not fit what was asked; names the path."""


@dataclasses.dataclass(frozen=True, eq=False)  # eq=False: hashed by identity (jit closures)
class Policy:
    """A trained actor. actor_params / actor_state: the actor's flax collections; log_std (A,);
    obs_stats: the normaliser the actor was trained with; source: the directory it came from."""

    config: configs.TrainConfig
    agent: Any  # hiker_jax.rl.actor_critic.ActorCritic (only its actor is used)
    actor_params: Any
    actor_state: Any
    log_std: jax.Array
    obs_stats: normalize.RunningStats
    source: str
    step: int  # training iteration of the checkpoint

    @property
    def observation_size(self) -> int:
        return int(self.obs_stats.mean.shape[-1])

    @property
    def action_size(self) -> int:
        return int(self.log_std.shape[-1])

    def mean(self, obs: jax.Array) -> jax.Array:
        """Deterministic action: obs (..., D) -> (..., A), unclipped policy mean."""
        lead = obs.shape[:-1]
        x = normalize.normalize(self.obs_stats, obs.reshape(-1, obs.shape[-1]),
                                self.config.normalize_observations)
        mean = self.agent.policy_mean({"actor": self.actor_params}, {"actor": self.actor_state}, x)
        return mean.reshape(lead + (mean.shape[-1],))


# ------------------------------------------------------------------------------ loading
def _read_config(path: str, hint: str) -> configs.TrainConfig:
    """The run's config.json as a TrainConfig. Keys this version does not know (a field
    renamed or dropped since the run was trained) are ignored: acting needs only the
    network and normaliser fields, and a shipped checkpoint should outlive such changes."""
    if not os.path.isdir(path):
        raise PolicyLoadError(f"{path}: no such directory{hint}")
    file = os.path.join(path, "config.json")
    if not os.path.exists(file):
        raise PolicyLoadError(f"{path}: no config.json (not a run directory or exported policy){hint}")
    try:
        with open(file) as f:
            raw = json.load(f)
        fields = {f.name for f in dataclasses.fields(configs.TrainConfig)}
        known = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items() if k in fields}
        return configs.TrainConfig(**known)
    except (TypeError, ValueError, AttributeError) as e:
        raise PolicyLoadError(f"{file}: unreadable ({e}){hint}") from None


def _restore(directory: str):
    """Restore an orbax StandardSave directory (nested dicts of arrays) onto this host's
    first device, whatever devices it was saved from: without a target orbax rebuilds the
    saved shardings, which fails ("Topology mismatch") for a run trained on a GPU or over
    several devices and read on a CPU. Leaves saved without a sharding (numpy arrays,
    Python scalars) come back as numpy arrays of their saved dtype (64-bit kept)."""
    directory = os.path.abspath(directory)
    device = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])

    def target(m):
        if getattr(m, "sharding", None) is not None:
            return jax.ShapeDtypeStruct(m.shape, m.dtype, sharding=device)
        return np.empty(m.shape, m.dtype)

    with ocp.StandardCheckpointer() as ckptr:
        saved = ckptr.metadata(directory)
        saved = getattr(saved, "item_metadata", saved)
        return ckptr.restore(directory, jax.tree.map(target, getattr(saved, "tree", saved)))


def is_exported(path: str) -> bool:
    """`path` is an exported policy (either form) rather than a run directory."""
    return (os.path.isfile(os.path.join(path, POLICY_FILE))
            or os.path.isdir(os.path.join(path, POLICY_SUBDIR)))


def _read_exported(path: str) -> dict:
    """An export's arrays as saved (weights still encoded): {actor, actor_state, log_std,
    obs_stats{count, mean, m2}}, from policy.msgpack or the older policy/ directory."""
    file = os.path.join(path, POLICY_FILE)
    if os.path.isfile(file):
        try:
            with open(file, "rb") as f:
                return serialization.msgpack_restore(f.read())
        except Exception as e:  # msgpack's errors (truncated, not msgpack) share no base class
            raise PolicyLoadError(f"{file}: unreadable ({type(e).__name__}: {e})") from None
    return _restore(os.path.join(path, POLICY_SUBDIR))


def _same_arrays(a, b) -> bool:
    """Same tree structure and, leaf by leaf, the same shape, dtype and bytes."""
    if jax.tree_util.tree_structure(a) != jax.tree_util.tree_structure(b):
        return False
    return all(np.asarray(x).shape == np.asarray(y).shape and np.asarray(x).dtype == np.asarray(y).dtype
               and np.asarray(x).tobytes() == np.asarray(y).tobytes()
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def checkpoint_iterations(path: str) -> list[int]:
    """The iterations of the checkpoints kept in run directory `path`, ascending."""
    root = os.path.join(path, "checkpoints")
    if not os.path.isdir(root):
        return []
    return sorted(int(d) for d in os.listdir(root) if d.isdigit())


def _checkpoint_dir(path: str, checkpoint: Optional[int] = None) -> Optional[tuple[int, str]]:
    """(iteration, directory) of run `path`'s checkpoint `checkpoint` (default: the latest);
    None when the run kept none."""
    kept = checkpoint_iterations(path)
    if checkpoint is None:
        if not kept:
            return None
        checkpoint = kept[-1]
    elif checkpoint not in kept:
        raise PolicyLoadError(f"{path}: no checkpoint at iteration {checkpoint} (kept: {kept})")
    return checkpoint, os.path.join(path, "checkpoints", str(checkpoint))


def best_checkpoint(path: str, key: str = "success/mean", episode_cap: int = 0) -> int:
    """The kept checkpoint of run `path` whose metrics.csv row (same iteration) has the
    highest `key` (the windowed training success by default; ties go to the later one).

    episode_cap: the episode cap in decisions; rows before every world has run that many
    decisions are skipped, because until then only the short (successful) episodes have
    ended and the windowed success is biased up. Model selection on the training curve
    only: no evaluation episode is used."""
    kept = checkpoint_iterations(path)
    if not kept:
        raise PolicyLoadError(f"{path}: no checkpoints/<iteration>/ to choose from")
    metrics = os.path.join(path, "metrics.csv")
    if not os.path.exists(metrics):
        raise PolicyLoadError(f"{path}: no metrics.csv to choose a checkpoint by")
    unroll = _read_config(path, "").unroll_length
    first = math.ceil(episode_cap / unroll)
    score: dict[int, float] = {}
    with open(metrics) as f:
        for row in csv.DictReader(f):
            value = row.get(key, "")
            if row.get("iteration") and value not in ("", None):
                score[int(float(row["iteration"]))] = float(value)
    scored = [it for it in kept if it >= first and it in score and math.isfinite(score[it])]
    if not scored:
        raise PolicyLoadError(
            f"{path}: none of the kept checkpoints {kept} from iteration {first} on (episode cap "
            f"{episode_cap} decisions / {unroll} per iteration) has a {key!r} value in metrics.csv")
    return max(scored, key=lambda it: (score[it], it))


def _arrays_from_dir(path: str, hint: str, checkpoint: Optional[int] = None) -> tuple[dict, int]:
    """{actor, actor_state, log_std, obs_stats{count, mean, m2}} and the training step."""
    if is_exported(path):
        if checkpoint is not None:
            raise PolicyLoadError(f"{path}: an exported policy has one checkpoint; iteration "
                                  f"{checkpoint} can only be chosen in a run directory")
        raw = _read_exported(path)
        raw["actor"] = _decode_weights(raw["actor"])  # float16 / int8 exports compute in float32
        meta_path = os.path.join(path, "policy.json")
        step = json.load(open(meta_path)).get("step", -1) if os.path.exists(meta_path) else -1
        return raw, int(step)
    latest = _checkpoint_dir(path, checkpoint)
    if latest is None:
        raise PolicyLoadError(
            f"{path}: no checkpoint (neither {POLICY_FILE} nor checkpoints/<iteration>/){hint}")
    step, directory = latest
    # CheckpointManager keeps the single item under "default"; the TrainState restores as
    # nested dicts of its fields.
    item = os.path.join(directory, "default")
    raw = _restore(item if os.path.isdir(item) else directory)
    return {
        "actor": raw["params"]["actor"],
        "actor_state": raw["net_state"]["actor"],
        "log_std": raw["params"]["log_std"],
        "obs_stats": raw["obs_stats"],
    }, step


def _shapes(tree) -> dict:
    return {jax.tree_util.keystr(p): tuple(np.shape(x)) for p, x in jax.tree_util.tree_leaves_with_path(tree)}


def _first_difference(expected: dict, found: dict) -> str:
    for key in sorted(set(expected) | set(found)):
        if expected.get(key) != found.get(key):
            return f"{key}: expected {expected.get(key, 'absent')}, found {found.get(key, 'absent')}"
    return "none"


def load_policy(
    path: str,
    *,
    observation_size: Optional[int] = None,
    action_size: Optional[int] = None,
    subtasks: Optional[Sequence[int]] = None,
    network: Optional[str] = None,
    train_hint: str = "",
    checkpoint: Optional[int] = None,
) -> Policy:
    """Load the actor of a run directory or exported policy at `path`.

    Checks (each failure a PolicyLoadError naming the path and what was expected): the
    directory and its checkpoint exist; the parameters fit the network its config.json
    names; and, when given, the observation size, action size, manipulations (the
    config's subtasks) and actor network name. train_hint: the command that makes `path`,
    appended to "missing" errors. checkpoint: a run directory's iteration to load
    (default: its latest; see `best_checkpoint`)."""
    from hiker_jax.rl import actor_critic

    hint = f"; make it with: {train_hint}" if train_hint else ""
    config = _read_config(path, hint)
    raw, step = _arrays_from_dir(path, hint, checkpoint)
    obs_size = int(np.shape(raw["obs_stats"]["mean"])[-1])
    act_size = int(np.shape(raw["log_std"])[-1])
    if observation_size is not None and obs_size != observation_size:
        raise PolicyLoadError(
            f"{path}: observation size {obs_size}, expected {observation_size} (the lab's state S)")
    if action_size is not None and act_size != action_size:
        raise PolicyLoadError(f"{path}: action size {act_size}, expected {action_size}")
    if subtasks is not None and tuple(config.subtasks) != tuple(subtasks):
        raise PolicyLoadError(
            f"{path}: trained on manipulations {tuple(config.subtasks)} ({config.name}), expected "
            f"{tuple(subtasks)}")
    if network is not None and config.actor_network != network:
        raise PolicyLoadError(f"{path}: actor network {config.actor_network!r}, expected {network!r}")

    agent = actor_critic.build(config, obs_size, act_size, configs.total_iterations(config))
    variables = jax.eval_shape(agent.actor.module.init, jax.random.PRNGKey(0), jnp.zeros((1, obs_size)))
    variables = dict(variables)
    expected_params = _shapes(variables.pop("params"))
    expected_state = _shapes(variables)
    found_params, found_state = _shapes(raw["actor"]), _shapes(raw["actor_state"])
    if expected_params != found_params or expected_state != found_state:
        diff = _first_difference({**expected_params, **expected_state}, {**found_params, **found_state})
        raise PolicyLoadError(
            f"{path}: the checkpoint does not fit network {config.actor_network!r} with hidden "
            f"{tuple(config.hidden)} named by its config.json (first difference {diff})")
    as_jax = lambda t: jax.tree.map(jnp.asarray, t)  # noqa: E731
    stats = raw["obs_stats"]
    return Policy(
        config=config,
        agent=agent,
        actor_params=as_jax(raw["actor"]),
        actor_state=as_jax(raw["actor_state"]),
        log_std=jnp.asarray(raw["log_std"]),
        obs_stats=normalize.RunningStats(
            count=jnp.asarray(stats["count"]), mean=jnp.asarray(stats["mean"]), m2=jnp.asarray(stats["m2"])),
        source=os.path.abspath(path),
        step=step,
    )


def load_for_cli(parser, path: str, checkpoint: Optional[int], subtasks) -> tuple[Policy, tuple[int, ...]]:
    """A CLI's --policy / --checkpoint / --subtasks: the policy and the manipulations (default:
    its chain), or the parser's one-line error naming what is wrong."""
    try:
        policy = load_policy(path, checkpoint=checkpoint)
    except PolicyLoadError as e:
        parser.error(str(e))
    subtasks = tuple(subtasks or policy.config.subtasks)
    if any(s < 1 or s > 7 for s in subtasks):
        parser.error(f"--subtasks must be in 1..7, got {list(subtasks)}")
    return policy, subtasks


def init_policy(config: configs.TrainConfig, observation_size: int, action_size: int, rng: jax.Array,
                obs_stats: Optional[normalize.RunningStats] = None, source: str = "<initialised>") -> Policy:
    """A freshly initialised (untrained) policy of `config`: for tests, smoke runs and as
    a stand-in skill. obs_stats: the normaliser (default: empty, i.e. identity)."""
    from hiker_jax.rl import actor_critic

    agent = actor_critic.build(config, observation_size, action_size, 1)
    # only the actor (jitted: one compile instead of op-by-op dispatch)
    variables = dict(jax.jit(agent.actor.module.init)(rng, jnp.zeros((1, observation_size), jnp.float32)))
    params = variables.pop("params")
    log_std = jnp.full((action_size,), config.init_log_std, jnp.float32)
    return Policy(config=config, agent=agent, actor_params=params, actor_state=variables,
                  log_std=log_std, obs_stats=obs_stats or normalize.init(observation_size),
                  source=source, step=0)


# ------------------------------------------------------------------------------ exporting
WEIGHT_DTYPES = ("float32", "float16", "int8")
_INT8_KEYS = {"int8", "scale"}  # an int8 leaf is stored as {"int8": q, "scale": s}


def _cast_floats(tree, dtype):
    return jax.tree.map(
        lambda x: np.asarray(x, dtype) if np.issubdtype(np.asarray(x).dtype, np.floating) else np.asarray(x), tree)


def _encode_weights(tree, weights_dtype: str):
    """float32: as is; float16: every float leaf halved; int8: every float matrix (ndim >= 2)
    quantised symmetrically per output column (the last axis), q = round(w / s) with
    s = max |w| / 127 over the other axes, vectors as float16."""
    if weights_dtype != "int8":
        return _cast_floats(tree, weights_dtype)

    def encode(x):
        x = np.asarray(x)
        if not np.issubdtype(x.dtype, np.floating):
            return x
        if x.ndim < 2:
            return x.astype(np.float16)
        scale = np.max(np.abs(x), axis=tuple(range(x.ndim - 1)), keepdims=True) / 127.0
        scale = np.where(scale > 0, scale, 1.0).astype(np.float32)
        return {"int8": np.clip(np.round(x / scale), -127, 127).astype(np.int8), "scale": scale}

    return jax.tree.map(encode, tree)


def _decode_weights(tree):
    """Inverse of _encode_weights, to float32 (any of the three forms)."""
    if isinstance(tree, dict):
        if set(tree) == _INT8_KEYS:
            return np.asarray(tree["int8"], np.float32) * np.asarray(tree["scale"], np.float32)
        return {k: _decode_weights(v) for k, v in tree.items()}
    x = np.asarray(tree)
    return x.astype(np.float32) if np.issubdtype(x.dtype, np.floating) else x


def _write_arrays(out_dir: str, tree: dict) -> None:
    """tree as out_dir/policy.msgpack, atomically: written to a temporary file beside it,
    synced, then renamed into place (a reader sees the whole file or none)."""
    handle, partial = tempfile.mkstemp(dir=out_dir, prefix=f".{POLICY_FILE}.", suffix=".partial")
    try:
        with os.fdopen(handle, "wb") as f:
            f.write(serialization.msgpack_serialize(jax.device_get(tree)))
            f.flush()
            os.fsync(f.fileno())
        os.replace(partial, os.path.join(out_dir, POLICY_FILE))
    except BaseException:
        if os.path.exists(partial):
            os.remove(partial)
        raise


def export_policy(policy: Policy, out_dir: str, config: Optional[configs.TrainConfig] = None,
                  weights_dtype: str = "float32") -> str:
    """Write the small inference copy of `policy` to out_dir (config.json, policy.msgpack,
    policy.json). config: what to write as config.json (default: the policy's own).
    weights_dtype "float16" stores the actor's parameters at half size, "int8" its weight
    matrices at a quarter (per-column scales; what is shipped for ROMAN's 3 x 256 MLPs, to
    keep the package small); they load as float32, so the shipped policy is the rounded
    one (its evaluation numbers are of that policy). The grid state, log-std and
    normaliser stay float32."""
    if weights_dtype not in WEIGHT_DTYPES:
        raise ValueError(f"weights_dtype {weights_dtype!r}; valid: {', '.join(WEIGHT_DTYPES)}")
    if is_exported(out_dir):
        raise FileExistsError(f"{out_dir} holds an exported policy; remove it or export elsewhere")
    os.makedirs(out_dir, exist_ok=True)
    tree = {
        "actor": _encode_weights(jax.device_get(policy.actor_params), weights_dtype),
        "actor_state": jax.device_get(policy.actor_state),
        "log_std": np.asarray(policy.log_std),
        "obs_stats": {"count": np.asarray(policy.obs_stats.count), "mean": np.asarray(policy.obs_stats.mean),
                      "m2": np.asarray(policy.obs_stats.m2)},
    }
    with open(os.path.join(out_dir, "config.json"), "w") as f:
        json.dump((config or policy.config).to_dict(), f, indent=2)
    with open(os.path.join(out_dir, "policy.json"), "w") as f:
        json.dump({"source": policy.source, "step": policy.step, "observation_size": policy.observation_size,
                   "action_size": policy.action_size, "weights_dtype": weights_dtype}, f, indent=2)
    _write_arrays(out_dir, tree)  # last: a folder with policy.msgpack is a whole export
    return out_dir


def repack_export(path: str) -> bool:
    """Rewrite an export's older policy/ directory (orbax) as policy.msgpack with the same
    arrays, bit for bit (checked before the directory is removed). False when `path` is
    already in the one-file form; a PolicyLoadError when it is no export, or when it holds
    both forms with different arrays (then nothing is changed)."""
    legacy, file = os.path.join(path, POLICY_SUBDIR), os.path.join(path, POLICY_FILE)
    if not os.path.isdir(path):
        raise PolicyLoadError(f"{path}: no such directory")
    if not os.path.isdir(legacy):
        if os.path.isfile(file):
            return False
        raise PolicyLoadError(f"{path}: no exported policy ({POLICY_FILE} or {POLICY_SUBDIR}/) to repack")
    tree = jax.device_get(_restore(legacy))
    if os.path.isfile(file):  # both forms: the one-file form is what loads; keep it if it agrees
        if not _same_arrays(tree, _read_exported(path)):
            raise PolicyLoadError(f"{path}: {POLICY_FILE} and {POLICY_SUBDIR}/ hold different arrays; "
                                  "left as it was (remove the one you do not want)")
        shutil.rmtree(legacy)
        return True
    _write_arrays(path, tree)
    if not _same_arrays(tree, _read_exported(path)):
        os.remove(file)
        raise PolicyLoadError(f"{path}: the repacked arrays differ from {POLICY_SUBDIR}/; left as it was")
    shutil.rmtree(legacy)
    return True


def exports_under(path: str) -> list[str]:
    """Every exported policy at or below `path` (itself, a hierarchy, a folder of them), sorted."""
    found = []
    for root, dirs, _ in os.walk(path):
        if is_exported(root):
            found.append(root)
            dirs[:] = []  # an export's policy/ is no folder of exports
    return sorted(found)


@dataclasses.dataclass(frozen=True, eq=False)
class Hierarchy:
    """A planner and its K frozen skills (planner output order)."""

    planner: Policy
    skills: tuple[Policy, ...]
    mixing: str
    source: str

    @property
    def memory(self) -> bool:
        """The planner also reads its previous weights (configs.TrainConfig.planner_memory)."""
        return bool(self.planner.config.planner_memory)


def load_hierarchy(path: str, *, observation_size: Optional[int] = None, train_hint: str = "") -> Hierarchy:
    """DIR/planner + DIR/skill1..K (exported), or a planner run directory (skills from its
    config.skill_runs). Every part is checked as in `load_policy`; observation_size: the
    lab's S, which the skills read (a memory planner reads S and its K previous weights)."""
    from hiker_jax import hierarchy

    hint = f"; make it with: {train_hint}" if train_hint else ""
    if not os.path.isdir(path):
        raise PolicyLoadError(f"{path}: no such directory{hint}")
    exported = os.path.isdir(os.path.join(path, "planner"))
    if exported:
        planner_dir = os.path.join(path, "planner")
        planner = load_policy(planner_dir, train_hint=train_hint)
        skill_dirs = [os.path.join(path, f"skill{k}") for k in range(1, len(planner.config.skill_runs) + 1)]
    elif os.path.exists(os.path.join(path, "config.json")):
        planner = load_policy(path, train_hint=train_hint)
        skill_dirs = list(planner.config.skill_runs)
    else:
        raise PolicyLoadError(f"{path}: no hierarchy here (neither planner/ nor a planner run's config.json){hint}")
    mixing = planner.config.mixing
    if mixing not in hierarchy.MIXINGS:
        raise PolicyLoadError(
            f"{planner.source}: config {planner.config.name!r} is not a planner (mixing={mixing!r}); "
            f"valid: {', '.join(hierarchy.MIXINGS)}")
    expected = hierarchy.skill_subtasks(mixing)
    if planner.action_size != len(expected) or len(skill_dirs) != len(expected):
        raise PolicyLoadError(
            f"{planner.source}: {planner.action_size} planner outputs and {len(skill_dirs)} skills; "
            f"mixing {mixing!r} needs {len(expected)}")
    obs_size = planner.observation_size - (len(expected) if planner.config.planner_memory else 0)
    if observation_size is not None and obs_size != observation_size:
        raise PolicyLoadError(f"{planner.source}: the planner reads a state of size {obs_size}, "
                              f"expected {observation_size} (the lab's state S)")
    skills = tuple(
        load_policy(d, observation_size=obs_size, action_size=4, subtasks=expected[k],
                    network=planner.config.skill_network or None,
                    # an exported hierarchy is re-exported whole; a run's skill is trained
                    train_hint=train_hint if exported else hierarchy.skill_train_command(mixing, k, d))
        for k, d in enumerate(skill_dirs, start=1))
    return Hierarchy(planner=planner, skills=skills, mixing=mixing, source=os.path.abspath(path))


def export_hierarchy(planner_run: str, out_dir: str, weights_dtype: str = "float32") -> str:
    """Export a trained planner run and the skills it was trained with into out_dir
    (planner/, skill1/ .. skillK/), the layout evaluate.py's --checkpoint reads."""
    h = load_hierarchy(planner_run)
    local = tuple(f"skill{k}" for k in range(1, len(h.skills) + 1))
    export_policy(h.planner, os.path.join(out_dir, "planner"),
                  config=dataclasses.replace(h.planner.config, skill_runs=local), weights_dtype=weights_dtype)
    for name, skill in zip(local, h.skills):
        export_policy(skill, os.path.join(out_dir, name), weights_dtype=weights_dtype)
    return out_dir


def main(argv=None) -> int:
    p = cli.ArgumentParser(
        prog="python -m hiker_jax.policy_io",
        description="Export trained policies for shipping: a hierarchy (planner + its skills) "
                    "or one skill run; or repack older exports into the one-file form.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--planner-run", help="a planner's run directory (exports planner/ and skill1..K/)")
    src.add_argument("--run", help="one skill's run directory (exports its actor only)")
    src.add_argument("--repack", nargs="+", metavar="DIR",
                     help="every export at or below each DIR whose arrays are an orbax policy/ "
                          "directory: rewrite it as policy.msgpack, same arrays bit for bit")
    p.add_argument("--out", help="e.g. hiker_jax/checkpoints/hiker (with --planner-run / --run)")
    p.add_argument("--weights-dtype", choices=WEIGHT_DTYPES, default=None,
                   help="float16 halves the files, int8 quarters the weight matrices (loaded back as "
                        "float32); default float32")
    p.add_argument("--checkpoint", default="latest",
                   help="with --run: 'latest', 'best' (the kept checkpoint with the highest windowed "
                        "training success in metrics.csv, from the first skill episode cap on) "
                        "or an iteration number")
    args = p.parse_args(argv)
    if args.repack:
        if args.out or args.checkpoint != "latest" or args.weights_dtype is not None:
            p.error("--repack rewrites exports in place, arrays unchanged: no --out, --checkpoint "
                    "or --weights-dtype")
        try:
            for path in args.repack:
                if not os.path.isdir(path):
                    p.error(f"{path}: no such directory")
                parts = exports_under(path)
                if not parts:
                    p.error(f"{path}: no exported policy at or below it")
                for part in parts:
                    print(f"{part}: {'repacked' if repack_export(part) else 'already one file'}")
        except (PolicyLoadError, OSError, ValueError) as e:
            p.error(str(e))
        return 0
    if not args.out:
        p.error("--out is required with --planner-run / --run")
    weights_dtype = args.weights_dtype or "float32"
    try:
        if args.planner_run:
            if args.checkpoint != "latest":
                p.error("--checkpoint goes with --run (a hierarchy exports its planner's latest)")
            export_hierarchy(args.planner_run, args.out, weights_dtype)
        else:
            if args.checkpoint == "latest":
                chosen = None
            elif args.checkpoint == "best":
                from envs.lab.config import LabTiming

                chosen = best_checkpoint(args.run, episode_cap=LabTiming().skill_steps)
            elif args.checkpoint.isdigit():
                chosen = int(args.checkpoint)
            else:
                p.error(f"--checkpoint {args.checkpoint!r}: expected 'latest', 'best' or an iteration number")
            policy = load_policy(args.run, checkpoint=chosen)
            export_policy(policy, args.out, weights_dtype=weights_dtype)
            print(f"checkpoint: iteration {policy.step} of {checkpoint_iterations(args.run)}")
    except (PolicyLoadError, FileExistsError) as e:
        p.error(str(e))
    print(f"exported {args.planner_run or args.run} -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
