"""Long-horizon evaluation (paper V-C, Fig. 6): success of a method per (noise, case) cell.

A cell is `episodes` long-horizon episodes of one case at one noise level, run as ONE
vmapped batch by one jitted function: a lax.while_loop over decisions that masks every
finished world (its state is frozen at its last step) and stops as soon as all are done
or the 240 s cap (2400 decisions) is reached. The Python side calls it in chunks of
`chunk` decisions only to move the progress bar. The case is data of the reset, so the
cells of one (method, noise) share one compiled program (the noise level is a constant
of LabEnv's program, so each noise level compiles once).

Methods: "hiker" (planner + 2 DyKAN skills), "roman" (planner + 7 MLP skills), both
deterministic (policy means), and "expert" (envs.lab.experts' long-horizon scripted
policy, the upper-bound row). Seeds: cell (case, noise) draws its start scenes and noise
from fold_in(seed, case, noise), the same for every method, so methods meet the same
episodes (a paired comparison).

    cells = evaluate(["hiker"], noises=[2.0], cases=range(1, 8), episodes=1000, backend="mjx",
                     checkpoints={"hiker": "hiker_jax/checkpoints/hiker"})
    print(format_table(cells)); write_json(cells, "out.json", meta); plot_heatmap(cells, "out.png")
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Callable, Optional, Sequence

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
    wall_s: float  # including compilation for the first case of each (method, noise)
    seed: int

    @property
    def success_rate(self) -> float:
        return 100.0 * self.successes / self.episodes

    def to_dict(self) -> dict:
        return dict(dataclasses.asdict(self), success_rate=self.success_rate)


@struct.dataclass
class _Carry:
    state: object  # batched brax State
    memory: object  # the actor's memory (Actor.init)
    done: jax.Array  # (N,) bool
    success: jax.Array  # (N,) bool
    steps: jax.Array  # (N,) int32 decisions until the episode ended
    t: jax.Array  # () int32 decisions taken
    key: jax.Array


def cell_key(seed: int, case: int, noise_cm: float) -> jax.Array:
    """The key of cell (case, noise): the same for every method."""
    key = jax.random.fold_in(jax.random.PRNGKey(seed), case)
    return jax.random.fold_in(key, int(round(noise_cm * 1000)))


def make_episode_runner(env, actor: Actor, num_episodes: int, resets: Optional[Sequence[Callable]] = None):
    """(start(key, case_index) -> carry, advance(carry, t_end) -> carry), both jitted.

    env: an unbatched Brax env (a LabEnv, or MixedSkillEnv for a planner); actor acts on
    the batched state. resets: one reset per case (start's case_index, a traced scalar,
    picks one with lax.switch), so one compiled program serves every case of a noise
    level; default env.reset. advance runs decisions until t_end or until all worlds are
    done, whichever comes first; finished worlds keep their final state (and memory)."""
    resets = list(resets) if resets is not None else [env.reset]
    step = jax.vmap(env.step)

    def start(key, case_index):
        k_reset, k_run = jax.random.split(key)
        keys = jax.random.split(k_reset, num_episodes)
        # unbatched index: a real switch, only the chosen reset runs
        state = jax.vmap(lambda k: jax.lax.switch(case_index, resets, k))(keys)
        false = jnp.zeros((num_episodes,), bool)
        return _Carry(state, actor.init(state), false, false, jnp.zeros((num_episodes,), jnp.int32),
                      jnp.int32(0), k_run)

    def advance(carry: _Carry, t_end):
        def cond(c):
            return (c.t < t_end) & ~jnp.all(c.done)

        def body(c):
            key, k_act = jax.random.split(c.key)
            action, memory = actor.act(c.state, c.memory, k_act)
            nxt = step(c.state, action)
            ended = (nxt.done > 0) & ~c.done
            success = c.success | (ended & (nxt.metrics["success"] > 0))
            steps = jnp.where(ended, c.t + 1, c.steps)

            def keep(old, new):
                mask = c.done.reshape(c.done.shape + (1,) * (new.ndim - 1))
                return jnp.where(mask, old, new)

            state = jax.tree.map(keep, c.state, nxt)
            memory = jax.tree.map(keep, c.memory, memory)
            return _Carry(state, memory, c.done | (nxt.done > 0), success, steps, c.t + 1, key)

        return jax.lax.while_loop(cond, body, carry)

    return jax.jit(start), jax.jit(advance)


def run_cell(runner, key: jax.Array, max_steps: int, case_index: int = 0, chunk: int = DEFAULT_CHUNK,
             on_progress: Optional[Callable[[int], None]] = None):
    """Run one cell with runner = make_episode_runner(...). Returns (success (N,) bool,
    steps (N,) int) as numpy."""
    start, advance = runner
    carry = start(key, jnp.int32(case_index))
    t = 0
    while t < max_steps:
        t = min(t + chunk, max_steps)
        carry = advance(carry, jnp.int32(t))
        if on_progress is not None:
            on_progress(int(carry.t))
        if bool(jnp.all(carry.done)):
            break
    return np.asarray(carry.success), np.asarray(carry.steps)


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
        from hiker_jax.hierarchy import MixedSkillEnv

        mixed = MixedSkillEnv(env, hierarchy.skills, hierarchy.mixing)
        planner = hierarchy.planner
        return mixed, Actor.stateless(lambda state, key: planner.mean(state.obs))
    raise ValueError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")


def evaluate(methods: Sequence[str], noises: Sequence[float], cases: Sequence[int], episodes: int,
             backend: str, checkpoints: Optional[dict] = None, seed: int = 0,
             chunk: int = DEFAULT_CHUNK, progress: bool = True, hierarchies: Optional[dict] = None):
    """Every (method, noise, case) cell; returns [CellResult]. checkpoints: method -> dir
    (default DEFAULT_CHECKPOINTS); hierarchies: method -> loaded policy_io.Hierarchy
    (skips loading)."""
    from tqdm.auto import tqdm

    from envs.lab import LabEnv

    hierarchies = dict(hierarchies or {})
    for m in methods:
        if m in ("hiker", "roman") and m not in hierarchies:
            hierarchies[m] = load_method(m, (checkpoints or {}).get(m))
    from hiker_jax.hierarchy import per_case_envs

    cases = list(cases)
    results = []
    bar = tqdm(total=len(methods) * len(noises) * len(cases), desc="cells", unit="cell", disable=not progress)
    for method in methods:
        for noise in noises:
            # One program per (method, noise): the case only changes the reset.
            labs = per_case_envs(LabEnv(case=cases[0], noise_cm=noise, backend=backend), cases)
            step_env, actor = method_actor(method, labs[0], hierarchies.get(method))
            runner = make_episode_runner(step_env, actor, episodes, [e.reset for e in labs])
            for index, case in enumerate(cases):
                label = f"{METHOD_LABELS[method]} noise {noise} cm case {case}"
                bar.set_postfix_str(label)
                on_progress = (lambda t, label=label, cap=labs[0].max_steps: bar.set_postfix_str(
                    f"{label} decision {t}/{cap}")) if progress else None
                t0 = time.perf_counter()
                success, steps = run_cell(runner, cell_key(seed, case, noise), labs[0].max_steps, index,
                                          chunk, on_progress)
                wall = time.perf_counter() - t0
                mean_steps = float(steps[success].mean()) if success.any() else None
                results.append(CellResult(method, float(noise), int(case), int(episodes), int(success.sum()),
                                          mean_steps, wall, seed))
                bar.update(1)
    bar.close()
    return results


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
    for m in methods:
        noises, m_cases, table = _grid(cells, m)
        for i, n in enumerate(noises):
            row = []
            for c in cases:
                v = table[i, m_cases.index(c)] if c in m_cases else np.nan
                row.append(f"{v:7.1f}" if np.isfinite(v) else f"{'-':>7s}")
            lines.append(f"{METHOD_LABELS[m]:8s} {str(n) + ' cm':>8s} " + " ".join(row))
    return "\n".join(lines)


def write_json(cells: Sequence[CellResult], path: str, meta: dict) -> None:
    with open(path, "w") as f:
        json.dump({**meta, "cells": [c.to_dict() for c in cells]}, f, indent=2)


def plot_heatmap(cells: Sequence[CellResult], path: str) -> None:
    """Fig. 6-like heat map: one panel per method, cases on x, noise on y, annotated %."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(c.method for c in cells))
    fig, axes = plt.subplots(1, len(methods), figsize=(1.0 + 4.2 * len(methods), 3.4), squeeze=False)
    image = None
    for ax, m in zip(axes[0], methods):
        noises, cases, table = _grid(cells, m)
        image = ax.imshow(table, vmin=0, vmax=100, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(cases)), [f"Case {c}" for c in cases], rotation=45, ha="right")
        ax.set_yticks(range(len(noises)), [f"{n} cm" for n in noises])
        ax.set_title(METHOD_LABELS[m])
        for i in range(len(noises)):
            for j in range(len(cases)):
                v = table[i, j]
                ax.text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=8,
                        color="black" if v > 60 else "white")
    fig.colorbar(image, ax=axes[0].tolist(), label="success (%)")
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)
