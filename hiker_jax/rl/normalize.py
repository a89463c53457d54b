"""Running observation normalisation (mean / variance over everything seen so far).

Statistics are merged with Chan et al.'s parallel formula, so one update with a batch of
N rows equals N sequential Welford updates, and the result does not depend on how the
batch is split across devices (up to float rounding).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

# ML-Agents (ROMAN's trainer) clamps normalised observations to [-5, 5].
NORMALIZED_CLIP = 5.0
# Variance floor: a feature that never changed (a flag still 0) maps to 0, not to inf.
VARIANCE_EPS = 1e-6


@struct.dataclass
class RunningStats:
    """count: () float32; mean, m2: (D,) float32 (m2 = sum of squared deviations)."""

    count: jax.Array
    mean: jax.Array
    m2: jax.Array


def init(dim: int) -> RunningStats:
    return RunningStats(
        count=jnp.zeros((), jnp.float32),
        mean=jnp.zeros((dim,), jnp.float32),
        m2=jnp.zeros((dim,), jnp.float32),
    )


def update(stats: RunningStats, x: jax.Array) -> RunningStats:
    """Merge a batch x (..., D) into the statistics."""
    x = x.reshape(-1, stats.mean.shape[-1]).astype(jnp.float32)
    n_batch = jnp.asarray(x.shape[0], jnp.float32)
    batch_mean = jnp.mean(x, axis=0)
    batch_m2 = jnp.sum(jnp.square(x - batch_mean), axis=0)
    count = stats.count + n_batch
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * (n_batch / count)
    m2 = stats.m2 + batch_m2 + jnp.square(delta) * (stats.count * n_batch / count)
    return RunningStats(count=count, mean=mean, m2=m2)


def variance(stats: RunningStats) -> jax.Array:
    return stats.m2 / jnp.maximum(stats.count, 1.0)


def normalize(stats: RunningStats, x: jax.Array, enabled: bool = True) -> jax.Array:
    """(x - mean) / std, clipped to [-5, 5]; identity while no data was seen or if disabled."""
    if not enabled:
        return x
    std = jnp.sqrt(variance(stats) + VARIANCE_EPS)
    z = jnp.clip((x - stats.mean) / std, -NORMALIZED_CLIP, NORMALIZED_CLIP)
    return jnp.where(stats.count > 0, z, x)
