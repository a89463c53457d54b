"""Observation noise of the facts file: per axis, per observation, per object position,
Gaussian with mean 0 and sigma n/3, clipped to [-n, n]; n given in centimetres.

The noise level is data, not a constant of the compiled program: a `NoiseLevel` holds the
level in cm with its clip bound n and sigma n/3 in metres (float32 scalars, or stacked
arrays for a table of levels), and LabEnv keeps its episode's level in state.info, so one
program serves several levels. `level(noise_cm)` computes bound and sigma on the host in
float64 and rounds them once to float32 -- exactly the constants the noise used when the
level was a Python number -- so a level given as data gives bit-identical noise to the
same level given to LabEnv's constructor. `level` of a traced value computes them in
float32 on the device instead (within one float32 rounding of the host values).
Level 0 gives exactly zero noise (the samples are multiplied by 0 and clipped to 0).
"""
from __future__ import annotations

from typing import Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


@struct.dataclass
class NoiseLevel:
  """Noise level n: cm (the level, cm), bound (n in metres), sigma (n / 3 in metres)."""

  cm: jax.Array
  bound: jax.Array
  sigma: jax.Array


def _is_concrete(x) -> bool:
  return isinstance(x, (int, float, np.integer, np.floating)) or (
      isinstance(x, np.ndarray) and x.ndim == 0)


def check_level(noise_cm) -> float:
  """noise_cm as a Python float; ValueError unless it is a finite number >= 0."""
  if isinstance(noise_cm, bool) or not _is_concrete(noise_cm) or not np.isfinite(noise_cm) or noise_cm < 0:
    raise ValueError(f"noise_cm must be a finite number >= 0 (centimetres), got {noise_cm!r}")
  return float(noise_cm)


def level(noise_cm: Union[float, jax.Array, NoiseLevel]) -> NoiseLevel:
  """The NoiseLevel of a level in cm (a NoiseLevel is returned as it is). A Python or
  numpy number is checked and converted on the host (exact); a traced () value is
  converted on the device in float32."""
  if isinstance(noise_cm, NoiseLevel):
    return noise_cm
  if _is_concrete(noise_cm):
    cm = check_level(noise_cm)
    n = cm / 100.0
    return NoiseLevel(cm=np.float32(cm), bound=np.float32(n), sigma=np.float32(n / 3.0))
  cm = jnp.asarray(noise_cm, jnp.float32)
  if cm.shape != ():
    raise ValueError(f"a noise level is a scalar (cm); got shape {cm.shape} (use levels() for a table)")
  n = cm / 100.0
  return NoiseLevel(cm=cm, bound=n, sigma=n / 3.0)


def levels(noise_cms: Sequence[float]) -> NoiseLevel:
  """A table of levels (host, exact): NoiseLevel of (K,) arrays; row i is level(noise_cms[i]).
  Pick one inside jit with `pick(table, i)`."""
  rows = [level(n) for n in noise_cms]
  if not rows:
    raise ValueError("levels() needs one or more noise levels")
  return NoiseLevel(*(np.stack([getattr(r, f) for r in rows]) for f in ("cm", "bound", "sigma")))


def pick(table: NoiseLevel, index) -> NoiseLevel:
  """Row `index` (may be traced) of a table from levels()."""
  return jax.tree.map(lambda x: jnp.asarray(x)[index], table)


def scaled_noise(key: jax.Array, shape, lvl: NoiseLevel) -> jax.Array:
  """Noise in metres of the given shape (..., 3) for the level `lvl` (data)."""
  sigma = jnp.asarray(lvl.sigma, jnp.float32)
  bound = jnp.asarray(lvl.bound, jnp.float32)
  return jnp.clip(jax.random.normal(key, shape, jnp.float32) * sigma, -bound, bound)


def position_noise(key: jax.Array, shape, noise_cm) -> jax.Array:
  """Noise in metres of the given shape (..., 3) for noise level n = noise_cm (a number,
  a traced () level or a NoiseLevel)."""
  return scaled_noise(key, shape, level(noise_cm))
