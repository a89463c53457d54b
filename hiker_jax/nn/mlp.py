"""MLP baselines of HIKER's section V-A: ROMAN's MLP (3 x 256), MLP + DyT, and a
multi-head critic (shared trunk, one value head per task) for the GTHSL-style baseline."""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from hiker_jax.nn.dyt import DyT

# ML-Agents (ROMAN's trainer) uses Swish = SiLU between its dense layers.
ACTIVATIONS = {"silu": nn.silu, "tanh": jnp.tanh, "relu": nn.relu, "gelu": nn.gelu}


def _activation(name: str):
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; valid: {tuple(ACTIVATIONS)}")
    return ACTIVATIONS[name]


class MLP(nn.Module):
    """Dense network (..., in) -> (..., features_out).

    Attributes:
      hidden: hidden widths (ROMAN: 3 x 256).
      features_out: output dimension.
      activation: "silu" (ML-Agents' Swish, default), "tanh", "relu" or "gelu".
      use_dyt: DyT before every dense layer (the paper's "MLP + DyT" baseline).
      input_norm: LayerNorm on the input (the paper's normalisation layer for methods
        without DyT).
    """

    hidden: Sequence[int] = (256, 256, 256)
    features_out: int | None = None
    activation: str = "silu"
    use_dyt: bool = False
    input_norm: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if self.features_out is None:
            raise ValueError("MLP needs features_out (the output dimension)")
        act = _activation(self.activation)
        if self.input_norm:
            x = nn.LayerNorm(name="input_norm")(x)
        widths = (*tuple(self.hidden), self.features_out)
        for i, width in enumerate(widths):
            if self.use_dyt:
                x = DyT(name=f"dyt_{i}")(x)
            x = nn.Dense(width, name=f"dense_{i}")(x)
            if i < len(widths) - 1:
                x = act(x)
        return x


class MultiHeadCritic(nn.Module):
    """Shared MLP trunk with ``num_heads`` value heads: (..., in) -> (..., num_heads, features_out).

    GTHSL-style multi-critic: one head per task; pick the task's head with
    ``select_head``.
    """

    num_heads: int
    hidden: Sequence[int] = (256, 256, 256)
    features_out: int = 1
    activation: str = "silu"
    input_norm: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if not isinstance(self.num_heads, int) or self.num_heads < 1:
            raise ValueError(f"num_heads must be an int >= 1, got {self.num_heads!r}")
        act = _activation(self.activation)
        if self.input_norm:
            x = nn.LayerNorm(name="input_norm")(x)
        for i, width in enumerate(self.hidden):
            x = act(nn.Dense(width, name=f"dense_{i}")(x))
        heads = nn.Dense(self.num_heads * self.features_out, name="heads")(x)
        return heads.reshape(heads.shape[:-1] + (self.num_heads, self.features_out))


def select_head(values: jax.Array, head: jax.Array | int) -> jax.Array:
    """Pick one head per sample.

    Args:
      values: (..., num_heads, F) output of ``MultiHeadCritic``.
      head: int, or int array of shape (...) (one head index per sample).

    Returns:
      (..., F)
    """
    head = jnp.broadcast_to(jnp.asarray(head, jnp.int32), values.shape[:-2])
    # A one-hot sum rather than a gather: its gradient needs no scatter-add.
    onehot = jax.nn.one_hot(head, values.shape[-2], dtype=values.dtype)
    return jnp.einsum("...h,...hf->...f", onehot, values)
