"""Generalised advantage estimation (Schulman et al. 2016) over a time-major rollout."""
from __future__ import annotations

import jax
import jax.numpy as jnp


def compute_gae(
    rewards: jax.Array,
    values: jax.Array,
    bootstrap_value: jax.Array,
    terminations: jax.Array,
    truncations: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Advantages and value targets.

    Args:
      rewards: (T, B) reward of the transition s_t -> s_{t+1}.
      values: (T, B) V(s_t).
      bootstrap_value: (B,) V(s_T), the state after the last transition.
      terminations: (T, B) 1 where the episode ended at t in a terminal state (no future).
      truncations: (T, B) 1 where the episode was cut at t by the time limit.
    Returns:
      advantages (T, B) and value targets advantages + values (T, B).

    With auto-reset the stored next state after any episode end is already the next
    episode's first state, so V(s_{t+1}) is never used across an end. A truncated
    transition's true successor is unknown: its advantage is set to 0 (target = V(s_t)),
    as in Brax's PPO, instead of bootstrapping from the wrong state.
    """
    terminations = terminations.astype(values.dtype)
    truncations = truncations.astype(values.dtype)
    episode_end = jnp.maximum(terminations, truncations)
    next_values = jnp.concatenate([values[1:], bootstrap_value[None]], axis=0)
    keep = 1.0 - truncations
    deltas = (rewards + gamma * (1.0 - episode_end) * next_values - values) * keep
    continues = gamma * lam * (1.0 - episode_end)

    def backward(carry, inputs):
        delta, cont = inputs
        advantage = delta + cont * carry
        return advantage, advantage

    _, advantages = jax.lax.scan(
        backward, jnp.zeros_like(bootstrap_value), (deltas, continues), reverse=True
    )
    return advantages, advantages + values
