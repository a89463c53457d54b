"""Rollouts over a batched Brax env with fresh automatic resets, inside lax.scan.

Brax's AutoResetWrapper restarts a finished world from its first reset; the lab draws
a subtask and scene per episode, so `step_with_fresh_reset` resets with a fresh key
(the transition keeps the finished step's reward, done, metrics, truncation).
"""
from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from hiker_jax import _quiet_mjx  # noqa: F401  (before brax imports mujoco.mjx)
from brax.envs.base import Env, State
from flax import struct


@struct.dataclass
class Transition:
    """One rollout, time-major: fields (T, B, ...)."""

    obs: jax.Array  # (T, B, D) s_t it acted on
    action: jax.Array  # (T, B, A) sampled, unclipped
    log_prob: jax.Array  # (T, B) log pi_old(a_t | s_t)
    reward: jax.Array  # (T, B) extrinsic r_e of s_t -> s_{t+1}
    termination: jax.Array  # (T, B) ended in a terminal state
    truncation: jax.Array  # (T, B) cut by the time limit
    subtask: jax.Array  # (T, B) int32 subtask (1..7)
    success: jax.Array  # (T, B) success metric
    episode_return: jax.Array  # (T, B) ended episode's return r_e, else 0


def _where_done(done: jax.Array, fresh, stale):
    def select(f, s):
        mask = done.reshape(done.shape + (1,) * (jnp.ndim(s) - 1))
        return jnp.where(mask, f, s)

    return jax.tree.map(select, fresh, stale)


def step_with_fresh_reset(env: Env, state: State, action: jax.Array, rng: jax.Array) -> State:
    """Step a batched env (B worlds); reset finished ones with new keys."""
    next_state = env.step(state, action)
    done = next_state.done.astype(bool)

    def reset_finished(ns: State) -> State:
        fresh = env.reset(jax.random.split(rng, done.shape[0]))
        info = _where_done(done, fresh.info, ns.info)
        if "truncation" in ns.info:
            info["truncation"] = ns.info["truncation"]
        return ns.replace(
            obs=_where_done(done, fresh.obs, ns.obs),
            pipeline_state=_where_done(done, fresh.pipeline_state, ns.pipeline_state),
            info=info,
        )

    return jax.lax.cond(jnp.any(done), reset_finished, lambda ns: ns, next_state)


PolicyFn = Callable[[jax.Array, jax.Array], tuple[jax.Array, jax.Array]]


def rollout(
    env: Env,
    policy: PolicyFn,
    state: State,
    episode_return: jax.Array,
    rng: jax.Array,
    unroll_length: int,
    action_low: float = -1.0,
    action_high: float = 1.0,
) -> tuple[State, jax.Array, Transition]:
    """Run `unroll_length` steps of all worlds. policy(obs (B, D), rng) -> (action (B, A),
    log_prob (B,)); the env gets the action clipped to [action_low, action_high], the
    transition stores it unclipped (as log_prob scores it). episode_return: (B,) each
    world's running extrinsic return. Returns (state, episode_return, Transition)."""

    def one_step(carry, step_rng):
        state, running_return = carry
        policy_rng, reset_rng = jax.random.split(step_rng)
        action, log_prob = policy(state.obs, policy_rng)
        env_action = jnp.clip(action, action_low, action_high)
        next_state = step_with_fresh_reset(env, state, env_action, reset_rng)
        done = next_state.done.astype(jnp.float32)
        truncation = next_state.info.get("truncation", jnp.zeros_like(done)).astype(jnp.float32)
        total = running_return + next_state.reward
        transition = Transition(
            obs=state.obs,
            action=action,
            log_prob=log_prob,
            reward=next_state.reward,
            termination=done * (1.0 - truncation),
            truncation=truncation,
            subtask=state.info["subtask"].astype(jnp.int32),
            success=next_state.metrics["success"].astype(jnp.float32),
            episode_return=total * done,
        )
        return (next_state, total * (1.0 - done)), transition

    (state, episode_return), transitions = jax.lax.scan(
        one_step, (state, episode_return), jax.random.split(rng, unroll_length)
    )
    return state, episode_return, transitions
