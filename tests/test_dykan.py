"""DyKAN: low-rank forward, knowledge-preserving expansion (Algorithm 1), static shapes."""

import logging

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hiker_jax.nn import dykan
from hiker_jax.nn.bspline import bspline_basis
from hiker_jax.nn.dykan import DyKAN, DyKANLayer, grid_stats, update_grid

Q, P, RANK, MAX_BASIS = 3, 2, 4, 40  # initial window: 20 intervals + 3 = 23 of 40 columns
jit_update = jax.jit(update_grid)


def layer(**kw):
    return DyKANLayer(features=P, grid_step=0.1, grid_range=(-1.0, 1.0), max_basis=MAX_BASIS, rank=RANK, **kw)


def with_gamma(variables, gamma, beta=None, path=()):
    """Copy of variables with DyT's gamma (and beta) of the layer at ``path`` replaced."""
    params = jax.tree.map(lambda a: a, variables["params"])
    node = params
    for key in path:
        node = node[key]
    node["dyt"]["gamma"] = jnp.asarray(gamma, jnp.float32)
    if beta is not None:
        node["dyt"]["beta"] = jnp.asarray(beta, jnp.float32)
    return {**variables, "params": params}


@pytest.fixture(scope="module")
def small_net():
    """A two-layer DyKAN (shared by several tests to keep compile time low)."""
    net = DyKAN(hidden=(8,), features_out=3, max_basis=48, merge_interval=5)
    x = jax.random.normal(jax.random.PRNGKey(3), (16, 4))
    return net, x, jax.jit(net.init)(jax.random.PRNGKey(4), x)


@pytest.fixture(scope="module")
def layer_vars():
    x = jnp.zeros((1, Q))
    variables = jax.jit(layer().init)(jax.random.PRNGKey(0), x)
    # Random values in every column of B, so the tests see the mask at work.
    b = jax.random.normal(jax.random.PRNGKey(1), (RANK, MAX_BASIS))
    variables["params"]["B"] = b
    return variables


def reference_forward(variables, x):
    """Materialised C[q, p, j] = sum_r A[q, p, r] B[r, j] over the active window."""
    params, grid = variables["params"], variables["grid"]
    dyt = params["dyt"]
    y = dyt["gamma"] * jnp.tanh(dyt["alpha"] * x) + dyt["beta"]
    lower, upper = dykan.window_range(grid)
    basis = bspline_basis(jnp.clip(y, lower, upper), grid["grid_start"], grid["grid_step"], MAX_BASIS, 3)
    active = (jnp.arange(MAX_BASIS) >= grid["lo"]) & (jnp.arange(MAX_BASIS) < grid["hi"])
    coef = jnp.einsum("qpr,rj->qpj", params["A"], params["B"] * active)
    base = jax.nn.silu(y) @ params["base_kernel"] + params["base_bias"]
    return base + jnp.einsum("nqj,qpj->np", basis, coef)


def test_init_collections_and_shapes(small_net):
    shapes = jax.eval_shape(
        DyKAN(hidden=(16, 16, 16), features_out=4, max_basis=64, rank=4).init, jax.random.PRNGKey(0), jnp.zeros((2, 7))
    )
    assert set(shapes) == {"params", "grid"}
    first = shapes["params"]["layer_0"]
    assert first["B"].shape == (4, 64) and first["A"].shape == (7, 16, 4)
    assert shapes["params"]["layer_3"]["A"].shape == (16, 4, 4)
    assert any("gamma" in name for name in first["dyt"])
    assert all(v.dtype == jnp.int32 for k, v in shapes["grid"]["layer_0"].items() if k not in ("grid_start", "grid_step"))
    lo, hi, grid_start = dykan.initial_window((-1.0, 1.0), 0.1, 3, 64)
    assert (lo, hi) == ((64 - 23) // 2, (64 - 23) // 2 + 23)  # centred, room to grow both ways
    assert grid_start + (lo + 3) * 0.1 == pytest.approx(-1.0)
    _, _, variables = small_net
    grid = variables["grid"]["layer_0"]
    lo, hi = int(grid["lo"]), int(grid["hi"])
    assert hi - lo == 23 and lo == (48 - 23) // 2
    np.testing.assert_allclose(dykan.window_range(grid), (-1.0, 1.0), atol=1e-5)
    b = np.asarray(variables["params"]["layer_0"]["B"])
    assert np.all(b[:, :lo] == 0) and np.all(b[:, hi:] == 0) and np.any(b[:, lo:hi] != 0)


@pytest.mark.parametrize("impl", dykan.IMPLS)
def test_forward_equals_materialised_low_rank_form(layer_vars, impl):
    x = jax.random.normal(jax.random.PRNGKey(2), (64, Q)) * 3.0
    grown = jit_update(with_gamma(layer_vars, [1.4, 0.7, 1.0], [0.2, 0.0, -0.1]), 0)
    apply, reference = jax.jit(layer(impl=impl).apply), jax.jit(reference_forward)
    for variables in (layer_vars, grown):
        np.testing.assert_allclose(np.asarray(apply(variables, x)), np.asarray(reference(variables, x)), atol=2e-5)


def test_expansion_preserves_outputs_inside_old_range(layer_vars):
    # DyT has been trained to a wider range: gamma = 1.7 on one channel, a shift on another.
    trained = with_gamma(layer_vars, [1.7, 1.0, 0.9], [0.0, -0.5, 0.0])
    old_lower, old_upper = dykan.window_range(trained["grid"])
    grown = jit_update(trained, 0)
    new_lower, new_upper = dykan.window_range(grown["grid"])
    assert float(new_upper) >= 1.7 > float(old_upper) and float(new_lower) <= -1.5 < float(old_lower)
    # Newly activated columns start at exactly zero, old ones are untouched.
    lo, hi = int(trained["grid"]["lo"]), int(trained["grid"]["hi"])
    new_lo, new_hi = int(grown["grid"]["lo"]), int(grown["grid"]["hi"])
    b_new = np.asarray(grown["params"]["B"])
    assert np.all(b_new[:, new_lo:lo] == 0) and np.all(b_new[:, hi:new_hi] == 0)
    np.testing.assert_array_equal(b_new[:, lo:hi], np.asarray(trained["params"]["B"])[:, lo:hi])
    # Inputs whose DyT output lies inside the old range: same output (to float rounding).
    params = trained["params"]["dyt"]
    x = jax.random.normal(jax.random.PRNGKey(9), (2000, Q)) * 2.0
    y = params["gamma"] * jnp.tanh(params["alpha"] * x) + params["beta"]
    inside = jnp.all((y >= old_lower) & (y <= old_upper), axis=1)
    assert 100 < int(inside.sum()) < 1900
    for impl in dykan.IMPLS:
        apply = jax.jit(layer(impl=impl).apply)
        before, after = apply(trained, x[inside]), apply(grown, x[inside])
        np.testing.assert_allclose(np.asarray(after), np.asarray(before), atol=1e-6, rtol=0)
    # Outside the old range the grown layer now resolves inputs it used to clamp.
    out = x[~inside]
    assert not np.allclose(np.asarray(apply(trained, out)), np.asarray(apply(grown, out)))


def test_pending_sets_and_merge(layer_vars):
    trained = with_gamma(layer_vars, [1.5, 1.0, 1.0])
    thre = int(trained["grid"]["step_thre"])
    pending = jit_update(trained, thre - 1)["grid"]
    assert int(pending["hi"]) > int(pending["merged_hi"])  # B_f holds the new columns
    assert int(pending["lo"]) < int(pending["merged_lo"])  # B_b too (|gamma| is symmetric)
    assert int(pending["step_thre"]) == thre
    merged = jit_update({**trained, "grid": pending}, thre)["grid"]
    assert int(merged["merged_hi"]) == int(merged["hi"]) and int(merged["merged_lo"]) == int(merged["lo"])
    assert int(merged["step_thre"]) == thre + int(merged["merge_interval"])
    stats = grid_stats({**trained, "grid": pending})
    assert int(stats["pending_upper"]) > 0 and int(stats["pending_lower"]) > 0
    assert int(grid_stats({**trained, "grid": merged})["pending_upper"]) == 0
    # The window never shrinks when DyT's range does.
    shrunk = jit_update({**with_gamma(trained, [0.3, 0.3, 0.3]), "grid": merged}, thre + 1)["grid"]
    assert int(shrunk["hi"]) == int(merged["hi"]) and int(shrunk["lo"]) == int(merged["lo"])


def test_jitted_apply_traced_once_across_expansions(small_net):
    net, x, variables = small_net
    traces = {"apply": 0, "update": 0}

    @jax.jit
    def apply(v, x):
        traces["apply"] += 1
        return net.apply(v, x)

    @jax.jit
    def update(v, step):
        traces["update"] += 1
        return update_grid(v, step)

    sizes = []
    for step, gamma in enumerate([1.0, 1.2, 1.5, 1.9, 2.2]):
        variables = with_gamma(variables, jnp.full((4,), gamma), path=("layer_0",))
        variables = update(variables, step)
        sizes.append(int(grid_stats(variables)["layer_0/active_basis"]))
        assert np.all(np.isfinite(np.asarray(apply(variables, x))))
    assert sizes == sorted(sizes) and sizes[-1] > sizes[0]  # it grew several times
    assert traces == {"apply": 1, "update": 1}
    chex.assert_trees_all_equal_shapes(variables, small_net[2])


@pytest.mark.parametrize("impl", dykan.IMPLS)
def test_gradients_finite_and_zero_on_inactive_columns(layer_vars, impl):
    x = jax.random.normal(jax.random.PRNGKey(5), (32, Q)) * 2.0
    for train_base in (False, True):
        module = layer(impl=impl, train_base=train_base)

        def loss(params, x):
            return jnp.sum(module.apply({**layer_vars, "params": params}, x) ** 2)

        grads, grad_x = jax.jit(jax.grad(loss, argnums=(0, 1)))(layer_vars["params"], x)
        assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree.leaves((grads, grad_x)))
        lo, hi = int(layer_vars["grid"]["lo"]), int(layer_vars["grid"]["hi"])
        g_b = np.asarray(grads["B"])
        assert np.all(g_b[:, :lo] == 0) and np.all(g_b[:, hi:] == 0) and np.any(g_b[:, lo:hi] != 0)
        frozen = np.all(np.asarray(grads["base_kernel"]) == 0) and np.all(np.asarray(grads["base_bias"]) == 0)
        assert frozen == (not train_base)
        assert np.any(np.asarray(grads["dyt"]["gamma"]) != 0) and np.any(np.asarray(grad_x) != 0)


def test_local_and_dense_gradients_agree_and_need_no_scatter(layer_vars):
    # jaxlib 0.10.2's XLA:GPU f32 scatter-add is very slow under index contention
    # (openxla/xla#46225), so neither backward pass may contain one.
    x = jax.random.normal(jax.random.PRNGKey(6), (32, Q)) * 2.0
    grads = {}
    for impl in dykan.IMPLS:
        def loss(params, x, impl=impl):
            return jnp.sum(jnp.sin(layer(impl=impl).apply({**layer_vars, "params": params}, x)))

        grad_fn = jax.jit(jax.grad(loss, argnums=(0, 1)))
        assert "scatter" not in grad_fn.lower(layer_vars["params"], x).as_text()
        grads[impl] = grad_fn(layer_vars["params"], x)
    chex.assert_trees_all_close(grads["local"], grads["dense"], atol=2e-5, rtol=1e-5)


def test_window_stops_at_max_basis_with_log_and_finite_outputs(layer_vars, caplog):
    huge = with_gamma(layer_vars, [50.0, 1.0, 1.0])
    update = jit_update
    # no host callback in the update's program (jax's persistent cache skips those): the host warns
    assert "callback" not in update.lower(huge, 0).as_text()
    with caplog.at_level(logging.WARNING, logger="hiker_jax.nn.dykan"):
        saturated = update(huge, 0)
        assert not caplog.text
        assert dykan.warn_newly_saturated(grid_stats(huge), grid_stats(saturated)) == [""]
        assert "<root>: the grid window reached max_basis" in caplog.text and "clamped" in caplog.text
        caplog.clear()
        again = update(saturated, 1)  # already saturated: no second message
        assert dykan.warn_newly_saturated(grid_stats(saturated), grid_stats(again)) == [] and not caplog.text
    grid = again["grid"]
    assert (int(grid["lo"]), int(grid["hi"]), int(grid["saturated"])) == (0, MAX_BASIS, 1)
    assert int(grid_stats(again)["saturated"]) == 1
    x = jnp.array([[1e6, -1e6, 0.0], [-1e30, 1e30, 3.0], [jnp.inf, -jnp.inf, 1e6]])
    for impl in dykan.IMPLS:
        out = jax.jit(layer(impl=impl).apply)(again, x)
        assert np.all(np.isfinite(np.asarray(out)))
        loss = lambda p: jnp.sum(layer(impl=impl).apply({**again, "params": p}, x[:2]))  # noqa: E731
        grads = jax.jit(jax.grad(loss))(again["params"])
        assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree.leaves(grads))


def test_network_update_vmap_and_no_dyt_variant(small_net):
    net, x, single = small_net
    ensemble = jax.tree.map(lambda a: jnp.stack([a] * 3), single)  # three copies, vmapped below
    ensemble = with_gamma(ensemble, jnp.array([[1.0] * 8, [1.3] * 8, [2.0] * 8]), path=("layer_1",))
    updated = jax.jit(jax.vmap(update_grid, in_axes=(0, None)))(ensemble, 7)
    active = np.asarray(updated["grid"]["layer_1"]["hi"] - updated["grid"]["layer_1"]["lo"])
    assert active[0] == 23 and active[0] < active[1] < active[2]
    out = jax.jit(jax.vmap(net.apply, in_axes=(0, None)))(updated, x)
    assert out.shape == (3, 16, 3) and np.all(np.isfinite(np.asarray(out)))
    # Without DyT: no bound to read, the grid keeps grid_range and inputs are clamped.
    plain = DyKAN(hidden=(8,), features_out=3, use_dyt=False, input_norm=True)
    variables = jax.jit(plain.init)(jax.random.PRNGKey(8), x)
    assert "dyt" not in variables["params"]["layer_0"] and "input_norm" in variables["params"]
    same = jax.jit(update_grid)(variables, 100)
    chex.assert_trees_all_equal(same["grid"], variables["grid"])
    assert np.all(np.isfinite(np.asarray(jax.jit(plain.apply)(variables, 1e6 * x))))


def test_bad_configuration_errors():
    with pytest.raises(ValueError, match="max_basis"):
        jax.eval_shape(DyKANLayer(features=2, grid_step=0.01, max_basis=64).init, jax.random.PRNGKey(0), jnp.zeros((1, 2)))
    with pytest.raises(ValueError, match="impl"):
        jax.eval_shape(DyKANLayer(features=2, impl="fast").init, jax.random.PRNGKey(0), jnp.zeros((1, 2)))
    with pytest.raises(ValueError, match="features_out"):
        jax.eval_shape(DyKAN().init, jax.random.PRNGKey(0), jnp.zeros((1, 2)))
    with pytest.raises(ValueError, match="grid"):
        update_grid({"params": {}}, 0)
