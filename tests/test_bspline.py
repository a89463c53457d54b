"""B-spline basis: scipy parity, sums to one, local form, jit/vmap/grad."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import BSpline

from hiker_jax.nn.bspline import bspline_basis, bspline_local


def scipy_basis(x, grid_start, grid_step, num_basis, order):
    out = np.zeros(x.shape + (num_basis,))
    for j in range(num_basis):
        knots = grid_start + (j + np.arange(order + 2)) * grid_step
        out[..., j] = np.nan_to_num(BSpline.basis_element(knots, extrapolate=False)(x))
    return out


@pytest.mark.parametrize("order", [1, 2, 3])
def test_basis_equals_scipy_on_random_grids(order):
    rng = np.random.default_rng(order)
    for _ in range(5):
        grid_start = rng.uniform(-2.0, 0.0)
        grid_step = rng.uniform(0.05, 0.5)
        num_basis = int(rng.integers(order + 1, 16))
        span = (num_basis + order + 1) * grid_step
        x = rng.uniform(grid_start - 0.5 * span, grid_start + 1.5 * span, size=(400,))
        ours = np.asarray(bspline_basis(jnp.asarray(x, jnp.float32), grid_start, grid_step, num_basis, order))
        ref = scipy_basis(x.astype(np.float32).astype(np.float64), grid_start, grid_step, num_basis, order)
        np.testing.assert_allclose(ours, ref, atol=2e-5)


def test_order_zero_equals_scipy_away_from_knots():
    x = np.linspace(-1.05, 1.95, 31)  # off the knots
    ours = np.asarray(bspline_basis(jnp.asarray(x, jnp.float32), -1.0, 0.2, 10, 0))
    np.testing.assert_allclose(ours, scipy_basis(x, -1.0, 0.2, 10, 0), atol=1e-6)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_partition_of_unity_inside_grid_and_zero_outside(order):
    grid_start, grid_step, num_basis = -0.7, 0.13, 12
    inside = jnp.linspace(grid_start + order * grid_step, grid_start + num_basis * grid_step - 1e-4, 997)
    basis = bspline_basis(inside, grid_start, grid_step, num_basis, order)
    np.testing.assert_allclose(np.asarray(basis.sum(-1)), 1.0, atol=1e-5)
    assert float(basis.min()) >= 0.0
    far = jnp.array([grid_start - 5.0, grid_start + 100.0, 1e6, -1e6])
    np.testing.assert_array_equal(np.asarray(bspline_basis(far, grid_start, grid_step, num_basis, order)), 0.0)


def test_local_values_match_dense_and_per_channel_grids_broadcast():
    x = jax.random.uniform(jax.random.PRNGKey(0), (50, 3), minval=-1.5, maxval=1.5)
    grid_start = jnp.array([-1.9, -2.3, -2.5])  # all of x inside the 40 basis
    grid_step = jnp.array([0.1, 0.2, 0.3])
    dense = bspline_basis(x, grid_start, grid_step, 40, 3)
    first, values = bspline_local(x, grid_start, grid_step, 3)
    gathered = jnp.take_along_axis(dense, first[..., None] + jnp.arange(4), axis=-1)
    np.testing.assert_allclose(np.asarray(gathered), np.asarray(values), atol=1e-6)
    for c in range(3):  # each channel on its own grid
        alone = bspline_basis(x[:, c], grid_start[c], grid_step[c], 40, 3)
        np.testing.assert_allclose(np.asarray(dense[:, c]), np.asarray(alone), atol=1e-6)


def test_jit_vmap_grad():
    f = jax.jit(lambda x: bspline_basis(x, -1.3, 0.1, 26, 3))
    x = jnp.linspace(-0.9, 0.9, 64)
    np.testing.assert_allclose(np.asarray(jax.vmap(f)(x[:, None])[:, 0]), np.asarray(f(x)), atol=1e-7)
    # Inside the grid the sum is constant (zero derivative); one basis has the cardinal
    # cubic's derivative.
    grad_sum = jax.vmap(jax.grad(lambda s: f(s).sum()))(x)
    np.testing.assert_allclose(np.asarray(grad_sum), 0.0, atol=1e-3)
    knots = -1.3 + (10 + np.arange(5)) * 0.1
    xs = np.linspace(knots[0] + 0.01, knots[-1] - 0.01, 25)
    ours = jax.vmap(jax.grad(lambda s: f(s)[10]))(jnp.asarray(xs, jnp.float32))
    ref = BSpline.basis_element(knots, extrapolate=False).derivative()(xs)
    np.testing.assert_allclose(np.asarray(ours), ref, atol=2e-3)
    assert np.isfinite(np.asarray(jax.grad(lambda s: f(s).sum())(jnp.float32(1e6))))


def test_bad_arguments():
    with pytest.raises(ValueError, match="order"):
        bspline_basis(jnp.zeros(3), 0.0, 0.1, 5, order=-1)
    with pytest.raises(ValueError, match="num_basis"):
        bspline_basis(jnp.zeros(3), 0.0, 0.1, 0)
