"""Dynamic Kolmogorov-Arnold Network (DyKAN; HIKER, section III-B, III-C, Algorithm 1).

One DyKAN layer maps q inputs to p outputs through q x p learnable B-spline edge functions
that share a single uniform grid (step lambda = ``grid_step``), plus a residual base
branch:

    y   = DyT(x)                                         (q,) bounded per channel
    out = base(y) + sum_q sum_j C[q, p, j] B_j(clip(y))  (p,)
    C[q, p, j] = sum_r A[q, p, r] B[r, j]                low rank, r = ``rank``

Static shapes, dynamic grid. B has a fixed number of columns ``max_basis`` (J_max). The
knots are anchored at initialisation, the initial window of active basis functions in
the middle of the buffer; growing the range only moves the integer window [lo, hi)
outward, so basis functions never move and a newly active column of B starts at exactly
zero: expansion leaves the output unchanged for inputs inside the old range. Inactive columns are masked (zero value, zero gradient).

Variable collections:
- ``params`` (trainable): ``dyt`` {alpha, gamma, beta}, ``A`` (q, p, r), ``B`` (r, J_max),
  ``base_kernel`` (q, p), ``base_bias`` (p,). The base branch is frozen by default through
  ``jax.lax.stop_gradient`` (exactly zero gradient: a plain optimiser needs no mask; no
  weight decay on it), ``train_base=True`` trains it.
- ``grid`` (state, NOT trainable: the optimiser gets ``variables["params"]``): int32
  scalars ``lo``, ``hi`` (active window), ``merged_lo``, ``merged_hi`` (the merged matrix
  B of Algorithm 1; [lo, merged_lo) is the pending set B_b, [merged_hi, hi) the pending set
  B_f), ``step_thre``, ``merge_interval`` (step_incre), ``saturated`` (1 once the window
  hit the buffer's end), ``order``; float32 ``grid_start`` (first knot), ``grid_step``.

``update_grid(variables, step)`` runs Algorithm 1 on every DyKAN layer in ``variables``;
``grid_stats(variables)`` gives scalars for the training log, ``warn_newly_saturated`` warns
(on the host) of a layer whose window reached the buffer's end between two of them.

Without DyT (``use_dyt=False``, the paper's "DyKAN without DyT" ablation) there is no
bound to read, so the layer keeps its initial grid range ``grid_range`` and clamps its
inputs to it; ``DyKAN(input_norm=True)`` puts a LayerNorm on the network input instead,
as the paper does for methods without DyT.

Two numerically identical forward implementations (``impl``):
- ``"dense"``: basis (N, q, J) -> contract with B -> (N, q, r) -> contract with A;
- ``"local"``: only the order + 1 non-zero basis values per input are computed and the
  matching columns of B gathered from a (J - k + 1, k + 1, r) table; the forward pass
  builds nothing of size N x q x J, the backward pass the dense basis once for d/dB (a
  custom VJP, ``_local_contract``).
Neither materialises C. ``bench/networks.py`` times both.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Mapping, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from hiker_jax.nn.bspline import bspline_basis, bspline_local, dense_from_local
from hiker_jax.nn.dyt import DyT, dyt_bounds
from hiker_jax.nn.tree_paths import get_path, set_path

logger = logging.getLogger(__name__)

IMPLS = ("dense", "local")
BASE_ACTIVATIONS = ("silu", "linear")

# A bound within this fraction of a grid step of the edge does not grow the window
# (float rounding of grid_start + hi * grid_step must not add a column).
_SNAP = 1e-3

_GRID_KEYS = ("lo", "hi", "merged_lo", "merged_hi", "step_thre", "merge_interval", "saturated")


def initial_window(grid_range: tuple[float, float], grid_step: float, order: int, max_basis: int):
    """Static initial layout of the grid buffer.

    Returns (lo, hi, grid_start): the initial window [lo, hi) of active basis functions,
    centred in the buffer of ``max_basis`` columns, and the first knot such that the
    active basis functions cover exactly ``grid_range`` (its width rounded up to a whole
    number of grid steps). Raises ValueError when the window does not fit.
    """
    low, high = float(grid_range[0]), float(grid_range[1])
    if not high > low:
        raise ValueError(f"grid_range must be (low, high) with high > low, got {grid_range!r}")
    if not grid_step > 0:
        raise ValueError(f"grid_step must be > 0, got {grid_step!r}")
    intervals = max(1, math.ceil((high - low) / grid_step - 1e-6))
    num_active = intervals + order  # KAN's grid size G plus the order
    if num_active > max_basis:
        raise ValueError(
            f"the initial grid needs {num_active} basis functions (range {grid_range} / step "
            f"{grid_step} = {intervals} intervals + order {order}), more than max_basis={max_basis}; "
            f"raise max_basis to at least {num_active} (leave room to grow) or increase grid_step"
        )
    lo = (max_basis - num_active) // 2
    hi = lo + num_active
    grid_start = low - (lo + order) * grid_step
    return lo, hi, grid_start


def window_range(grid) -> tuple[jax.Array, jax.Array]:
    """(lower, upper) input range covered by a layer's active window, from its ``grid`` state."""
    gs, h = grid["grid_start"], grid["grid_step"]
    lower = gs + (grid["lo"] + grid["order"]).astype(gs.dtype) * h
    upper = gs + grid["hi"].astype(gs.dtype) * h
    return lower, upper


class DyKANLayer(nn.Module):
    """One DyKAN layer: (..., q) -> (..., features).

    Attributes:
      features: output dimension p.
      grid_step: knot spacing lambda (the paper uses 0.2, 0.1, 0.05).
      grid_range: initial grid range [a, b].
      max_basis: J_max, static number of columns of B.
      rank: r of the low-rank factorisation C = A B.
      order: spline degree k.
      use_dyt: DyT before the layer; without it the grid range stays ``grid_range``.
      train_base: train the residual base branch (frozen by default, as in the paper).
      base_activation: "silu" (KAN's residual b(x) = silu(x), default) or "linear".
      merge_interval: Algorithm 1's step_incre; the first merge happens at this step.
      spline_init_scale: std of the initial active columns of B (small, so the initial
        function is dominated by the base branch, as in KAN).
      impl: "dense" or "local" forward pass (identical results, see module docstring).
    """

    features: int
    grid_step: float = 0.1
    grid_range: tuple[float, float] = (-1.0, 1.0)
    max_basis: int = 64
    rank: int = 4
    order: int = 3
    use_dyt: bool = True
    train_base: bool = False
    base_activation: str = "silu"
    merge_interval: int = 10
    spline_init_scale: float = 0.1
    impl: str = "local"

    def _validate(self):
        if self.impl not in IMPLS:
            raise ValueError(f"unknown DyKAN impl {self.impl!r}; valid: {IMPLS}")
        if self.base_activation not in BASE_ACTIVATIONS:
            raise ValueError(f"unknown base_activation {self.base_activation!r}; valid: {BASE_ACTIVATIONS}")
        if not isinstance(self.order, int) or self.order < 0:
            raise ValueError(f"order must be an int >= 0, got {self.order!r}")
        if not isinstance(self.rank, int) or self.rank < 1:
            raise ValueError(f"rank must be an int >= 1, got {self.rank!r}")
        if not isinstance(self.merge_interval, int) or self.merge_interval < 1:
            raise ValueError(f"merge_interval must be an int >= 1, got {self.merge_interval!r}")
        if not isinstance(self.features, int) or self.features < 1:
            raise ValueError(f"features must be an int >= 1, got {self.features!r}")

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        self._validate()
        q, p, r, k, num_basis = x.shape[-1], self.features, self.rank, self.order, self.max_basis
        lo0, hi0, grid_start0 = initial_window(self.grid_range, self.grid_step, k, num_basis)

        i32 = lambda v: jnp.asarray(v, jnp.int32)  # noqa: E731
        f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
        grid = {
            "grid_start": self.variable("grid", "grid_start", f32, grid_start0).value,
            "grid_step": self.variable("grid", "grid_step", f32, self.grid_step).value,
            "order": self.variable("grid", "order", i32, k).value,
            "lo": self.variable("grid", "lo", i32, lo0).value,
            "hi": self.variable("grid", "hi", i32, hi0).value,
        }
        self.variable("grid", "merged_lo", i32, lo0)
        self.variable("grid", "merged_hi", i32, hi0)
        self.variable("grid", "step_thre", i32, self.merge_interval)
        self.variable("grid", "merge_interval", i32, self.merge_interval)
        self.variable("grid", "saturated", i32, 0)

        if self.use_dyt:
            x = DyT(name="dyt")(x)

        # Residual base branch.
        base_kernel = self.param("base_kernel", nn.initializers.lecun_normal(), (q, p))
        base_bias = self.param("base_bias", nn.initializers.zeros, (p,))
        if not self.train_base:
            base_kernel, base_bias = jax.lax.stop_gradient((base_kernel, base_bias))
        base_in = nn.silu(x) if self.base_activation == "silu" else x
        base = base_in @ base_kernel + base_bias

        # Spline branch: low-rank coefficients, masked to the active window.
        def init_b(rng, shape):
            mask0 = (np.arange(num_basis) >= lo0) & (np.arange(num_basis) < hi0)
            return self.spline_init_scale * jax.random.normal(rng, shape) * mask0

        b_matrix = self.param("B", init_b, (r, num_basis))
        a_tensor = self.param("A", nn.initializers.normal(1.0 / math.sqrt(q * r)), (q, p, r))
        columns = jnp.arange(num_basis)
        active = (columns >= grid["lo"]) & (columns < grid["hi"])
        b_active = b_matrix * active  # inactive columns: zero value, zero gradient

        # Inputs beyond the active range are clamped: outputs stay finite, the spline
        # extends as a constant (the base branch sees the raw input).
        lower, upper = window_range(grid)
        x_clamped = jnp.clip(x, lower, upper)
        if self.impl == "dense":
            basis = bspline_basis(x_clamped, grid["grid_start"], grid["grid_step"], num_basis, k)
            per_rank = jnp.einsum("...qj,rj->...qr", basis, b_active)
        else:
            per_rank = _local_contract(x_clamped, grid["grid_start"], grid["grid_step"], b_active, k)
        spline = jnp.einsum("...qr,qpr->...p", per_rank, a_tensor)
        return base + spline


def _gather_columns(first, b_active, order):
    """The order + 1 columns of b_active that an input with first non-zero basis ``first`` uses.

    first: (..., q) int; b_active: (r, J). Returns (..., q, order + 1, r).
    """
    r, num_basis = b_active.shape
    # table[s, i, :] = b_active[:, s + i]. Inputs inside the active range have
    # 0 <= s <= J - k; the zero padding column covers s + k = J at the upper edge (where
    # the basis value is zero).
    padded = jnp.concatenate([b_active, jnp.zeros((r, 1), b_active.dtype)], axis=1)
    num_rows = num_basis - order + 1
    index = np.arange(num_rows)[:, None] + np.arange(order + 1)[None, :]
    table = jnp.transpose(padded[:, index], (1, 2, 0)).reshape(num_rows, (order + 1) * r)
    rows = jnp.take(table, jnp.clip(first, 0, num_rows - 1), axis=0)  # (..., q, (k+1) r)
    return rows.reshape(first.shape + (order + 1, r))


@functools.partial(jax.custom_vjp, nondiff_argnums=(4,))
def _local_contract(x, grid_start, grid_step, b_active, order):
    """sum_j B_j(x) b_active[:, j] using only the order + 1 non-zero basis functions.

    x: (..., q) inside the active range; b_active: (r, J). Returns (..., q, r).

    A custom VJP because the automatic transpose of the gather is a scatter-add of
    N * q rows into a table of ~J rows; XLA:GPU in jaxlib 0.10.2 compiles that f32
    scatter-add to a compare-and-swap loop that is orders of magnitude slower under such
    index contention (openxla/xla#46225, jax-ml/jax#38806). The backward pass here uses
    gathers for d/dx and one matrix product with the dense basis for d/dB instead.
    """
    first, values = bspline_local(x, grid_start, grid_step, order)  # (..., q), (..., q, k+1)
    return jnp.einsum("...qi,...qir->...qr", values, _gather_columns(first, b_active, order))


def _local_contract_fwd(x, grid_start, grid_step, b_active, order):
    return _local_contract(x, grid_start, grid_step, b_active, order), (x, grid_start, grid_step, b_active)


def _local_contract_bwd(order, residuals, g):
    x, grid_start, grid_step, b_active = residuals
    num_basis = b_active.shape[-1]
    (first, values), values_vjp = jax.vjp(lambda x: bspline_local(x, grid_start, grid_step, order), x)
    d_values = jnp.einsum("...qr,...qir->...qi", g, _gather_columns(first, b_active, order))
    (d_x,) = values_vjp((np.zeros(first.shape, jax.dtypes.float0), d_values))
    # d/dB[r, j] = sum over inputs of g[..., r] B_j(x): one (r, N q) x (N q, J) product.
    basis = dense_from_local(first, values, num_basis)
    d_b = jnp.einsum("...qr,...qj->rj", g, basis)
    # The grid is state, not a parameter: no gradient flows to it.
    return d_x, jnp.zeros_like(grid_start), jnp.zeros_like(grid_step), d_b


_local_contract.defvjp(_local_contract_fwd, _local_contract_bwd)


class DyKAN(nn.Module):
    """DyKAN network: hidden DyKAN layers and a DyKAN output layer, (..., in) -> (..., features_out).

    HIKER's actor and critics: hidden=(16, 16, 16) and one DyKAN output layer. Layers are
    named ``layer_0`` .. ``layer_L``; every layer has its own DyT and its own grid.
    ``input_norm`` adds a LayerNorm on the network input (for the no-DyT ablation).
    Other attributes as in ``DyKANLayer``.
    """

    hidden: Sequence[int] = (16, 16, 16)
    features_out: int | None = None
    grid_step: float = 0.1
    grid_range: tuple[float, float] = (-1.0, 1.0)
    max_basis: int = 64
    rank: int = 4
    order: int = 3
    use_dyt: bool = True
    train_base: bool = False
    base_activation: str = "silu"
    merge_interval: int = 10
    spline_init_scale: float = 0.1
    impl: str = "local"
    input_norm: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if self.features_out is None:
            raise ValueError("DyKAN needs features_out (the output dimension)")
        if self.input_norm:
            x = nn.LayerNorm(name="input_norm")(x)
        widths = (*tuple(self.hidden), self.features_out)
        for i, width in enumerate(widths):
            x = DyKANLayer(
                features=width,
                grid_step=self.grid_step,
                grid_range=tuple(self.grid_range),
                max_basis=self.max_basis,
                rank=self.rank,
                order=self.order,
                use_dyt=self.use_dyt,
                train_base=self.train_base,
                base_activation=self.base_activation,
                merge_interval=self.merge_interval,
                spline_init_scale=self.spline_init_scale,
                impl=self.impl,
                name=f"layer_{i}",
            )(x)
        return x


# ----------------------------------------------------------------------------- Algorithm 1


def _is_layer_grid(grid) -> bool:
    return isinstance(grid, Mapping) and all(key in grid for key in _GRID_KEYS)


def _layer_paths(grid, prefix=()):
    """Paths (tuples of keys) of every DyKAN layer's grid state inside a ``grid`` tree."""
    if _is_layer_grid(grid):
        yield prefix
        return
    if isinstance(grid, Mapping):
        for key, sub in grid.items():
            yield from _layer_paths(sub, prefix + (key,))


def warn_newly_saturated(before: Mapping, after: Mapping) -> list[str]:
    """Host side of the window's limit: the one-time warning, on this module's logger, for
    each layer whose ``saturated`` stat is set in ``after`` and not in ``before``.

    Args:
      before, after: two ``grid_stats`` readings (keys "<layer path>/saturated" and its
        "grid_lower" / "grid_upper"; any prefix, e.g. a training iteration's metrics with
        "actor/"), host or device values.

    Returns the paths of the layers warned about. The update itself stays pure, with no host
    callback in its program, so that jax's persistent compilation cache can keep the
    programs it is part of (it skips programs with host callbacks).
    """
    newly = []
    for key, value in after.items():
        if not (key == "saturated" or key.endswith("/saturated")):
            continue
        if not np.any((np.asarray(value) > 0) & ~(np.asarray(before.get(key, 0)) > 0)):
            continue  # per element: one member of a vmapped ensemble may saturate after another
        prefix = key[: -len("saturated")]
        path = prefix.rstrip("/")
        logger.warning(
            "DyKAN layer %s: the grid window reached max_basis; it stops growing and inputs "
            "beyond [%.4g, %.4g] are clamped (raise max_basis or grid_step to allow more)",
            path or "<root>", float(np.min(after[prefix + "grid_lower"])), float(np.max(after[prefix + "grid_upper"])),
        )
        newly.append(path)
    return newly


def _update_layer(params, grid, step):
    """Algorithm 1 for one layer. Returns (params, grid)."""
    if "dyt" not in params:  # no DyT bound to follow: fixed grid range
        return params, grid
    b_matrix = params["B"]
    num_basis = b_matrix.shape[-1]
    gs, h, k = grid["grid_start"], grid["grid_step"], grid["order"]
    lo, hi = grid["lo"], grid["hi"]
    bound_low, bound_high = dyt_bounds(params["dyt"])

    # Window needed to cover [bound_low, bound_high]: hi with gs + hi h >= upper bound,
    # lo with gs + (lo + k) h <= lower bound. Clip before the int cast (huge bounds).
    need_hi = jnp.ceil(jnp.clip((bound_high - gs) / h - _SNAP, -1.0, num_basis + 1.0)).astype(jnp.int32)
    need_lo = jnp.floor(jnp.clip((bound_low - gs) / h + _SNAP, -1.0, num_basis + 1.0)).astype(jnp.int32) - k
    want_hi = jnp.maximum(hi, need_hi)  # the window never shrinks (paper, section III-B)
    want_lo = jnp.minimum(lo, need_lo)
    new_hi = jnp.minimum(want_hi, num_basis)
    new_lo = jnp.maximum(want_lo, 0)
    hit_limit = (want_hi > num_basis) | (want_lo < 0)

    # New columns (pending sets B_b = [new_lo, lo), B_f = [hi, new_hi)) start at exactly zero.
    columns = jnp.arange(num_basis)
    new_columns = ((columns >= new_lo) & (columns < lo)) | ((columns >= hi) & (columns < new_hi))
    b_matrix = jnp.where(new_columns, jnp.zeros_like(b_matrix), b_matrix)

    # Merge the pending sets into B every step_incre steps past step_thre.
    merge = step >= grid["step_thre"]
    grid = dict(grid)
    grid["merged_lo"] = jnp.where(merge, new_lo, grid["merged_lo"])
    grid["merged_hi"] = jnp.where(merge, new_hi, grid["merged_hi"])
    grid["step_thre"] = jnp.where(merge, grid["step_thre"] + grid["merge_interval"], grid["step_thre"])
    grid["lo"], grid["hi"] = new_lo, new_hi

    # set once; the warning is the host's (warn_newly_saturated), not a callback in here
    grid["saturated"] = jnp.where(hit_limit, 1, grid["saturated"]).astype(jnp.int32)

    params = dict(params)
    params["B"] = b_matrix
    return params, grid


def update_grid(variables, step):
    """Algorithm 1 for every DyKAN layer in ``variables`` (a layer's or a network's).

    Reads each layer's DyT bounds from ``params``, grows its active window to cover them
    (never shrinking, stopping at max_basis with ``saturated`` = 1: ``warn_newly_saturated``
    on two ``grid_stats`` readings logs it once), zeroes the newly activated
    columns of B, and merges the pending sets when ``step >= step_thre`` (then
    step_thre += step_incre). Pure and jittable; ``step`` may be a traced int.

    Args:
      variables: {"params": ..., "grid": ..., ...} as returned by ``init``.
      step: current training step (int or int array).

    Returns:
      variables with updated ``params`` (only columns of B) and ``grid``.
    """
    if "grid" not in variables or "params" not in variables:
        raise ValueError(f"update_grid needs variables with 'params' and 'grid'; got keys {list(variables)}")
    params, grid = variables["params"], variables["grid"]
    step = jnp.asarray(step)
    for path in list(_layer_paths(grid)):
        layer_params, layer_grid = _update_layer(get_path(params, path), get_path(grid, path), step)
        params = set_path(params, path, layer_params)
        grid = set_path(grid, path, layer_grid)
    out = dict(variables)
    out["params"], out["grid"] = params, grid
    return out


def grid_stats(variables) -> dict[str, jax.Array]:
    """Scalars to log for every DyKAN layer: active basis count, pending counts, grid range, saturated.

    Keys are "<layer path>/<stat>", e.g. "layer_0/active_basis".
    """
    stats = {}
    grid_tree = variables["grid"]
    for path in _layer_paths(grid_tree):
        grid = get_path(grid_tree, path)
        prefix = "/".join(path) + "/" if path else ""
        lower, upper = window_range(grid)
        stats[prefix + "active_basis"] = grid["hi"] - grid["lo"]
        stats[prefix + "pending_lower"] = grid["merged_lo"] - grid["lo"]
        stats[prefix + "pending_upper"] = grid["hi"] - grid["merged_hi"]
        stats[prefix + "grid_lower"] = lower
        stats[prefix + "grid_upper"] = upper
        stats[prefix + "saturated"] = grid["saturated"]
    return stats
