"""Long-horizon evaluation (paper V-C, Fig. 6): success of a method per (noise, case) cell.

A cell is `episodes` long-horizon episodes of one case at one noise level. The cells of a
group run in ONE jitted, vmapped program over a pool of worlds: a lax.while_loop over
decisions in which a world whose episode ends (success, failure or the 240 s cap of 2400
decisions) starts the next episode not yet played, of any cell of the group, so the batch
stays full and no world idles behind a slow straggler until the last episodes (idle worlds
are then frozen); the loop stops once every episode has ended. Why a pool: MJX pays for
every world of the batch at every step, finished or not, and a cell of 1,000 episodes
would otherwise run to the cap whenever one of them fails; and larger batches step faster
per world (see DEFAULT_WORLDS). Case and noise level are data of the reset
(LabEnv.reset_to(key, case=..., noise_cm=...), envs/lab/noise.py: a world keeps its
episode's level in state.info), so a group compiles once: for "hiker" and "roman" the
group is every (noise, case) cell of the method (one program per method); for "expert" it
is every case of one noise level (one program per noise level), because the scripted
expert's noise-aware tolerances are constants of its policy (experts.py reads
env.noise_cm). A level given as data gives bit-identical noise to the same level given to
LabEnv's constructor; a case given as data builds LabEnv(case=c)'s start scene up to
float32 rounding (envs/lab/env.py; XLA may fuse a reset differently in two methods'
programs), so every method meets the same start scenes up to that rounding. The Python side
calls the program in chunks of `chunk` decisions only to move the progress bar.

Methods: "hiker" (planner + 2 DyKAN skills), "roman" (planner + 7 MLP skills), both
deterministic (policy means), and "expert" (envs.lab.experts' long-horizon scripted
policy, the upper-bound row). Seeds: episode i of cell (case, noise) resets from
split(fold_in(fold_in(PRNGKey(seed), case), 1000 noise), episodes)[i] (its observation
noise follows from that key), the same for every method and pool size, so methods meet
the same episodes (a paired comparison).

    cells = evaluate(["hiker"], noises=[2.0], cases=range(1, 8), episodes=1000, backend="mjx",
                     checkpoints={"hiker": "hiker_jax/checkpoints/hiker"})
    print(format_table(cells)); write_json(cells, "out.json", meta); plot_heatmap(cells, "out.png")
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, NamedTuple, Optional, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

METHODS = ("hiker", "roman", "expert")
METHOD_LABELS = {"hiker": "HIKER", "roman": "ROMAN", "expert": "Expert"}
NOISE_LEVELS = (0.5, 1.0, 1.5, 2.0)  # cm, the paper's Fig. 6
CASES = (1, 2, 3, 4, 5, 6, 7)
# Shipped with the package (pyproject's package-data), found wherever it is installed.
CHECKPOINT_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "checkpoints")
DEFAULT_CHECKPOINTS = {m: os.path.join(CHECKPOINT_ROOT, m) for m in ("hiker", "roman")}
TRAIN_COMMANDS = {
    "hiker": ("python train.py --config skill1 --out runs/skill1_seed0 && "
              "python train.py --config skill2 --out runs/skill2_seed0 && "
              "python train.py --config planner --out runs/planner_seed0 && "
              "python -m hiker_jax.policy_io --planner-run runs/planner_seed0 --out {path}"),
    "roman": ("for k in 1 2 3 4 5 6 7; do python train.py --config roman_skill$k --out runs/roman_skill${{k}}_seed0; done && "
              "python train.py --config roman_planner --out runs/roman_planner_seed0 && "
              "python -m hiker_jax.policy_io --planner-run runs/roman_planner_seed0 --out {path}"),
}
DEFAULT_CHUNK = 100  # decisions per jitted call (10 s of simulated time)
# Worlds stepped at once. MJX throughput grows with batch (H200, results/h200-2026-12-12:
# 19.4k env steps/s at 1,024 worlds, 28.8k at 4,096, 36.9k at 32,768); C MuJoCo: all cores.
DEFAULT_WORLDS = {"accelerator": 8192, "cpu": 64}


def default_worlds() -> int:
    """DEFAULT_WORLDS of this device kind."""
    return DEFAULT_WORLDS["cpu" if jax.default_backend() == "cpu" else "accelerator"]


# Widths of the tail pools (see play_pool): once every episode has started and no more than
# W are still playing, they move to a pool W wide (the narrowest that holds them). MJX pays
# for every world of the batch at every step (an episode that fails runs to the
# 2,400-decision cap: ~4 min at 2,048 worlds on an H200, 100 ms a decision), and a
# narrow batch steps faster. One width of 128 was not enough: case 2 at 1,000 episodes, four
# levels on 4,000 worlds, left ~200 failures playing the whole pool to the cap (H200,
# 2026-12-24, cut at 220 s; with 1,024 and 256: 199 s). 2,048: cases 3-6 fail 1-2k of 4k.
# C MuJoCo pays per playing world already (idle worlds cost nothing): no tail pool.
DEFAULT_TAIL_WORLDS = {"mjx": (2048, 1024, 256), "mujoco": None}  # by LabEnv backend


@dataclasses.dataclass(frozen=True)
class Actor:
    """How a method acts on a batch of N worlds, with a memory it threads explicitly:
    init(state) -> memory; act(state, memory, key) -> (actions (N, A), memory)."""

    init: Callable
    act: Callable

    @staticmethod
    def stateless(policy: Callable) -> "Actor":
        """policy(state, key) -> actions, no memory."""
        return Actor(init=lambda state: (), act=lambda state, memory, key: (policy(state, key), memory))


@dataclasses.dataclass(frozen=True)
class CellResult:
    method: str
    noise_cm: float
    case: int
    episodes: int
    successes: int
    mean_success_steps: Optional[float]  # decisions to success, over successful episodes
    group_wall_s: float  # wall time of its group (see module docstring), compile included
    seed: int
    # Where the failed episodes stopped: manipulation (1..7, as str) -> failed episodes whose
    # scene's progress pointer was at it when they ended (None in JSON from before this field).
    stopped_at: Optional[dict] = None
    manipulations_done: Optional[float] = None  # mean over the ended episodes, of the case's `case`
    # Episodes still playing when evaluate's deadline stopped the run: counted as failures in
    # successes and success_rate (a lower bound; success_rate_at_most counts them as
    # successes), left out of stopped_at and manipulations_done. 0 for a finished cell.
    unfinished: int = 0
    unfinished_age: Optional[int] = None  # decisions the youngest of them had played

    @property
    def needs(self) -> tuple:
        """The manipulations of the case: the last `case` of 1..7."""
        from envs.lab.cases import case_needs

        return case_needs(self.case)

    @property
    def success_rate(self) -> float:
        return 100.0 * self.successes / self.episodes

    @property
    def success_rate_at_most(self) -> float:
        return 100.0 * (self.successes + self.unfinished) / self.episodes

    def to_dict(self) -> dict:
        return dict(dataclasses.asdict(self), success_rate=self.success_rate)


@struct.dataclass
class _Pool:
    """The world pool of a group of cells. W worlds, E episodes."""

    state: object  # batched brax State (W, ...)
    memory: object  # the actor's memory (W, ...)
    episode: jax.Array  # (W,) int32 episode each world plays; -1 idle (none left)
    age: jax.Array  # (W,) int32 decisions into that episode
    next_episode: jax.Array  # () int32 position in the play order of the next episode to start
    finished: jax.Array  # () int32 episodes ended
    success: jax.Array  # (E,) bool
    length: jax.Array  # (E,) int32 decisions until the episode ended
    pointer: jax.Array  # (E,) int32 state.info["subtask"] when it ended: first manipulation not done
    key: jax.Array


def cell_key(seed: int, case: int, noise_cm: float) -> jax.Array:
    """The key of cell (case, noise): the same for every method."""
    key = jax.random.fold_in(jax.random.PRNGKey(seed), case)
    return jax.random.fold_in(key, int(round(noise_cm * 1000)))


def episode_keys(seed: int, cases: Sequence[int], noise_cm: float, episodes: int):
    """(E, 2) reset keys and (E,) case indices of a group: episode i of case c has key
    split(cell_key(seed, c, noise), episodes)[i], whatever the method and pool size."""
    keys = jnp.concatenate([jax.random.split(cell_key(seed, c, noise_cm), episodes) for c in cases])
    case_index = jnp.repeat(jnp.arange(len(cases), dtype=jnp.int32), episodes)
    return keys, case_index


def longest_first(labels, expected_length) -> np.ndarray:
    """A play order for make_pool_runner: episodes of the labels expected to run longest
    first (stable within a label). expected_length: label (int) -> any sortable number.
    The pool's wall time is its busiest stretch plus the last episodes' tail, so starting
    the long ones (a case of seven manipulations, or one likely to run to the cap) early
    leaves short episodes to fill the end."""
    labels = np.asarray(labels)
    rank = np.array([expected_length(int(j)) for j in labels], dtype=np.float64)
    return np.argsort(-rank, kind="stable").astype(np.int32)


class PoolRunner(NamedTuple):
    """The jitted programs of a world pool (make_pool_runner)."""

    start: Callable  # rng -> pool of W worlds
    advance: Callable  # (pool, n) -> pool, n more decisions (or until every episode ended)
    shrink: Callable  # (pool, width) -> the same pool on `width` worlds, those playing first


def where_worlds(mask: jax.Array, new, old):
    """Per world: pytree `new` where mask (B,) bool, else `old` (leaves (B, ...))."""
    return jax.tree.map(lambda n, o: jnp.where(mask.reshape(mask.shape + (1,) * (n.ndim - 1)), n, o), new, old)


def make_pool_runner(env, actor: Actor, resets, keys: jax.Array, case_index: jax.Array, worlds: int,
                     order=None) -> PoolRunner:
    """PoolRunner(start, advance, shrink), jitted, for E = len(keys) episodes.

    env: the unbatched Brax env to step (a LabEnv, or MixedSkillEnv for a planner); actor
    acts on the batched state; resets: either one reset per case, episode e starting as
    resets[case_index[e]](keys[e]) (lax.switch), or one callable, episode e starting as
    resets(keys[e], case_index[e]) (case_index then is any int32 label the callable reads,
    e.g. a cell of a group: evaluate uses LabEnv.reset_to with the cell's case and noise
    level as data). `worlds` worlds run at once (vmapped); a world whose episode ends
    (success, failure, or the env's 240 s cap) starts the next episode not yet started, so
    the batch stays full until the last episodes; idle worlds are frozen. advance runs up
    to n decisions, or until every episode has ended. order: (E,) permutation, the order in
    which episodes start (default 0..E-1; see longest_first); results stay indexed by
    episode. Each episode starts from its key (and label) alone, and the scripted expert's
    result depends on nothing else, not on pool size or order of play. A learned
    method's does: its networks' float rounding changes with the batch width (XLA CPU
    matmuls: ~1e-6 between widths 1, 3 and 64), and long contact-rich episodes amplify it
    (HIKER, case 3 at 0.5 cm, 200 episodes on 64 vs 50 worlds: 33 change outcome, 87.0
    vs 83.5 %). Its numbers repeat for the same width on the CPU (not on a GPU); across
    widths, its rates compare. shrink(pool, width) keeps the worlds still playing (they must
    number at most `width`) and pads with idle ones: a narrower pool for the last episodes;
    advance compiles once more for its width."""
    num = int(keys.shape[0])
    worlds = min(int(worlds), num)
    order = jnp.arange(num, dtype=jnp.int32) if order is None else jnp.asarray(order, jnp.int32)
    if order.shape != (num,):
        raise ValueError(f"order has shape {order.shape}, expected ({num},): a permutation of the episodes")
    if callable(resets):
        reset = jax.vmap(resets)
    else:
        reset = jax.vmap(lambda k, i: jax.lax.switch(i, list(resets), k))
    step = jax.vmap(env.step)

    def start(rng):
        ids = order[:worlds]
        state = reset(keys[ids], case_index[ids])
        return _Pool(state, actor.init(state), ids, jnp.zeros(worlds, jnp.int32), jnp.int32(worlds),
                     jnp.int32(0), jnp.zeros(num, bool), jnp.zeros(num, jnp.int32), jnp.zeros(num, jnp.int32), rng)

    def advance(pool: _Pool, n):
        def cond(c):
            i, p = c
            return (i < n) & (p.finished < num)

        def body(c):
            i, p = c
            key, k_act = jax.random.split(p.key)
            action, memory = actor.act(p.state, p.memory, k_act)
            nxt = step(p.state, action)
            active = p.episode >= 0
            ended = active & (nxt.done > 0)
            slot = jnp.where(ended, p.episode, num)  # num: out of range, dropped
            success = p.success.at[slot].set(nxt.metrics["success"] > 0, mode="drop")
            length = p.length.at[slot].set(p.age + 1, mode="drop")
            pointer = p.pointer.at[slot].set(jnp.asarray(nxt.info["subtask"], jnp.int32), mode="drop")
            # the worlds that ended take the next episodes of the play order, in world order
            new_pos = p.next_episode + jnp.cumsum(ended.astype(jnp.int32)) - 1
            refill = ended & (new_pos < num)
            new_id = order[jnp.clip(new_pos, 0, num - 1)]
            episode = jnp.where(ended, jnp.where(refill, new_id, -1), p.episode)
            state, memory = where_worlds(active, nxt, p.state), where_worlds(active, memory, p.memory)

            def fresh(args):
                state, memory = args
                new_state = reset(keys[new_id], case_index[new_id])
                return where_worlds(refill, new_state, state), where_worlds(refill, actor.init(new_state), memory)

            state, memory = jax.lax.cond(jnp.any(refill), fresh, lambda a: a, (state, memory))
            age = jnp.where(refill, 0, p.age + active.astype(jnp.int32))
            p = _Pool(state, memory, episode, age, p.next_episode + jnp.sum(refill, dtype=jnp.int32),
                      p.finished + jnp.sum(ended, dtype=jnp.int32), success, length, pointer, key)
            return i + 1, p

        return jax.lax.while_loop(cond, body, (jnp.int32(0), pool))[1]

    def shrink(pool: _Pool, width: int) -> _Pool:
        keep = jnp.argsort(pool.episode < 0, stable=True)[:width]  # playing worlds first
        take = lambda tree: jax.tree.map(lambda x: x[keep], tree)
        return pool.replace(state=take(pool.state), memory=take(pool.memory), episode=pool.episode[keep],
                            age=pool.age[keep])

    return PoolRunner(jax.jit(start), jax.jit(advance), jax.jit(shrink, static_argnums=1))


@dataclasses.dataclass(frozen=True)
class PoolRun:
    """What play_pool returns. E episodes."""

    success: np.ndarray  # (E,) bool
    length: np.ndarray  # (E,) int32 decisions until the episode ended
    pointer: np.ndarray  # (E,) int32 state.info["subtask"] at the end
    compile_s: float  # compiling the pool's programs (the tail pools' too)
    wall_s: float  # playing, after compile_s
    # Stopped at play_pool's deadline before every episode ended: those still playing then
    # have length 0 (ended is False), their decisions so far in `playing_age`.
    complete: bool = True
    playing_age: Optional[np.ndarray] = None  # (E,) int32, 0 for episodes not playing at the stop
    tail_moves: tuple = ()  # ((width, episodes ended then), ...): each move to a narrower pool

    @property
    def tail_from(self) -> Optional[int]:
        """Episodes ended at the first tail move (None: never)."""
        return self.tail_moves[0][1] if self.tail_moves else None

    @property
    def ended(self) -> np.ndarray:
        """(E,) bool: the episode ended (every ended episode played at least one decision)."""
        return self.length > 0


def play_pool(runner: PoolRunner, rng: jax.Array, num_episodes: int, chunk: int = DEFAULT_CHUNK,
              on_progress: Optional[Callable[[int], None]] = None,
              tail_worlds: Union[int, Sequence[int], None] = None,
              deadline: Optional[float] = None) -> PoolRun:
    """Play every episode of runner = make_pool_runner(...), `chunk` decisions per call;
    on_progress(episodes ended) after every call. tail_worlds: a width or a sequence of
    widths; once every episode has started and at most W are still playing, they move to a
    pool of W worlds (runner.shrink), the narrowest W that holds them, and later to a
    narrower one as more end: the expert's results the same (a learned method's: see
    make_pool_runner), the tail faster. The narrow programs compile in threads beside the
    wide one before play (compiled during play, one was not done 250 s into an H200 run).

    deadline: a time.perf_counter() value; past it, play stops after the current call and
    the run comes back incomplete (PoolRun.complete False, the episodes not ended with
    length 0 and their decisions so far in playing_age), so that a caller under a wall-clock
    limit keeps what ended (an H200 run killed with 6,992 of 7,000 ended wrote nothing)."""
    n = jnp.int32(chunk)
    t0 = time.perf_counter()
    start = runner.start.lower(rng)
    shape = start.out_info  # the pool's shapes, from the one trace of start
    width = int(shape.episode.shape[0])
    if tail_worlds is None:
        tail_worlds = ()
    elif np.ndim(tail_worlds) == 0:
        tail_worlds = (int(tail_worlds),)
    widths = sorted({int(w) for w in tail_worlds if 0 < int(w) < width}, reverse=True)
    tails = {}
    if widths:
        executor = ThreadPoolExecutor(max_workers=len(widths))
        for w in widths:
            narrow = jax.eval_shape(lambda p, w=w: runner.shrink(p, w), shape)
            tails[w] = executor.submit(lambda narrow=narrow: runner.advance.lower(narrow, n).compile())
        executor.shutdown(wait=False)
    start = start.compile()
    pool = start(rng)
    advance = runner.advance.lower(pool, n).compile()
    tails = {w: future.result() for w, future in tails.items()}
    compile_s = time.perf_counter() - t0
    moves = []
    t0 = time.perf_counter()
    while True:
        pool = advance(pool, n)
        finished = int(pool.finished)
        if on_progress is not None:
            on_progress(finished)
        if finished >= num_episodes or (deadline is not None and time.perf_counter() >= deadline):
            break
        fits = [w for w in widths if num_episodes - finished <= w < width]
        # (fits implies every episode has started: until then a full pool of `width` plays)
        if fits and int(pool.next_episode) >= num_episodes:
            width = min(fits)
            pool, advance = runner.shrink(pool, width), tails[width]
            moves.append((width, finished))
    wall_s = time.perf_counter() - t0
    complete, playing_age = finished >= num_episodes, None
    if not complete:  # stopped at the deadline: the decisions of the episodes still playing
        episode, age = np.asarray(pool.episode), np.asarray(pool.age)
        playing_age = np.zeros(pool.success.shape[0], np.int32)  # (E,) of the runner
        playing_age[episode[episode >= 0]] = age[episode >= 0]
    return PoolRun(np.asarray(pool.success), np.asarray(pool.length), np.asarray(pool.pointer),
                   compile_s, wall_s, complete=complete,
                   playing_age=playing_age, tail_moves=tuple(moves))


def run_pool(runner: PoolRunner, rng: jax.Array, num_episodes: int, chunk: int = DEFAULT_CHUNK,
             on_progress: Optional[Callable[[int], None]] = None,
             tail_worlds: Union[int, Sequence[int], None] = None):
    """play_pool's (success (E,) bool, length (E,) int, pointer (E,) int: state.info["subtask"]
    at the end) as numpy."""
    r = play_pool(runner, rng, num_episodes, chunk, on_progress, tail_worlds)
    return r.success, r.length, r.pointer


# ------------------------------------------------------------------------------ methods
def method_actor(method: str, env, hierarchy=None) -> tuple[object, Actor]:
    """(env to step, actor) of a method on a long-horizon LabEnv. Learned methods act with
    the planner's mean through MixedSkillEnv; the expert is envs.lab.experts' stateful
    scripted policy (its memory keeps the manipulation pointer monotone)."""
    if method == "expert":
        from envs.lab.experts import scripted_policy

        expert = scripted_policy(env)

        def act(state, memory, key):
            keys = jax.random.split(key, state.obs.shape[0])
            return jax.vmap(expert.step)(state, memory, keys)

        return env, Actor(init=jax.vmap(expert.init), act=act)
    if method in ("hiker", "roman"):
        from hiker_jax import hierarchy as hierarchy_lib

        mixed = hierarchy_lib.MixedSkillEnv(env, hierarchy.skills, hierarchy.mixing)
        planner = hierarchy.planner
        if not hierarchy.memory:
            return mixed, Actor.stateless(lambda state, key: planner.mean(state.obs))
        k = len(hierarchy.skills)

        def act(state, previous, key):  # memory: the weights the previous step executed
            out = planner.mean(hierarchy_lib.planner_input(state.obs, previous))
            return out, hierarchy_lib.executed_weights(hierarchy.mixing, out)

        return mixed, Actor(init=lambda state: hierarchy_lib.initial_weights(state.obs.shape[:-1], k), act=act)
    raise ValueError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")


def evaluate(methods: Sequence[str], noises: Sequence[float], cases: Sequence[int], episodes: int,
             backend: str, checkpoints: Optional[dict] = None, seed: int = 0, worlds: Optional[int] = None,
             chunk: int = DEFAULT_CHUNK, progress: bool = True, hierarchies: Optional[dict] = None,
             robot: str = "hand", deadline: Optional[float] = None):
    """Every (method, noise, case) cell; returns [CellResult]. checkpoints: method -> dir
    (default DEFAULT_CHECKPOINTS); hierarchies: method -> loaded policy_io.Hierarchy
    (skips loading). worlds: pool size (default DEFAULT_WORLDS of the device kind).
    robot: LabEnv's robot, "hand" or "panda" (the same hand on a Franka arm).
    deadline: a time.perf_counter() value. The group playing when it passes stops after
    its current call (play_pool), its cells keeping what ended (CellResult.unfinished);
    groups not started by then are left out."""
    from tqdm.auto import tqdm

    from envs.lab import LabEnv
    from envs.lab import noise as lab_noise

    hierarchies = dict(hierarchies or {})
    for m in methods:
        if m in ("hiker", "roman") and m not in hierarchies:
            hierarchies[m] = load_method(m, (checkpoints or {}).get(m))
    if worlds is None:
        worlds = default_worlds()
    cases, noises = [int(c) for c in cases], [float(n) for n in noises]
    total = episodes * len(cases)
    results = []
    bar = tqdm(total=len(methods) * len(noises) * total, desc="episodes", unit="ep", disable=not progress)
    for method in methods:
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")
        # One program per group; the case and the noise level are data of the reset.
        groups = [[n] for n in noises] if method == "expert" else [noises]
        cells = {}
        for group in groups:
            if deadline is not None and time.perf_counter() >= deadline:
                break  # not started: its cells are left out
            bar.set_postfix_str(f"{METHOD_LABELS[method]} noise {', '.join(map(str, group))} cm")
            lab = LabEnv(case=cases[0], noise_cm=group[0], backend=backend, robot=robot)
            step_env, actor = method_actor(method, lab, hierarchies.get(method))
            # cell j = (group[j // C], cases[j % C]); episode order: noise, case, episode
            parts = [episode_keys(seed, cases, n, episodes) for n in group]
            keys = jnp.concatenate([k for k, _ in parts])
            cell = jnp.concatenate([i + g * len(cases) for g, (_, i) in enumerate(parts)])
            cell_case = jnp.asarray(np.tile(cases, len(group)), jnp.int32)
            cell_noise = jnp.asarray(np.repeat(np.arange(len(group)), len(cases)), jnp.int32)
            table = lab_noise.levels(group)

            def reset(key, j, lab=lab, cell_case=cell_case, cell_noise=cell_noise, table=table):
                return lab.reset_to(key, case=cell_case[j], noise_cm=lab_noise.pick(table, cell_noise[j]))

            # case k chains k manipulations: its episodes start first (a shorter tail)
            order = longest_first(np.asarray(cell), lambda j, cc=np.asarray(cell_case): cc[j])
            runner = make_pool_runner(step_env, actor, reset, keys, cell, worlds, order=order)
            done_before = bar.n
            t0 = time.perf_counter()
            run = play_pool(runner, jax.random.PRNGKey(seed), total * len(group), chunk,
                            (lambda f, b=done_before: bar.update(b + f - bar.n)) if progress else None,
                            tail_worlds=DEFAULT_TAIL_WORLDS.get(backend), deadline=deadline)
            cells.update(group_cells(method, group, cases, episodes, run, time.perf_counter() - t0, seed))
            moves = "".join(f", the last {total * len(group) - ended} on {w} worlds" for w, ended in run.tail_moves)
            cut = "" if run.complete else f", cut by the deadline with {int((~run.ended).sum())} playing"
            bar.write(f"{METHOD_LABELS[method]}, {', '.join(map(str, group))} cm: {total * len(group)} episodes on "
                      f"{min(worlds, total * len(group))} worlds{moves}; compiled in {run.compile_s:.0f} s, "
                      f"played in {run.wall_s:.0f} s{cut}", file=sys.stderr)
        results.extend(cells[n, c] for n in noises for c in cases if (n, c) in cells)
    bar.close()
    return results


def group_cells(method: str, group: Sequence[float], cases: Sequence[int], episodes: int, run: PoolRun,
                wall_s: float, seed: int) -> dict:
    """{(noise, case): CellResult} of one pool run over the cells of `group` x `cases`,
    `episodes` each, in that order (noise major). Episodes the run did not end (stopped at
    its deadline) count as failures and as the cell's `unfinished`."""
    cells = {}
    for g, noise in enumerate(group):
        for i, case in enumerate(cases):
            part = slice((g * len(cases) + i) * episodes, (g * len(cases) + i + 1) * episodes)
            over = run.ended[part]
            ok, steps = run.success[part] & over, run.length[part]
            mean_steps = float(steps[ok].mean()) if ok.any() else None
            stopped, done = progress_of(case, ok[over], run.pointer[part][over]) if over.any() else ({}, None)
            age = run.playing_age[part][~over] if run.playing_age is not None else []
            cells[noise, case] = CellResult(method, noise, case, int(episodes), int(ok.sum()), mean_steps,
                                            wall_s, seed, stopped, done, unfinished=int(episodes - over.sum()),
                                            unfinished_age=int(np.min(age)) if len(age) else None)
    return cells


def progress_of(case: int, success: np.ndarray, pointer: np.ndarray) -> tuple[dict, float]:
    """(stopped_at, manipulations_done) of a cell's episodes: success (E,) bool, pointer (E,)
    int (the first manipulation not done when the episode ended; the lab latches progress,
    so manipulations before it are done). stopped_at: {"m": failed episodes stopped at
    manipulation m} over the case's manipulations; manipulations_done: mean per episode,
    a success counting all `case` of them."""
    from envs.lab.cases import case_needs

    needs = case_needs(case)
    done = np.where(success, case, np.clip(pointer - needs[0], 0, case))
    stopped = {str(m): int(np.sum(~success & (pointer == m))) for m in needs}
    return stopped, float(done.mean())


def load_method(method: str, path: Optional[str] = None):
    """The hierarchy of "hiker" / "roman" from `path` (default: the shipped checkpoints)."""
    from hiker_jax import policy_io

    path = path or DEFAULT_CHECKPOINTS[method]
    return policy_io.load_hierarchy(path, train_hint=TRAIN_COMMANDS[method].format(path=path))


# ------------------------------------------------------------------------------ reporting
def _grid(cells, method):
    noises = sorted({c.noise_cm for c in cells if c.method == method})
    cases = sorted({c.case for c in cells if c.method == method})
    table = np.full((len(noises), len(cases)), np.nan)
    for c in cells:
        if c.method == method:
            table[noises.index(c.noise_cm), cases.index(c.case)] = c.success_rate
    return noises, cases, table


def format_table(cells: Sequence[CellResult]) -> str:
    """The paper's layout: rows method x noise, columns Case 1..7, success in %."""
    methods = list(dict.fromkeys(c.method for c in cells))
    cases = sorted({c.case for c in cells})
    episodes = sorted({c.episodes for c in cells})
    head = f"{'method':8s} {'noise':>8s} " + " ".join(f"{'Case ' + str(c):>7s}" for c in cases)
    lines = [f"Success rate (%), {'/'.join(map(str, episodes))} episodes per cell", head, "-" * len(head)]
    unfinished = {(c.method, c.noise_cm, c.case): c for c in cells if c.unfinished}
    for m in methods:
        noises, m_cases, table = _grid(cells, m)
        for i, n in enumerate(noises):
            row = []
            for c in cases:
                v = table[i, m_cases.index(c)] if c in m_cases else np.nan
                cut = (m, n, c) in unfinished
                row.append(f"{'>=' if cut else '':>2s}{v:5.1f}" if np.isfinite(v) else f"{'-':>7s}")
            lines.append(f"{METHOD_LABELS[m]:8s} {str(n) + ' cm':>8s} " + " ".join(row))
    for (m, n, c), cell in unfinished.items():
        age = "" if cell.unfinished_age is None else f" (each {cell.unfinished_age}+ decisions in)"
        lines.append(f">= {METHOD_LABELS[m]}, {n} cm, case {c}: {cell.unfinished} of {cell.episodes} episodes still "
                     f"playing at the deadline{age}, counted as failures ({cell.success_rate:.1f}-"
                     f"{cell.success_rate_at_most:.1f} %)")
    return "\n".join(lines)


def format_progress(cells: Sequence[CellResult]) -> str:
    """Where the episodes end: per method x noise and case, the mean number of the case's
    manipulations done per episode, "done/needed" (a success counts all of them)."""
    cells = [c for c in cells if c.manipulations_done is not None]
    if not cells:
        return ""
    methods = list(dict.fromkeys(c.method for c in cells))
    cases = sorted({c.case for c in cells})
    head = f"{'method':8s} {'noise':>8s} " + " ".join(f"{'Case ' + str(c):>7s}" for c in cases)
    lines = ["Manipulations done per episode (mean / needed)", head, "-" * len(head)]
    by_cell = {(c.method, c.noise_cm, c.case): c for c in cells}

    def entry(cell):  # a cut cell's mean covers only its ended episodes: marked *
        return f"{cell.manipulations_done:4.1f}/{cell.case}{'*' if cell.unfinished else ''}"

    for m in methods:
        for n in sorted({c.noise_cm for c in cells if c.method == m}):
            row = [entry(by_cell[m, n, c]) if (m, n, c) in by_cell else f"{'-':>6s}" for c in cases]
            lines.append(f"{METHOD_LABELS[m]:8s} {str(n) + ' cm':>8s} " + " ".join(f"{r:>7s}" for r in row))
    if any(c.unfinished for c in cells):
        lines.append("* cut by the deadline: the mean of the episodes that ended")
    return "\n".join(lines)


def format_json(meta: dict, cells: Sequence[dict]) -> str:
    """The --json text: one line per key of meta, one line per cell (a few kB for a
    28-cell table, readable, diff-friendly); json.loads gives {**meta, "cells": cells}."""
    head = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in meta.items() if k != "cells"]
    body = ",\n  ".join(json.dumps(c, separators=(",", ":")) for c in cells)
    return "{\n" + ",\n".join(head + [f' "cells": [\n  {body}\n ]']) + "\n}\n"


def write_json(cells: Sequence[CellResult], path: str, meta: dict) -> None:
    with open(path, "w") as f:
        f.write(format_json(meta, [c.to_dict() for c in cells]))


def plot_heatmap(cells: Sequence[CellResult], path: str) -> None:
    """Fig. 6-like heat map: one panel per method, cases on x, noise on y, annotated %
    (hiker_jax.plots.plot_heatmap)."""
    from hiker_jax import plots

    plots.plot_heatmap(cells, path, labels=METHOD_LABELS)
