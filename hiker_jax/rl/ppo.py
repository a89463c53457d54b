"""PPO pieces: the Gaussian policy distribution and the clipped losses (Schulman et al. 2017).

Policy: a diagonal Gaussian whose mean is the actor network's output and whose log-std is
a learned state-independent vector (ML-Agents' default, which ROMAN and HIKER trained
with). No tanh squashing: the sampled action is stored and scored as is; the environment
receives it clipped to the action range (see rollout.py).
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp

_LOG_2PI = math.log(2.0 * math.pi)


def gaussian_log_prob(mean: jax.Array, log_std: jax.Array, x: jax.Array) -> jax.Array:
    """log N(x; mean, exp(log_std)^2) summed over the last axis. mean, x (..., A); log_std (A,)."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * jnp.square(z) - log_std - 0.5 * _LOG_2PI, axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    """Entropy of the diagonal Gaussian (state independent): sum(log_std + 0.5 log(2 pi e))."""
    return jnp.sum(log_std + 0.5 * (_LOG_2PI + 1.0))


def sample_action(rng: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    return mean + jnp.exp(log_std) * jax.random.normal(rng, mean.shape, mean.dtype)


def clipped_surrogate_loss(
    log_prob: jax.Array,
    old_log_prob: jax.Array,
    advantages: jax.Array,
    clip_epsilon: float,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """-E[min(rho A, clip(rho, 1-eps, 1+eps) A)], rho = pi/pi_old. All inputs (N,)."""
    log_ratio = log_prob - old_log_prob
    ratio = jnp.exp(log_ratio)
    unclipped = ratio * advantages
    clipped = jnp.clip(ratio, 1.0 - clip_epsilon, 1.0 + clip_epsilon) * advantages
    loss = -jnp.mean(jnp.minimum(unclipped, clipped))
    aux = {
        # Schulman's low-variance estimator of KL(pi_old || pi).
        "approx_kl": jnp.mean(ratio - 1.0 - log_ratio),
        "clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > clip_epsilon).astype(jnp.float32)),
    }
    return loss, aux


def value_loss(
    values: jax.Array,
    old_values: jax.Array,
    targets: jax.Array,
    clip_epsilon: float | None,
) -> jax.Array:
    """0.5 E[(V - target)^2]; with clip_epsilon, the pessimistic max with the clipped
    estimate old + clip(V - old, -eps, eps) (the PPO2 / ML-Agents value clipping)."""
    squared = jnp.square(values - targets)
    if clip_epsilon is not None:
        clipped_values = old_values + jnp.clip(values - old_values, -clip_epsilon, clip_epsilon)
        squared = jnp.maximum(squared, jnp.square(clipped_values - targets))
    return 0.5 * jnp.mean(squared)


def normalize_advantages(advantages: jax.Array) -> jax.Array:
    return (advantages - jnp.mean(advantages)) / (jnp.std(advantages) + 1e-8)
