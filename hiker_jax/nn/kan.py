"""KAN baseline (Liu et al. 2024) with the grid updates compared in HIKER, section V-A.

A KAN layer maps (..., q) -> (..., p) through q x p B-spline edge functions with full-rank
coefficients ``coef`` (q, p, G + k) plus a residual base branch (dense layer of silu(x),
frozen unless ``train_base``). Every input channel has its own uniform grid of G intervals
(``grid`` collection: ``grid_start`` (q,), ``grid_step`` (q,)); it starts on the same grid
as DyKAN (``grid_range`` / ``grid_step``) and, as in pykan, inputs outside the grid get a
zero spline (only the base branch responds there).

Grid update (pykan's ``update_grid_from_samples``, uniform-grid variant): from a batch of
samples, each layer's grid is moved to the range [min, max] of the inputs it receives,
keeping G (static shapes), and its coefficients are refit so the new splines match the old
curves on those samples, by least squares per input channel:

- ``"qr"``: Householder QR of the design matrix (``jnp.linalg.qr``), with a tiny ridge
  (rows sqrt(ridge * N) * I appended) so basis functions without samples get a zero
  coefficient instead of a division by zero;
- ``"qr_pivot"``: LAPACK gelsy's least squares, which pykan's ``torch.linalg.lstsq`` runs
  on CPU: QR with column pivoting (``jax.lax.linalg.qr(pivoting=True)``, LAPACK geqp3; on
  GPU through MAGMA or the host, see JAX's ``jax_use_magma``), the rank decided by the
  condition number of the leading triangular block against 1 / rcond, rcond =
  eps * max(N, G + k), and the minimum-norm solution of that rank (tested against
  scipy's gelsy). An earlier version kept pivots by |R_ii| > rcond |R_00| and returned the
  basic solution (dropped columns zero): its coefficients blew up and every KAN (3) run
  failed (2026-12-18).

The four configurations of the paper: (1) frozen base, no update; (2) "qr", frozen base;
(3) "qr_pivot", frozen base; (4) "qr", trainable base. Updates run only while
step < ``update_until`` (the paper: the first half of training).

The ``grid`` collection is state, not trainable: give the optimiser only
``variables["params"]``. It also records ``refit_error`` (relative RMS error of the last
refit against the old curves on the samples, averaged over channels) and ``num_updates``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from hiker_jax.nn.bspline import bspline_basis
from hiker_jax.nn.dykan import BASE_ACTIVATIONS
from hiker_jax.nn.tree_paths import get_path, set_path

METHODS = ("qr", "qr_pivot")
_GRID_KEYS = ("grid_start", "grid_step", "refit_error", "num_updates", "order")


def num_intervals(grid_range: tuple[float, float], grid_step: float) -> int:
    """G, the number of grid intervals of the initial grid (same rule as DyKAN)."""
    low, high = float(grid_range[0]), float(grid_range[1])
    if not high > low:
        raise ValueError(f"grid_range must be (low, high) with high > low, got {grid_range!r}")
    if not grid_step > 0:
        raise ValueError(f"grid_step must be > 0, got {grid_step!r}")
    return max(1, math.ceil((high - low) / grid_step - 1e-6))


class KANLayer(nn.Module):
    """KAN layer (..., q) -> (..., features) with a per-channel uniform grid of G intervals."""

    features: int
    grid_step: float = 0.1
    grid_range: tuple[float, float] = (-1.0, 1.0)
    order: int = 3
    train_base: bool = False
    base_activation: str = "silu"
    spline_init_scale: float = 0.1

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if self.base_activation not in BASE_ACTIVATIONS:
            raise ValueError(f"unknown base_activation {self.base_activation!r}; valid: {BASE_ACTIVATIONS}")
        if not isinstance(self.order, int) or self.order < 0:
            raise ValueError(f"order must be an int >= 0, got {self.order!r}")
        q, p, k = x.shape[-1], self.features, self.order
        intervals = num_intervals(self.grid_range, self.grid_step)
        num_basis = intervals + k
        start0 = float(self.grid_range[0]) - k * self.grid_step
        grid_start = self.variable("grid", "grid_start", lambda: jnp.full((q,), start0, jnp.float32)).value
        grid_step = self.variable("grid", "grid_step", lambda: jnp.full((q,), self.grid_step, jnp.float32)).value
        self.variable("grid", "refit_error", lambda: jnp.zeros((), jnp.float32))
        self.variable("grid", "num_updates", lambda: jnp.zeros((), jnp.int32))
        self.variable("grid", "order", lambda: jnp.asarray(k, jnp.int32))
        # The grid update refits each layer on the inputs it receives.
        self.sow("intermediates", "inputs", x)

        base_kernel = self.param("base_kernel", nn.initializers.lecun_normal(), (q, p))
        base_bias = self.param("base_bias", nn.initializers.zeros, (p,))
        if not self.train_base:
            base_kernel, base_bias = jax.lax.stop_gradient((base_kernel, base_bias))
        base_in = nn.silu(x) if self.base_activation == "silu" else x
        base = base_in @ base_kernel + base_bias

        coef = self.param("coef", nn.initializers.normal(self.spline_init_scale / math.sqrt(q)), (q, p, num_basis))
        basis = bspline_basis(x, grid_start, grid_step, num_basis, k)  # (..., q, J)
        return base + jnp.einsum("...qj,qpj->...p", basis, coef)


class KAN(nn.Module):
    """KAN network (..., in) -> (..., features_out); layers ``layer_0`` .. ``layer_L``."""

    hidden: Sequence[int] = (16, 16, 16)
    features_out: int | None = None
    grid_step: float = 0.1
    grid_range: tuple[float, float] = (-1.0, 1.0)
    order: int = 3
    train_base: bool = False
    base_activation: str = "silu"
    spline_init_scale: float = 0.1
    input_norm: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if self.features_out is None:
            raise ValueError("KAN needs features_out (the output dimension)")
        if self.input_norm:
            x = nn.LayerNorm(name="input_norm")(x)
        for i, width in enumerate((*tuple(self.hidden), self.features_out)):
            x = KANLayer(
                features=width,
                grid_step=self.grid_step,
                grid_range=tuple(self.grid_range),
                order=self.order,
                train_base=self.train_base,
                base_activation=self.base_activation,
                spline_init_scale=self.spline_init_scale,
                name=f"layer_{i}",
            )(x)
        return x


# ----------------------------------------------------------------------------- least squares


def _lstsq_qr(design: jax.Array, target: jax.Array, ridge: float) -> jax.Array:
    """argmin_c |design c - target|^2 + ridge N |c|^2 through Householder QR.

    design: (N, J), target: (N, P) -> (J, P).
    """
    n, j = design.shape
    augmented = jnp.concatenate([design, math.sqrt(ridge * n) * jnp.eye(j, dtype=design.dtype)], axis=0)
    rhs = jnp.concatenate([target, jnp.zeros((j, target.shape[1]), target.dtype)], axis=0)
    q, r = jnp.linalg.qr(augmented, mode="reduced")
    return jax.scipy.linalg.solve_triangular(r, q.T @ rhs, lower=False)


def _lstsq_qr_pivot(design: jax.Array, target: jax.Array) -> jax.Array:
    """Least squares as LAPACK gelsy (what pykan's ``torch.linalg.lstsq`` calls on a CPU).

    QR with column pivoting, design[:, perm] = Q R; the rank r is the size of the largest
    leading block R[:r, :r] whose condition number stays below 1 / rcond, rcond =
    eps * max(N, J) (torch's default for float32); the solution is the minimum-norm one of
    the first r rows, [R11 R12] z = (Q^T target)[:r], taken through an SVD of those rows
    (gelsy uses a complete orthogonal factorisation; the result is the same).
    design: (N, J), target: (N, P) -> (J, P).
    """
    n, j = design.shape
    q, r, perm = jax.lax.linalg.qr(design, pivoting=True, full_matrices=False)
    rcond = jnp.finfo(design.dtype).eps * max(n, j)
    index = jnp.arange(j)
    # The rule of thumb |R_ii| > rcond |R_00| can keep a leading block far worse
    # conditioned than 1 / rcond; the basic solution it then gave (an earlier version)
    # fitted worse than zero coefficients in PPO (relative refit error up to 4) and grids
    # grew to 1e5.
    # So the rank is decided on the condition number of each leading block (exact here,
    # through the singular values of the block padded with |R_00| on the diagonal, which
    # lies inside the block's singular range; gelsy estimates it incrementally).
    pad = jnp.abs(r[0, 0])

    def inverse_condition(k):  # of R[:k+1, :k+1]
        inside = (index[:, None] <= k) & (index[None, :] <= k)
        block = jnp.where(inside, r, jnp.where(index[:, None] == index[None, :], pad, 0.0))
        singular = jnp.linalg.svd(block, compute_uv=False)
        return singular[-1] / singular[0]  # NaN for an all-zero design: rank 0

    # lax.map, not vmap: one LAPACK call per block (see refit_layer on batched LAPACK).
    rank = jnp.sum(jnp.cumprod(jax.lax.map(inverse_condition, index) > rcond))
    kept = index < rank
    rows = jnp.where(kept[:, None], r, 0.0)  # [R11 R12; 0 0]: exactly rank r
    rhs = jnp.where(kept[:, None], q.T @ target, 0.0)
    u, singular, vt = jnp.linalg.svd(rows, full_matrices=False)
    inverse = jnp.where(kept, 1.0 / jnp.where(kept, singular, 1.0), 0.0)  # the r nonzero ones
    z = vt.T @ (inverse[:, None] * (u.T @ rhs))
    return jnp.zeros_like(z).at[perm].set(z)


def refit_layer(params, grid, inputs: jax.Array, order: int, method: str, ridge: float = 1e-6):
    """Move one KAN layer's grids to the sample range and refit its coefficients.

    Args:
      params: the layer's params ({"coef": (q, p, J), ...}).
      grid: the layer's grid state ({"grid_start": (q,), "grid_step": (q,), ...}).
      inputs: (N, q) samples of the layer's input; N >= J.
      order: spline degree k (static).
      method: "qr" or "qr_pivot".
      ridge: ridge weight for "qr" (relative to N).

    Returns:
      (params, grid, error): new params and grid (refit_error, num_updates updated) and
      the refit's relative RMS error against the old curves, averaged over channels.
    """
    if method not in METHODS:
        raise ValueError(f"unknown KAN grid update method {method!r}; valid: {METHODS}")
    coef = params["coef"]
    q, p, num_basis = coef.shape
    inputs = inputs.reshape(-1, q)
    n = inputs.shape[0]
    if n < num_basis:
        raise ValueError(f"a KAN grid update needs at least {num_basis} samples (basis functions per edge), got {n}")
    intervals = num_basis - order
    old_start, old_step = grid["grid_start"], grid["grid_step"]
    # Old curves on the samples, per input channel: (q, N, p).
    old_basis = bspline_basis(inputs, old_start, old_step, num_basis, order)
    target = jnp.einsum("nqj,qpj->qnp", old_basis, coef)

    low, high = inputs.min(axis=0), inputs.max(axis=0)
    width = high - low
    # A channel whose samples (nearly) coincide keeps its grid: no range to fit.
    movable = width > 1e-6 * jnp.maximum(1.0, jnp.abs(high))
    new_step = jnp.where(movable, width / intervals, old_step)
    new_start = jnp.where(movable, low - order * new_step, old_start)
    design = jnp.moveaxis(bspline_basis(inputs, new_start, new_step, num_basis, order), 1, 0)  # (q, N, J)

    if method == "qr":
        solve = functools.partial(_lstsq_qr, ridge=ridge)
    else:
        solve = _lstsq_qr_pivot
    # One channel at a time (lax.map, not vmap): jaxlib splits a batched LAPACK call over
    # the CPU thread pool and blocks a pool thread until it is done, so two such calls
    # running side by side (the actor's and a critic's refits) deadlocked XLA's CPU runtime
    # on 2 cores (gdb: two ParallelBatchMap waits, 2026-12-18). An unbatched call runs inline.
    new_coef = jax.lax.map(lambda pair: solve(*pair), (design, target))  # (q, J, p)
    new_coef = jnp.where(movable[:, None, None], new_coef, jnp.swapaxes(coef, 1, 2))
    fitted = jnp.einsum("qnj,qjp->qnp", design, new_coef)
    residual = jnp.sqrt(jnp.sum((fitted - target) ** 2, axis=(1, 2)))
    scale = jnp.sqrt(jnp.sum(target**2, axis=(1, 2)))
    error = jnp.mean(residual / jnp.maximum(scale, 1e-12))

    params = dict(params)
    params["coef"] = jnp.swapaxes(new_coef, 1, 2)
    grid = dict(grid)
    grid["grid_start"], grid["grid_step"] = new_start, new_step
    grid["refit_error"] = error
    grid["num_updates"] = grid["num_updates"] + 1
    return params, grid, error


def _layer_paths(tree, prefix=()):
    if isinstance(tree, Mapping) and all(key in tree for key in _GRID_KEYS):
        yield prefix
        return
    if isinstance(tree, Mapping):
        for key, sub in tree.items():
            yield from _layer_paths(sub, prefix + (key,))


def _ordered_layer_paths(grid):
    """Layer paths in network order (layer_0, layer_1, ..., layer_10)."""

    def key(path):
        return tuple(int(p.rsplit("_", 1)[1]) if p.rsplit("_", 1)[-1].isdigit() else -1 for p in path)

    return sorted(_layer_paths(grid), key=key)




def update_grid(
    module: nn.Module,
    variables,
    step,
    x: jax.Array,
    *,
    method: str,
    update_until: int | None = None,
    update_every: int = 1,
    ridge: float = 1e-6,
):
    """Grid update of every layer of a KAN ``module`` from a batch ``x`` of network inputs.

    Runs when step < update_until (None: always) and step % update_every == 0; otherwise
    returns ``variables`` unchanged (a ``lax.cond``, so skipped steps cost nothing). Layers
    are refit in order, each on the inputs it receives from the already refit layers
    before it (pykan's ``update_grid_from_samples``).
    Pure and jittable; ``step`` may be traced.

    Args:
      module: the ``KAN`` (or ``KANLayer``) that made ``variables``.
      variables: {"params": ..., "grid": ...}.
      step: current training step.
      x: (N, in) batch of network inputs, N >= G + k.
      method: "qr" or "qr_pivot".
    """
    if method not in METHODS:
        raise ValueError(f"unknown KAN grid update method {method!r}; valid: {METHODS}")
    if not isinstance(update_every, int) or update_every < 1:
        raise ValueError(f"update_every must be an int >= 1, got {update_every!r}")
    order = module.order

    def refit_all(variables):
        # Layer by layer, as pykan does: layer l is refit on the inputs that the already
        # refit layers 0 .. l-1 produce, so each refit sees the network it will serve.
        for path in _ordered_layer_paths(variables["grid"]):
            _, state = module.apply(variables, x, mutable=["intermediates"])
            (layer_inputs,) = get_path(state["intermediates"], path)["inputs"]
            layer_params, layer_grid, _ = refit_layer(
                get_path(variables["params"], path), get_path(variables["grid"], path), layer_inputs, order, method, ridge
            )
            variables = dict(variables)
            variables["params"] = set_path(variables["params"], path, layer_params)
            variables["grid"] = set_path(variables["grid"], path, layer_grid)
        return variables

    step = jnp.asarray(step)
    run = step % update_every == 0
    if update_until is not None:
        run = run & (step < update_until)
    variables = dict(variables)
    return jax.lax.cond(run, refit_all, lambda v: v, variables)


def grid_stats(variables) -> dict[str, jax.Array]:
    """Scalars to log per KAN layer: grid range (union over channels), mean step, last refit error, updates done."""
    stats = {}
    grid_tree = variables["grid"]
    for path in _layer_paths(grid_tree):
        grid = get_path(grid_tree, path)
        prefix = "/".join(path) + "/" if path else ""
        num_basis = get_path(variables["params"], path)["coef"].shape[-1]
        lower = grid["grid_start"] + grid["order"] * grid["grid_step"]
        upper = grid["grid_start"] + num_basis * grid["grid_step"]
        stats[prefix + "grid_lower"] = jnp.min(lower)
        stats[prefix + "grid_upper"] = jnp.max(upper)
        stats[prefix + "refit_error"] = grid["refit_error"]
        stats[prefix + "num_updates"] = grid["num_updates"]
        stats[prefix + "grid_step_mean"] = jnp.mean(grid["grid_step"])
    return stats

