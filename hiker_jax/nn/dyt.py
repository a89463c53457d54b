"""Dynamic Tanh (DyT; Zhu et al., "Transformers without Normalization", 2025).

    DyT(x) = gamma * tanh(alpha * x) + beta

alpha is one learnable scalar (initialised 0.5 as in the DyT paper's code), gamma and beta
are per channel (initialised 1 and 0). Its output is bounded per channel by
[-|gamma| + beta, |gamma| + beta]; DyKAN reads these bounds to size its grid
(HIKER, Algorithm 1), see ``dyt_bounds``.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp


class DyT(nn.Module):
    """DyT over the last axis: (..., C) -> (..., C)."""

    alpha_init: float = 0.5

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        channels = x.shape[-1]
        alpha = self.param("alpha", nn.initializers.constant(self.alpha_init), ())
        gamma = self.param("gamma", nn.initializers.ones, (channels,))
        beta = self.param("beta", nn.initializers.zeros, (channels,))
        return gamma * jnp.tanh(alpha * x) + beta


def dyt_bounds(dyt_params) -> tuple[jax.Array, jax.Array]:
    """(lower, upper) bound of a DyT layer's output over all channels (scalars).

    upper = max(|gamma| + beta), lower = min(-|gamma| + beta), as in Algorithm 1.
    """
    gamma, beta = dyt_params["gamma"], dyt_params["beta"]
    upper = jnp.max(jnp.abs(gamma) + beta)
    lower = jnp.min(-jnp.abs(gamma) + beta)
    return lower, upper
