"""The Python training loop: builds everything, then only calls the jitted iteration,
logs, checkpoints and stops on a non-finite loss (success is that of the training episodes).

    result = train(configs.get("skill1"), "runs/skill1")
    results = train_seeds(configs.get("skill1"), ["runs/s0", "runs/s1"], [0, 1])  # one program
"""
from __future__ import annotations

import collections
import dataclasses
import json
import os
import time
import typing
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from hiker_jax import checkpoint, configs
from hiker_jax.logging import RunLogger
from hiker_jax.nn import dykan
from hiker_jax.rl import actor_critic, parallel
from hiker_jax.rl.bc import Demonstrations
from hiker_jax.rl.trainer import TrainState, make_trainer

SUBTASK_NAMES = {1: "pull", 2: "pick_drop", 3: "rotate_open", 4: "pick_place",
                 5: "pick_insert", 6: "push", 7: "button"}


# A non-finite value in any of these stops the run (the parameters would be NaN next).
LOSSES = ("loss", "bc_loss", "disc_bce")


class TrainingDiverged(RuntimeError):
    """The loss became NaN or inf; the run stopped and kept its last good checkpoint."""


@dataclasses.dataclass
class TrainResult:
    state: TrainState
    history: list[dict]  # one dict of logged scalars per log interval
    run_dir: str


def on_accelerator() -> bool:
    return jax.default_backend() != "cpu"


def resolve_platform(config: configs.TrainConfig, say=print) -> configs.TrainConfig:
    """Fill backend="auto" and num_envs=None for this machine (and say so on CPU)."""
    accel = on_accelerator()
    backend = config.backend if config.backend != "auto" else ("mjx" if accel else "mujoco")
    num_envs = config.resolved_num_envs(accel)
    if not accel and (config.backend == "auto" or config.num_envs is None):
        say(f"No accelerator: using backend={backend!r} with {num_envs} worlds "
            f"(slow; --set backend=... num_envs=... to change).")
    return dataclasses.replace(config, backend=backend, num_envs=num_envs)


def make_lab_env(config: configs.TrainConfig):
    if config.is_planner:  # long-horizon episodes over frozen, mixed skills
        from hiker_jax import hierarchy

        return hierarchy.make_planner_env(config)
    from envs.lab import LabEnv
    from envs.lab.start_bank import StartBank, StartBankError

    bank = None
    if config.start_bank:
        try:
            bank = StartBank.load(config.start_bank)
        except StartBankError as e:
            raise FileNotFoundError(str(e)) from None
    return LabEnv(subtasks=tuple(config.subtasks), noise_cm=config.noise_cm, backend=config.backend,
                  robot=config.robot, start_bank=bank, played_start_fraction=config.played_start_fraction,
                  apart_start_fraction=config.apart_start_fraction)


def load_lab_demos(config: configs.TrainConfig, path: Optional[str] = None) -> Demonstrations:
    """The demonstration file `path` (default config.demos), restricted to the chain. A
    missing or malformed file raises FileNotFoundError naming the path and its command."""
    if config.is_planner:  # the long-horizon expert's states, labelled with the skill to use
        from hiker_jax import hierarchy

        return hierarchy.load_planner_demos(config)
    from envs.lab import demos as lab_demos

    try:
        data = lab_demos.load(path or config.demos)
    except lab_demos.DemoFileError as e:
        raise FileNotFoundError(str(e)) from None
    keep = np.isin(np.asarray(data.subtask), np.asarray(config.subtasks))
    starts = np.asarray(data.episode_start, bool)[keep]
    if keep.any():
        starts[0] = True
    return Demonstrations(
        obs=np.asarray(data.obs, np.float32)[keep],
        actions=np.asarray(data.actions, np.float32)[keep],
        subtask=np.asarray(data.subtask, np.int32)[keep],
        episode_start=starts,
    )


def _refuse_to_overwrite(run_dir: str) -> None:
    """A fresh run must not start in a folder that holds a run's checkpoints: raises
    FileExistsError (naming --resume) before its config.json or logs are touched."""
    if not os.path.isdir(os.path.join(run_dir, "checkpoints")):
        return
    ckpt = checkpoint.Checkpointer(run_dir)
    latest = ckpt.latest_step()
    ckpt.close()
    if latest is not None:
        raise FileExistsError(
            f"{run_dir} already holds checkpoints (latest: {latest}); "
            f"continue it with --resume {run_dir} or choose another --out"
        )


def save_config(config: configs.TrainConfig, run_dir: str) -> None:
    if jax.process_index() == 0:
        with open(os.path.join(run_dir, "config.json"), "w") as f:
            json.dump(config.to_dict(), f, indent=2)


def load_config(run_dir: str, flag: str = "--resume") -> configs.TrainConfig:
    """run_dir's config.json; flag names what pointed at run_dir in the error."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.exists(path):
        raise configs.ConfigError(f"{flag} {run_dir}: no config.json there (not a run directory)")
    with open(path) as f:
        raw = json.load(f)
    hints = typing.get_type_hints(configs.TrainConfig)
    fields = {}
    for key, value in raw.items():
        if key not in hints:
            raise configs.ConfigError(f"{path}: unknown key {key!r}")
        fields[key] = tuple(value) if isinstance(value, list) else value
    return configs.TrainConfig(**fields)


LEARNED = ("params", "net_state", "opt_state", "bc_opt_state", "disc_params", "disc_opt_state", "obs_stats")


def _fits(new_part, old_part) -> bool:
    return jax.tree.structure(new_part) == jax.tree.structure(old_part) and all(
        a.shape == b.shape for a, b in zip(jax.tree.leaves(new_part), jax.tree.leaves(old_part)))


def _onto(new_part, old_part):
    """old_part's values with new_part's dtypes and shardings (the fresh run's layout)."""
    return jax.tree.map(lambda n, o: jax.device_put(jnp.asarray(o, n.dtype), n.sharding), new_part, old_part)


def is_exported_policy(source_dir: str) -> bool:
    """An exported policy (policy_io; actor only) rather than a run with training checkpoints."""
    from hiker_jax import policy_io

    return not os.path.isdir(os.path.join(source_dir, "checkpoints")) and policy_io.is_exported(source_dir)


def check_init_source(source_dir: str) -> None:
    """A cheap check of init_from before anything is written or compiled: a run directory
    (config.json and checkpoints/) or an exported policy. Raises ConfigError."""
    if not os.path.isdir(source_dir):
        raise configs.ConfigError(f"init_from={source_dir}: no such directory")
    if is_exported_policy(source_dir):
        return
    if not os.path.exists(os.path.join(source_dir, "config.json")):
        raise configs.ConfigError(f"init_from={source_dir}: neither a run directory (no config.json) "
                                  f"nor an exported policy (python -m hiker_jax.policy_io)")
    if not os.path.isdir(os.path.join(source_dir, "checkpoints")):
        raise configs.ConfigError(f"init_from={source_dir}: a run directory without checkpoints/")


def init_actor_from_policy(source_dir: str, fresh: TrainState) -> TrainState:
    """`fresh` with the actor of an exported policy (hiker_jax.policy_io; e.g. a shipped
    skill under hiker_jax/checkpoints): its weights, DyKAN grid state, log std and
    observation normaliser. An export holds nothing else, so the critics, discriminator
    and optimisers start fresh."""
    from hiker_jax import policy_io

    try:
        policy = policy_io.load_policy(source_dir)
    except policy_io.PolicyLoadError as err:
        raise configs.ConfigError(f"init_from={source_dir}: {err}") from None
    parts = dict(actor=policy.actor_params, actor_state=policy.actor_state, log_std=policy.log_std,
                 obs_stats=policy.obs_stats)
    mine = dict(actor=fresh.params["actor"], actor_state=fresh.net_state["actor"], log_std=fresh.params["log_std"],
                obs_stats=fresh.obs_stats)
    for name in parts:
        if not _fits(mine[name], parts[name]):
            raise configs.ConfigError(f"init_from={source_dir}: its {name} does not fit this run's networks")
    parts = {k: _onto(mine[k], v) for k, v in parts.items()}
    params = dict(fresh.params, actor=parts["actor"], log_std=parts["log_std"])
    net_state = dict(fresh.net_state, actor=parts["actor_state"])
    return fresh.replace(params=params, net_state=net_state, obs_stats=parts["obs_stats"])


def init_learned_from(source_dir: str, fresh: TrainState, make_env=make_lab_env) -> TrainState:
    """`fresh` (a new run's initial state) with the LEARNED parts of source_dir's latest
    checkpoint: networks, optimisers, observation normaliser, discriminator. The worlds,
    counters and rng stay fresh, so the source may differ in what its env state holds
    (e.g. trained on robot="hand", fine-tuned on "panda") and in num_envs; its networks
    must match this run's. The source's layout comes from its own config.json (traced
    with eval_shape, not compiled). A source without training checkpoints but with an
    exported policy (a shipped skill) gives the actor only (init_actor_from_policy)."""
    if is_exported_policy(source_dir):
        return init_actor_from_policy(source_dir, fresh)
    source = load_config(source_dir, flag="init_from")
    env = make_env(source)
    agent = actor_critic.build(source, env.observation_size, env.action_size,
                               configs.total_iterations(source))
    uses_demos = source.bc_strength > 0 or source.gail_strength > 0
    trainer = make_trainer(source, env, agent, source.num_envs, use_demos=uses_demos)
    device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
    abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
    abstract = checkpoint.abstract_like(abstract, jax.tree.map(lambda _: device, abstract))
    ckpt = checkpoint.Checkpointer(source_dir)
    try:
        old = ckpt.restore(abstract)
    finally:
        ckpt.close()
    parts = {}
    for name in LEARNED:
        new_part, old_part = getattr(fresh, name), getattr(old, name)
        if not _fits(new_part, old_part):
            raise configs.ConfigError(f"init_from={source_dir}: its {name} does not fit this run's networks")
        parts[name] = _onto(new_part, old_part)
    return fresh.replace(**parts)


def _write_pretrain_curve(run_dir: str, losses: np.ndarray) -> None:
    if jax.process_index() == 0:
        np.savetxt(os.path.join(run_dir, "bc_pretrain_loss.csv"), losses, header="bc_pretrain_loss", fmt="%.6g",
                   comments="")


class EpisodeWindow:
    """Per-subtask episode sums over the last log intervals that together span at least one
    episode cap of decisions (the last interval alone where the cap or the spans are unknown).

    All worlds start together, so episodes that run to the time cap end in waves (every
    max_steps / unroll_length iterations) and one interval's success rate swings between
    the short successful episodes and a wave of timeouts. Over a window as long as the
    episode cap every start time is represented: `*_window/` columns are the honest curve.
    They are NaN until every world has played one episode cap (`episode_cap` decisions;
    `world_decisions`, given with each interval, is the worlds' age): before that only the
    short, mostly successful episodes have ended (a BC-started run would read ~100 %). A
    resumed run refills it from its metrics.csv (`logged_intervals`); without one it reads
    NaN again until its intervals span one cap."""

    def __init__(self, episode_cap: int = 0):
        self.episode_cap = int(episode_cap)
        self.world_decisions: Optional[int] = None
        self._rows: list = []

    def add(self, episodes, returns, successes, world_decisions: Optional[int] = None,
            decisions: Optional[int] = None) -> None:
        """decisions: the interval's length per world (default: the worlds' age since the
        last add). The window is kept by decisions, not by a count of intervals: a run's
        short last interval (157 iterations logged every 10) must not push out the interval
        that held the previous wave of timeouts, or the last point reads mostly successes
        (2,048 worlds, 3.2 M env steps: 25 % before it, 54 % at it)."""
        if decisions is None and world_decisions is not None:
            decisions = world_decisions - (self.world_decisions or 0)
        self._rows.append((np.asarray(episodes, np.float64), np.asarray(returns, np.float64),
                           np.asarray(successes, np.float64), decisions))
        spans = [r[3] for r in self._rows]
        if self.episode_cap > 0 and None not in spans:
            while len(self._rows) > 1 and sum(spans[1:]) >= self.episode_cap:
                self._rows.pop(0); spans.pop(0)
        else:
            self._rows = self._rows[-1:]
        self.world_decisions = world_decisions

    def scalars(self, config) -> dict[str, float]:
        episodes, returns, successes = (sum(r[i] for r in self._rows) for i in range(3))
        out, nan = {}, float("nan")
        spans = [r[3] for r in self._rows]
        if ((self.world_decisions is not None and self.world_decisions < self.episode_cap)
                or (self.episode_cap > 0 and None not in spans and sum(spans) < self.episode_cap)):
            # not yet one episode cap since the worlds started, or since a resume emptied the window
            episodes = np.zeros_like(episodes)
        for i, s in enumerate(config.subtasks):
            name = f"{s}_{SUBTASK_NAMES[s]}"
            out[f"reward_window/{name}"] = float(returns[i] / episodes[i]) if episodes[i] > 0 else nan
            out[f"success_window/{name}"] = float(successes[i] / episodes[i]) if episodes[i] > 0 else nan
        total = episodes.sum()
        out["reward_window/mean"] = float(returns.sum() / total) if total > 0 else nan
        out["success_window/mean"] = float(successes.sum() / total) if total > 0 else nan
        return out


def logged_intervals(rows: list[dict], names: list[str], unroll_length: int, log_every_iterations: int):
    """EpisodeWindow.add's arguments (episodes, returns, successes, world_decisions, decisions)
    of each metrics.csv row (dicts of strings), with the row, from its per-interval columns
    (episodes/NAME, reward/NAME: mean return, success/NAME: rate; empty: no episode): how a
    resumed run refills its window and `analysis.rewindow_run` replays a log. A row a resume
    logged again (after a crash) counts once, the later one; a first row after a gap (a log
    that starts late) spans one log interval."""
    its = [int(float(r["iteration"])) for r in rows]
    last, later = [], float("inf")  # last[i]: no later row logged iteration its[i] or before it again
    for it in reversed(its):
        last.append(it < later)
        later = min(later, it)
    last.reverse()
    previous = None
    for i, row in enumerate(rows):
        if not last[i]:
            continue
        value = lambda key: float(row[key]) if row.get(key) not in ("", None, "nan") else 0.0
        episodes = np.array([value(f"episodes/{n}") for n in names])
        span = its[i] - previous if previous is not None else min(its[i], log_every_iterations)
        previous = its[i]
        yield row, (episodes, episodes * [value(f"reward/{n}") for n in names],
                    np.rint(episodes * [value(f"success/{n}") for n in names]), its[i] * unroll_length,
                    span * unroll_length)


def _refilled_window(window: EpisodeWindow, run_dir: str, config, start: int) -> EpisodeWindow:
    """A resumed run's window refilled from its metrics.csv up to the checkpoint's iteration,
    so that its windowed columns are those of the uninterrupted run (exactly so where the
    checkpoint fell on a logged row, as after a max_minutes stop)."""
    import csv

    path = os.path.join(run_dir, "metrics.csv")
    if not os.path.isfile(path):
        return window
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("iteration") and int(float(r["iteration"])) <= start]
    names = [f"{s}_{SUBTASK_NAMES[s]}" for s in config.subtasks]
    for _, interval in logged_intervals(rows, names, config.unroll_length, config.log_every_iterations):
        window.add(*interval)
    return window


def _scalars(config, history_sums: dict, count: int, window: Optional[EpisodeWindow] = None,
             world_decisions: Optional[int] = None) -> dict[str, float]:
    """Aggregate per-iteration metrics over a log interval into named scalars.
    world_decisions: decisions each world has played by the interval's end (EpisodeWindow)."""
    out = {}
    episodes = history_sums.pop("episodes")
    returns = history_sums.pop("episode_return_sum")
    successes = history_sums.pop("success_sum")
    if window is not None:
        window.add(episodes, returns, successes, world_decisions, decisions=count * config.unroll_length)
    nan = float("nan")  # no episode of that subtask ended in the interval
    for i, s in enumerate(config.subtasks):
        name = f"{s}_{SUBTASK_NAMES[s]}"
        out[f"reward/{name}"] = float(returns[i] / episodes[i]) if episodes[i] > 0 else nan
        out[f"success/{name}"] = float(successes[i] / episodes[i]) if episodes[i] > 0 else nan
        out[f"episodes/{name}"] = float(episodes[i])
    total = episodes.sum()
    out["reward/mean"] = float(returns.sum() / total) if total > 0 else nan
    out["success/mean"] = float(successes.sum() / total) if total > 0 else nan
    for key, value in history_sums.items():
        out[key] = float(value / count)
    if window is not None:
        out.update(window.scalars(config))
    return out


_Setup = collections.namedtuple("_Setup", "config env agent trainer mesh demo_arrays demos_device total_iterations")


def _set_up(config, run_dirs, env, demos, agent, resume, say) -> _Setup:
    """Validate, refuse to overwrite, build env, demos, networks and trainer (writes nothing)."""
    configs.validate(config)
    if not resume:
        for run_dir in run_dirs:
            _refuse_to_overwrite(run_dir)  # before anything is written or compiled
        if config.init_from:
            check_init_source(config.init_from)
    if config.backend == "auto" or config.num_envs is None:
        config = resolve_platform(config, say)
    uses_demos = config.bc_strength > 0 or config.gail_strength > 0
    if env is None:
        env = make_lab_env(config)
    if demos is None and uses_demos:
        demos = load_lab_demos(config)
    if demos is not None:
        demos.check_compatible(env.observation_size, env.action_size, config.subtasks)
    mesh = parallel.make_mesh()
    configs.check_batch(config, config.num_envs, mesh.size)
    total_iterations = configs.total_iterations(config)
    if agent is None:
        agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=demos is not None)
    demo_arrays = demos.as_jax() if demos is not None else None
    if demo_arrays is not None and config.bc_demos and config.bc_strength > 0:
        bc_set = load_lab_demos(config, config.bc_demos)
        bc_set.check_compatible(env.observation_size, env.action_size, config.subtasks)
        demo_arrays.update({"bc_" + k: v for k, v in bc_set.as_jax().items()})
        say(f"BC on {config.bc_demos} ({bc_set.num_steps} steps); GAIL on {config.demos}")
    demos_device = parallel.put_replicated(demo_arrays, mesh) if demo_arrays is not None else None
    say(f"config {config.name}:\n" + json.dumps(config.to_dict(), indent=2))
    return _Setup(config, env, agent, trainer, mesh, demo_arrays, demos_device, total_iterations)


def _check_pretrain_losses(losses, run_dir: str, say, where="") -> None:
    if not np.all(np.isfinite(losses)):
        raise TrainingDiverged(f"{run_dir}: bc_pretrain_loss is not finite (first bad step "
                               f"{int(np.argmin(np.isfinite(losses)))}); stopped before training")
    say(f"behaviour-cloning start{where}: loss {losses[0]:.4g} -> {losses[-1]:.4g}")
    _write_pretrain_curve(run_dir, losses)


class RunBook:
    """One run's host side: the log interval's sums, the episode window, the logger, its
    checkpoints and the stop on a non-finite loss (`train_seeds` keeps one per seed)."""

    def __init__(self, config, run_dir: str, ckpt, total_iterations: int, start: int, resume: bool,
                 grid_now: dict, episode_cap: int, progress: bool):
        self.config, self.run_dir, self.ckpt = config, run_dir, ckpt
        self.per_iteration = config.num_envs * config.unroll_length
        self.total_iterations = total_iterations
        self.logger = RunLogger(run_dir, total_iterations * self.per_iteration, start * self.per_iteration, progress)
        self.window = EpisodeWindow(episode_cap)
        if resume:
            self.window = _refilled_window(self.window, run_dir, config, start)
        self.history, self.sums, self.count = [], {}, 0  # history: one dict of scalars per log
        self.last_saved = start if resume else None
        self.grid_now = grid_now

    def record(self, it: int, metrics: dict, out_of_time: bool, state_of) -> None:
        """Iteration `it`'s host metrics: warnings, the NaN stop (TrainingDiverged), the log
        and, where due, a checkpoint of state_of() (called only then)."""
        dykan.warn_newly_saturated(self.grid_now, metrics)
        self.grid_now = metrics
        bad = [k for k in LOSSES if k in metrics and not np.isfinite(metrics[k])]
        if bad:
            where = (f"{self.ckpt.directory}/{self.last_saved}" if self.last_saved is not None
                     else "none (no checkpoint was written yet)")
            raise TrainingDiverged(
                f"{bad[0]} is {metrics[bad[0]]} at iteration {it} (env step "
                f"{(it + 1) * self.per_iteration}); stopped. Last good checkpoint: {where}"
            )
        for key, value in metrics.items():
            self.sums[key] = self.sums.get(key, 0.0) + np.asarray(value, np.float64)
        self.count += 1
        done = it + 1
        steps = done * self.per_iteration
        config = self.config
        # a run stopped by max_minutes logs its partial interval too
        if done % config.log_every_iterations == 0 or done == self.total_iterations or out_of_time:
            scalars = _scalars(config, self.sums, self.count, self.window, done * config.unroll_length)
            scalars["iteration"] = done
            self.history.append({"env_steps": steps, **scalars})
            self.logger.log(steps, scalars)
            self.sums, self.count = {}, 0
        else:
            self.logger.advance(steps)
        if done % config.checkpoint_every_iterations == 0 or done == self.total_iterations or out_of_time:
            self.save(done, state_of())

    def save(self, done: int, state) -> None:
        if self.last_saved != done:
            self.ckpt.save(done, state)
            self.last_saved = done

    def close(self) -> None:
        self.logger.close()
        self.ckpt.close()


def train(config: configs.TrainConfig, run_dir: str, *, env=None, demos: Optional[Demonstrations] = None,
          agent=None, resume: bool = False, stop_after_iterations: Optional[int] = None, progress: bool = True,
          say=print) -> TrainResult:
    """Train `config` into run_dir (config.json, checkpoints/, metrics.csv, tensorboard/,
    reward_curves.png). env/demos/agent default to the lab, its demonstration file and
    the registry networks. resume: continue from run_dir's latest checkpoint.
    stop_after_iterations: stop (with a checkpoint) after that many iterations in total,
    as an interrupted run would. Raises TrainingDiverged on a non-finite loss."""
    return _train(config, [run_dir], [config.seed], False, env, demos, agent, resume, stop_after_iterations,
                  progress, say)[0]


def train_seeds(config: configs.TrainConfig, run_dirs: typing.Sequence[str],
                seeds: Optional[typing.Sequence[int]] = None, *, env=None, demos: Optional[Demonstrations] = None,
                agent=None, resume: bool = False, stop_after_iterations: Optional[int] = None,
                progress: bool = True, say=print) -> list[TrainResult]:
    """`train` for several seeds in one program: TrainStates stacked on a leading seed axis,
    the iteration vmapped over it (one compile, all seeds' worlds one batch). run_dirs[k]
    gets seed k's run as `train` writes it (its seed in config.json, a plain TrainState's
    checkpoints), resumable, exportable and evaluable alone; its numbers are `train`'s up to
    batched float rounding. resume: continue all run_dirs (at one iteration, configs
    `config`'s but for the seed, read from them). A non-finite loss in one seed stops all,
    the others saved first. One TrainResult a seed."""
    run_dirs = list(run_dirs)
    if resume:
        loaded = [load_config(d) for d in run_dirs]
        differ = [d for d, c in zip(run_dirs, loaded)
                  if configs.program_part(c) != configs.program_part(dataclasses.replace(config, seed=c.seed))]
        if differ:
            raise configs.ConfigError(f"--resume: {', '.join(differ)} differ from {run_dirs[0]} beyond their seeds")
        seeds = [c.seed for c in loaded]
    seeds = [int(s) for s in (seeds or [])]
    if len(run_dirs) != len(seeds) or len(set(run_dirs)) != len(run_dirs) or not seeds:
        raise configs.ConfigError(f"train_seeds: one distinct run directory per seed (seeds {seeds}, "
                                  f"run directories {run_dirs})")
    return _train(config, run_dirs, seeds, True, env, demos, agent, resume, stop_after_iterations, progress, say)


def seed_slice(state, k: int):
    """Seed k's TrainState out of a seed-stacked one (train_seeds): a plain run's state."""
    return jax.tree.map(lambda a: a[k], state)


def _train(config, run_dirs, seeds, stacked, env, demos, agent, resume, stop_after_iterations, progress, say):
    """train (stacked=False) and train_seeds (stacked on a seed axis)."""
    started = time.perf_counter()  # max_minutes counts from here: set-up, BC start, compiles
    setup = _set_up(dataclasses.replace(config, seed=seeds[0]), run_dirs, env, demos, agent, resume, say)
    config, trainer, mesh, demos_device = setup.config, setup.trainer, setup.mesh, setup.demos_device
    if stacked:
        init, pretrain, iteration, state_sh = parallel.compile_seeds(trainer, mesh, len(seeds))
        pick = seed_slice

        def stack(states):
            return jax.device_put(jax.tree.map(lambda *xs: jnp.stack(xs), *states), state_sh)
        keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    else:
        init, iteration, _ = parallel.compile_trainer(trainer, mesh)
        pretrain = parallel.compile_pretrain(trainer, mesh)
        pick, stack, keys = (lambda state, k: state), (lambda states: states[0]), jax.random.PRNGKey(seeds[0])
    configs_k = [dataclasses.replace(config, seed=s) for s in seeds]
    for run_dir, c in zip(run_dirs, configs_k):
        os.makedirs(run_dir, exist_ok=True)  # only now: a bad env, demo file or start bank wrote nothing
        save_config(c, run_dir)
    ckpts = [checkpoint.Checkpointer(d, keep=config.keep_checkpoints) for d in run_dirs]
    if resume:
        single_sh = parallel.compile_trainer(trainer, mesh)[2]  # a run's checkpoint holds one seed
        abstract = checkpoint.abstract_like(jax.eval_shape(trainer.init, jax.random.PRNGKey(0)), single_sh)
        restored = [c.restore(abstract) for c in ckpts]
        where = sorted({int(s.iteration) for s in restored})
        if len(where) > 1:
            raise configs.ConfigError(f"--resume {' '.join(run_dirs)}: the runs stopped at different "
                                      f"iterations {where}; resume each on its own")
        state = stack(restored)
        say(f"resumed {', '.join(run_dirs)} at iteration {where[0]}, env step {int(restored[0].env_steps)}")
    else:
        state = init(keys)
        if config.init_from:
            state = stack([init_learned_from(config.init_from, pick(state, k), make_lab_env)
                           for k in range(len(seeds))])
            say(f"initialised from {config.init_from}'s {_init_from_what(config.init_from)}; fresh worlds and counters")
        elif _announce_pretrain(config, setup, say):
            state, pre = pretrain(state, demos_device)
            losses = np.asarray(jax.device_get(pre["bc_pretrain_loss"])).reshape(len(seeds), -1)
            for k, run_dir in enumerate(run_dirs):
                _check_pretrain_losses(losses[k], run_dir, say, f" ({run_dir})" * stacked)

    # DyKAN windows that reached max_basis: warned of here, once a layer (a resumed run did before)
    stats = jax.vmap(setup.agent.stats) if stacked else setup.agent.stats  # (KAN's reduce over channels)
    grid_now = jax.device_get(stats(state.params, state.net_state))
    if not resume:
        dykan.warn_newly_saturated({}, grid_now)
    total_iterations = setup.total_iterations
    if stop_after_iterations is not None:
        total_iterations = min(total_iterations, stop_after_iterations)
    start = int(np.asarray(state.iteration).reshape(-1)[0])
    if start < total_iterations:
        precision = getattr(getattr(setup.env, "physics", None), "matmul_precision", None)  # MJX only
        say(f"{total_iterations - start} iterations of {config.num_envs * config.unroll_length} env steps "
            f"({config.num_envs} worlds x {config.unroll_length}"
            + (f", x {len(seeds)} seeds in one program" if stacked else "") + "); the first one compiles."
            + (f" MJX physics at matmul precision {precision!r}." if precision else ""))
    cap = getattr(setup.env, "max_steps", 0) or 0  # episode cap, decisions (lab: 800 / 2400)
    books = [RunBook(c, d, ck, total_iterations, start, resume, pick(grid_now, k), cap, progress and k == 0)
             for k, (c, d, ck) in enumerate(zip(configs_k, run_dirs, ckpts))]
    try:
        for it in range(start, total_iterations):
            state, metrics = iteration(state, demos_device)
            metrics = jax.device_get(metrics)
            out_of_time = config.max_minutes is not None and time.perf_counter() - started > 60.0 * config.max_minutes
            diverged = {}  # seed index -> its TrainingDiverged
            for k, book in enumerate(books):
                try:
                    book.record(it, pick(metrics, k), out_of_time, lambda k=k: pick(state, k))
                except TrainingDiverged as err:
                    diverged[k] = err
            if diverged and not stacked:
                raise diverged[0]
            if diverged:
                healthy = [k for k in range(len(seeds)) if k not in diverged]
                for k in healthy:
                    books[k].save(it + 1, pick(state, k))
                raise TrainingDiverged("; ".join(f"{run_dirs[k]}: {diverged[k]}" for k in diverged) + (
                    f". Saved the other runs at iteration {it + 1} (continue each with --resume): "
                    + ", ".join(run_dirs[k] for k in healthy) if healthy else ""))
            if out_of_time:
                done = it + 1
                say(f"max_minutes={config.max_minutes} reached after iteration {done} (env step "
                    f"{done * config.num_envs * config.unroll_length}); stopped with a checkpoint "
                    f"(continue with --resume {' '.join(run_dirs)}).")
                break
    finally:
        for book in books:
            book.close()
    return [TrainResult(state=pick(state, k), history=b.history, run_dir=b.run_dir) for k, b in enumerate(books)]


def _init_from_what(source: str) -> str:
    return ("exported actor (weights, grid, log std, normaliser; fresh critics, discriminator, optimiser)"
            if is_exported_policy(source) else "latest checkpoint (networks, optimiser, normaliser, discriminator)")


def _announce_pretrain(config, setup: _Setup, say) -> bool:
    """Whether the run starts with behaviour cloning (and say so)."""
    if config.bc_pretrain_steps > 0 and setup.demos_device is not None:
        arrays = setup.demo_arrays
        say(f"behaviour-cloning start: {config.bc_pretrain_steps} steps on "
            f"{len(arrays.get('bc_obs', arrays['obs']))} demonstration steps")
        return True
    if config.bc_pretrain_steps > 0:
        say("bc_pretrain_steps ignored: this config uses no demonstrations "
            "(bc_strength and gail_strength are 0)")
    return False
