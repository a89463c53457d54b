"""KAN baselines: grid updates by (pivoted) QR under jit keep the fitted curves."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hiker_jax.nn import kan
from hiker_jax.nn.bspline import bspline_basis

Q, P = 2, 3
NUM_BASIS = 23  # 20 intervals on [-1, 1] at step 0.1, plus order 3


@pytest.fixture(scope="module")
def smooth_layer():
    """A KAN layer whose edges are smooth curves: coef fitted to sin / cos / x^2 on [-1, 1]."""
    module = kan.KANLayer(features=P, grid_step=0.1, grid_range=(-1.0, 1.0))
    variables = jax.jit(module.init)(jax.random.PRNGKey(0), jnp.zeros((1, Q)))
    grid = variables["grid"]
    xs = jnp.linspace(-1.0, 1.0, 400)
    design = bspline_basis(xs, grid["grid_start"][0], grid["grid_step"][0], NUM_BASIS, 3)
    curves = jnp.stack([jnp.sin(3 * xs), jnp.cos(2 * xs), xs**2], axis=1)  # (400, P)
    fit = jnp.linalg.lstsq(design, curves)[0]  # (J, P)
    coef = jnp.stack([fit.T, 0.5 * fit.T], axis=0)  # (Q, P, J)
    variables["params"]["coef"] = coef
    return module, variables


@pytest.mark.parametrize("method", kan.METHODS)
def test_refit_keeps_the_curves_under_jit(smooth_layer, method):
    module, variables = smooth_layer
    # Samples drift to [-0.8, 1.2]: the grid moves, the curves must stay.
    x = jax.random.uniform(jax.random.PRNGKey(1), (512, Q), minval=-0.8, maxval=1.2)
    x = x.at[0].set(-0.8).at[1].set(1.2)
    refit = jax.jit(lambda v, x: kan.refit_layer(v["params"], v["grid"], x, 3, method))
    params, grid, error = refit(variables, x)
    np.testing.assert_allclose(np.asarray(grid["grid_start"] + 3 * grid["grid_step"]), -0.8, atol=1e-5)
    np.testing.assert_allclose(np.asarray(grid["grid_start"] + NUM_BASIS * grid["grid_step"]), 1.2, atol=1e-5)
    print(f"{method}: relative refit error {float(error):.2e}")
    assert 0.0 <= float(error) < 1e-2
    assert float(grid["refit_error"]) == float(error) and int(grid["num_updates"]) == 1
    inside = jnp.all(x < 1.0, axis=1)  # where the old curves were defined
    apply = jax.jit(module.apply)
    before, after = apply(variables, x[inside]), apply({"params": params, "grid": grid}, x[inside])
    np.testing.assert_allclose(np.asarray(after), np.asarray(before), atol=2e-2)


@pytest.mark.parametrize("method", kan.METHODS)
def test_refit_error_bounded_and_finite_on_hard_samples(smooth_layer, method):
    module, variables = smooth_layer
    # Few, clustered samples (most basis functions see none) and a constant channel.
    x = jnp.concatenate([jnp.linspace(0.1, 0.3, 30)[:, None], jnp.full((30, 1), 0.5)], axis=1)
    params, grid, error = jax.jit(lambda v, x: kan.refit_layer(v["params"], v["grid"], x, 3, method))(variables, x)
    assert all(np.all(np.isfinite(np.asarray(a))) for a in jax.tree.leaves((params, grid)))
    assert 0.0 <= float(error) <= 1.0 + 1e-5  # least squares never does worse than zero
    # The constant channel keeps its grid and coefficients.
    assert float(grid["grid_step"][1]) == float(variables["grid"]["grid_step"][1])
    np.testing.assert_array_equal(np.asarray(params["coef"][1]), np.asarray(variables["params"]["coef"][1]))
    with pytest.raises(ValueError, match="at least 23 samples"):
        kan.refit_layer(variables["params"], variables["grid"], x[:10], 3, method)


def test_updates_only_until_update_until_and_every_update_every(smooth_layer):
    module, variables = smooth_layer
    x = jax.random.uniform(jax.random.PRNGKey(4), (64, Q))
    update = jax.jit(lambda v, s: kan.update_grid(module, v, s, x, method="qr", update_until=10, update_every=5))
    assert int(update(variables, 5)["grid"]["num_updates"]) == 1
    assert int(update(variables, 6)["grid"]["num_updates"]) == 0  # not a multiple of 5
    chex.assert_trees_all_equal(update(variables, 10), variables)  # second half of training: no-op
    with pytest.raises(ValueError, match="qr_pivot"):
        kan.update_grid(module, variables, 0, x, method="svd")


@pytest.mark.parametrize("power", [5, 7, 9])
def test_pivoted_qr_is_lapack_gelsy(power):
    """On rank-deficient designs (heavy-tailed inputs leave end bases almost without
    samples), "qr_pivot" returns LAPACK gelsy's solution (what pykan's lstsq calls on a CPU)
    at torch's float32 rcond eps * max(N, J): the same rank and the same minimum-norm
    coefficients, so also gelsy's residual."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(power)
    n = 1280
    x = (rng.standard_normal((n, 1)) ** power).astype(np.float32)
    step = (x.max() - x.min()) / (NUM_BASIS - 3)
    design = np.asarray(bspline_basis(jnp.asarray(x), jnp.asarray([x.min() - 3 * step]), jnp.asarray([step]),
                                      NUM_BASIS, 3))[:, 0, :]
    target = rng.standard_normal((n, 4)).astype(np.float32)
    ours = np.asarray(jax.jit(kan._lstsq_qr_pivot)(jnp.asarray(design), jnp.asarray(target)))
    gelsy, _, rank, _ = scipy_linalg.lstsq(design.astype(np.float64), target.astype(np.float64),
                                           cond=np.finfo(np.float32).eps * max(n, NUM_BASIS), lapack_driver="gelsy")
    assert rank < NUM_BASIS  # some bases are dropped
    np.testing.assert_allclose(ours, gelsy, rtol=0, atol=1e-4 * np.abs(gelsy).max())
    residual = lambda c: np.linalg.norm(design.astype(np.float64) @ c - target)  # noqa: E731
    assert residual(ours) == pytest.approx(residual(gelsy), rel=1e-5)
    assert residual(ours) <= np.linalg.norm(target)  # never worse than zero coefficients
