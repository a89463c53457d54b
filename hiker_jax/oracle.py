"""Privileged planners: which skill model owns the scene's current manipulation.

They read state.info["subtask"] (the true progress pointer) and the gripper's distance to
the episode's start, which a learned planner does not see directly (S holds the start as
"home" and the scene, not the pointer). Used as diagnostics (bench/oracle_planner.py) and
as the planner's DAgger labeller (hiker_jax/planner_dagger.py); never as a result.

    actor = return_aware_actor(lab)            # evaluation.Actor over batched states
    labels = return_aware_labeller(lab)        # init(state) / label(state, memory)
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from hiker_jax import hierarchy


def chain_outputs(chain: jax.Array) -> jax.Array:
    """(N,) skill model 1 or 2 -> (N, 2) planner outputs: +1 for it, -1 for the other."""
    one = (chain == 1).astype(jnp.float32)
    return jnp.stack([2.0 * one - 1.0, 1.0 - 2.0 * one], axis=-1)


def pointer_action(state) -> jax.Array:
    """(N,) pointer -> (N, 2) planner outputs selecting the chain that owns it: hands over
    on the step a manipulation is done, before the finishing skill's return to the start."""
    return chain_outputs(hierarchy.chain_of(jnp.asarray(state.info["subtask"])))


class Labeller(NamedTuple):
    """init(state) -> memory; label(state, memory) -> (manipulation (N,) int32, memory).
    The label is the manipulation whose skill should act now (its chain: the choice)."""

    init: Callable
    label: Callable


def return_aware_labeller(lab, timeout_steps: int = 0) -> Labeller:
    """The later handover: after manipulation k is done, keep k's skill until the grip is
    back within the skill episodes' return radius of the start (what the skill was trained
    to finish with), then hand over to the pointer's skill. timeout_steps > 0: hand over
    anyway that many steps after k was done (a finishing skill that never gets home would
    otherwise keep the scene to the cap). Memory: (previous pointer (N,), handing-over flag
    (N,), owning manipulation (N,), steps since the move (N,))."""
    radius = lab.thresholds.return_radius

    def init(state):
        pointer = jnp.asarray(state.info["subtask"], jnp.int32)
        return pointer, jnp.zeros(pointer.shape, bool), pointer, jnp.zeros(pointer.shape, jnp.int32)

    def label(state, memory):
        prev, pending, owner, since = memory
        pointer = jnp.asarray(state.info["subtask"], jnp.int32)
        grip = jax.vmap(lambda s: lab.facts(s).grip)(state)
        home = jnp.linalg.norm(grip - state.pipeline_state.episode.start, axis=-1) <= radius
        moved = pointer != prev
        since = jnp.where(moved, 0, since + 1)
        late = (since >= timeout_steps) if timeout_steps > 0 else jnp.zeros_like(moved)
        pending = (pending | moved) & ~((home | late) & ~moved)  # a move starts a handover; home or the timeout ends it
        owner = jnp.where(pending, jnp.where(moved, prev, owner), pointer)
        return owner, (pointer, pending, owner, since)

    return Labeller(init=init, label=label)


def return_aware_actor(lab, timeout_steps: int = 0):
    """evaluation.Actor acting by return_aware_labeller's choice (outputs +-1)."""
    from hiker_jax import evaluation

    labeller = return_aware_labeller(lab, timeout_steps)

    def act(state, memory, key):
        owner, memory = labeller.label(state, memory)
        return chain_outputs(hierarchy.chain_of(owner)), memory

    return evaluation.Actor(init=labeller.init, act=act)
