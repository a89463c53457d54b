"""B-spline basis functions on a uniform grid, any order, static shapes.

On a uniform grid every basis function is a shifted copy of the cardinal B-spline M_k
(degree k, support [0, k + 1]):

    B_j(x) = M_k(u),   u = (x - grid_start) / grid_step - j,

so basis j lives on the knots grid_start + (j + i) * grid_step, i = 0 .. k + 1 (scipy's
``BSpline.basis_element`` on those knots). An input x falls in the grid cell
c = floor(t), t = (x - grid_start) / grid_step, and only the k + 1 basis functions
j = c - k .. c are non-zero there. Their values depend only on the fractional position
f = t - c, through the cardinal recurrence

    M_d(u) = (u * M_{d-1}(u) + (d + 1 - u) * M_{d-1}(u - 1)) / d,

evaluated at u = f, f + 1, .., f + d: O(k^2) element-wise operations per input, no
division by knot differences (generic Cox-de Boor), and exact. ``bspline_local`` gives
the k + 1 non-zero values and the first one's index, ``bspline_basis`` the dense basis
(x.shape + (num_basis,)), ``dense_from_local`` the dense basis from the local form.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _check_order(order: int) -> None:
    if not isinstance(order, int) or order < 0:
        raise ValueError(f"B-spline order must be a non-negative int, got {order!r}")


def bspline_local(x: jax.Array, grid_start, grid_step, order: int = 3) -> tuple[jax.Array, jax.Array]:
    """Non-zero B-spline values at x on a uniform grid.

    Args:
      x: inputs, any shape S.
      grid_start, grid_step: first knot and spacing (> 0), broadcastable against x (e.g.
        one per input channel, (q,) for x of shape (N, q)).
      order: spline degree k (3 = cubic).

    Returns:
      first: int32 array of shape S, index of the first non-zero basis function
        (floor(t) - order; may be negative or beyond any buffer: callers mask).
      values: array S + (order + 1,), values[..., i] = B_{first + i}(x).
    """
    _check_order(order)
    x = jnp.asarray(x)
    t = (x - grid_start) / grid_step
    cell = jnp.floor(t)
    f = t - cell  # in [0, 1); gradients w.r.t. x flow through f only.
    # m[d] holds M_d(f + i) for i = 0 .. d (basis cell - i).
    m = [jnp.ones_like(f)]
    for d in range(1, order + 1):
        nxt = []
        for i in range(d + 1):
            u = f + i
            left = m[i] if i < d else 0.0  # M_{d-1}(u), zero beyond its support
            right = m[i - 1] if i >= 1 else 0.0  # M_{d-1}(u - 1)
            nxt.append((u * left + (d + 1 - u) * right) / d)
        m = nxt
    # m[i] belongs to basis cell - i; reorder so values[..., i] is basis first + i.
    values = jnp.stack(m[::-1], axis=-1)
    first = cell.astype(jnp.int32) - order
    return first, values


def bspline_basis(x: jax.Array, grid_start, grid_step, num_basis: int, order: int = 3) -> jax.Array:
    """Dense B-spline basis on a uniform grid: basis j < num_basis on the knots grid_start +
    (j + i) * grid_step, i = 0 .. order + 1, zero outside its support (no extrapolation); they
    sum to one inside [grid_start + order * grid_step, grid_start + num_basis * grid_step).
    x: any shape S; grid_start, grid_step broadcastable against x; num_basis static (J).
    Returns S + (J,)."""
    if not isinstance(num_basis, int) or num_basis < 1:
        raise ValueError(f"num_basis must be a positive int, got {num_basis!r}")
    first, values = bspline_local(x, grid_start, grid_step, order)
    return dense_from_local(first, values, num_basis)


def dense_from_local(first: jax.Array, values: jax.Array, num_basis: int) -> jax.Array:
    """The local form (first: S int, values: S + (k + 1,)) scattered into the dense basis
    S + (num_basis,); basis functions outside [0, num_basis) are dropped."""
    offset = jnp.arange(num_basis, dtype=jnp.int32) - first[..., None]  # S + (J,)
    # Select values[offset] where 0 <= offset <= k; a sum of k + 1 compares fuses well.
    basis = jnp.zeros(offset.shape, values.dtype)
    for i in range(values.shape[-1]):
        basis = basis + jnp.where(offset == i, values[..., i : i + 1], 0.0)
    return basis
