"""MLP, MLP + DyT, multi-head critic, DyT, and the registry: every name builds and trains."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hiker_jax.nn import NAMES, build
from hiker_jax.nn.dyt import DyT, dyt_bounds
from hiker_jax.nn.mlp import MLP, MultiHeadCritic, select_head

IN = 6


def test_dyt_formula_and_bounds():
    x = jax.random.normal(jax.random.PRNGKey(0), (100, 4)) * 5
    variables = DyT().init(jax.random.PRNGKey(1), x)
    assert float(variables["params"]["alpha"]) == 0.5
    params = {"alpha": jnp.float32(0.8), "gamma": jnp.array([1.0, -2.0, 0.5, 1.5]), "beta": jnp.array([0.0, 0.3, -1.0, 0.2])}
    y = DyT().apply({"params": params}, x)
    np.testing.assert_allclose(np.asarray(y), np.asarray(params["gamma"] * jnp.tanh(0.8 * x) + params["beta"]), rtol=1e-6)
    lower, upper = dyt_bounds(params)
    assert float(lower) == pytest.approx(-1.7) and float(upper) == pytest.approx(2.3)
    assert float(y.min()) >= float(lower) and float(y.max()) <= float(upper)


def test_mlp_default_is_romans_3x256_and_dyt_variant():
    variables = jax.eval_shape(MLP(features_out=4).init, jax.random.PRNGKey(0), jnp.zeros((1, IN)))
    kernels = [variables["params"][f"dense_{i}"]["kernel"].shape for i in range(4)]
    assert kernels == [(IN, 256), (256, 256), (256, 256), (256, 4)]
    with_dyt = jax.eval_shape(MLP(hidden=(32, 32), features_out=4, use_dyt=True).init, jax.random.PRNGKey(0), jnp.zeros((1, IN)))
    assert [k for k in with_dyt["params"] if k.startswith("dyt")] == ["dyt_0", "dyt_1", "dyt_2"]
    assert with_dyt["params"]["dyt_0"]["gamma"].shape == (IN,)
    with pytest.raises(ValueError, match="valid: .*silu"):
        jax.eval_shape(MLP(features_out=1, activation="swishy").init, jax.random.PRNGKey(0), jnp.zeros((1, IN)))


def test_multi_head_critic_and_select_head():
    critic = MultiHeadCritic(num_heads=3, hidden=(16,), features_out=2)
    x = jax.random.normal(jax.random.PRNGKey(0), (5, IN))
    values = jax.jit(lambda r, x: critic.apply(critic.init(r, x), x))(jax.random.PRNGKey(1), x)
    assert values.shape == (5, 3, 2)
    np.testing.assert_array_equal(np.asarray(select_head(values, 1)), np.asarray(values[:, 1]))
    heads = jnp.array([0, 2, 1, 1, 0])
    picked = select_head(values, heads)
    np.testing.assert_array_equal(np.asarray(picked), np.asarray(values[jnp.arange(5), heads]))


@pytest.fixture(scope="module")
def batch():
    return jax.random.normal(jax.random.PRNGKey(42), (64, IN)) * 2.0


@pytest.mark.parametrize("name", NAMES)
def test_registry_builds_every_name_under_jit_vmap_grad(name, batch):
    small = {"hidden": ()}  # one layer keeps compile time low; default sizes are tested elsewhere
    if name == "multi_critic":
        small["num_heads"] = 2
    if name in ("kan_qr", "kan_qr_pivot", "kan_qr_trainbase"):
        small["update_until"] = 10
    net = build(name, 3, **small)
    assert net.name == name

    def everything(rng, batch):  # one compile per network keeps the suite fast
        variables = net.module.init(rng, batch)
        out = net.module.apply(variables, batch)
        per_sample = jax.vmap(lambda x: net.module.apply(variables, x))(batch)

        def loss(params):
            return jnp.mean(net.module.apply({**variables, "params": params}, batch) ** 2)

        grads = jax.grad(loss)(variables["params"])
        updated = net.update(variables, jnp.int32(0), batch)
        return variables, out, per_sample, grads, updated, net.stats(updated)

    variables, out, per_sample, grads, updated, stats = jax.jit(everything)(jax.random.PRNGKey(0), batch)
    assert out.shape == ((64, 2, 3) if name == "multi_critic" else (64, 3))
    np.testing.assert_allclose(np.asarray(per_sample), np.asarray(out), atol=1e-5)
    leaves = jax.tree.leaves(grads)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in leaves)
    assert sum(float(jnp.abs(g).sum()) for g in leaves) > 0
    assert jax.tree.structure(updated) == jax.tree.structure(variables)
    assert all(jnp.ndim(v) == 0 and np.isfinite(float(v)) for v in stats.values())
    if name.startswith(("dykan", "kan")):
        assert stats  # grid networks report their grids
        # The residual base is frozen (exactly zero gradient) except in KAN configuration (4).
        base_grad = float(jnp.abs(grads["layer_0"]["base_kernel"]).sum())
        assert (base_grad > 0) == (name == "kan_qr_trainbase")
    else:
        assert stats == {}
    if name.startswith("kan"):  # configurations (2)-(4) refit under jit, (1) never does
        refit = name != "kan_frozen"
        assert int(stats["layer_0/num_updates"]) == int(refit)
        assert 0.0 <= float(stats["layer_0/refit_error"]) <= 1.0 + 1e-5
        if not refit:
            assert jax.tree.all(jax.tree.map(lambda a, b: bool(jnp.all(a == b)), updated, variables))


def test_registry_errors_name_the_problem():
    with pytest.raises(ValueError, match="unknown network 'transformer'.*dykan, dykan_no_dyt"):
        build("transformer", 2)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['grid_stepp'\].*grid_step"):
        build("dykan", 2, grid_stepp=0.05)
    with pytest.raises(ValueError, match="update_until"):
        build("mlp", 2, update_until=5)  # grid options are not MLP options: listed as invalid
    with pytest.raises(ValueError, match="num_heads"):
        build("multi_critic", 1)
    with pytest.raises(ValueError, match="features_out"):
        build("mlp", 0)
    net = build("dykan", 4, hidden=[16, 16, 16], grid_step=0.05, max_basis=64, rank=4, impl="dense")
    assert net.module.hidden == (16, 16, 16) and net.module.grid_step == 0.05 and net.module.impl == "dense"
    assert build("kan_qr", 1, update_until=100).module.train_base is False
    assert build("kan_qr_trainbase", 1).module.train_base is True
    assert build("dykan_no_dyt", 1).module.use_dyt is False
