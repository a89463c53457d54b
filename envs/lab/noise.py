"""Observation noise of the facts file: per axis, per observation, per object position,
Gaussian with mean 0 and sigma n/3, clipped to [-n, n]; n given in centimetres."""
from __future__ import annotations

import jax
import jax.numpy as jnp


def position_noise(key: jax.Array, shape, noise_cm: float) -> jax.Array:
  """Noise in metres of the given shape (..., 3) for noise level n = noise_cm."""
  n = noise_cm / 100.0
  if n == 0.0:
    return jnp.zeros(shape, jnp.float32)
  return jnp.clip(jax.random.normal(key, shape, jnp.float32) * (n / 3.0), -n, n)
