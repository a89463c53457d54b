"""PPO losses, the Gaussian policy, behaviour-cloning schedule and the observation
normaliser against values worked out by hand (or by scipy / numpy)."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hiker_jax.rl import bc, normalize, ppo


def test_gaussian_log_prob_and_entropy_match_scipy():
    mean = jnp.array([[0.0, 1.0], [0.5, -0.5]])
    log_std = jnp.array([0.0, -1.0])
    x = jnp.array([[1.0, 1.2], [0.0, 0.0]])
    std = np.exp(np.asarray(log_std))
    expected = stats.norm.logpdf(np.asarray(x), np.asarray(mean), std).sum(-1)
    np.testing.assert_allclose(ppo.gaussian_log_prob(mean, log_std, x), expected, rtol=1e-6)
    # hand value: N(1; 0, 1) in one dim = -0.5 - 0.5 log(2 pi)
    assert float(ppo.gaussian_log_prob(jnp.zeros(1), jnp.zeros(1), jnp.ones(1))) == pytest.approx(
        -0.5 - 0.5 * math.log(2 * math.pi), rel=1e-6
    )
    assert float(ppo.gaussian_entropy(log_std)) == pytest.approx(stats.norm(0, std).entropy().sum(), rel=1e-6)


def test_clipped_surrogate_by_hand():
    # ratios 1.5, 0.5, 1.1 with advantages 1, -1, 2 and eps 0.2:
    # min(1.5, 1.2) = 1.2;  min(-0.5, -0.8) = -0.8;  min(2.2, 2.2) = 2.2  -> loss = -(2.6 / 3)
    ratio = jnp.array([1.5, 0.5, 1.1])
    old = jnp.array([-1.0, -2.0, 0.3])
    adv = jnp.array([1.0, -1.0, 2.0])
    loss, aux = ppo.clipped_surrogate_loss(old + jnp.log(ratio), old, adv, 0.2)
    assert float(loss) == pytest.approx(-2.6 / 3, rel=1e-6)
    assert float(aux["clip_fraction"]) == pytest.approx(2 / 3)
    kl = np.mean([r - 1 - math.log(r) for r in (1.5, 0.5, 1.1)])
    assert float(aux["approx_kl"]) == pytest.approx(kl, rel=1e-5)
    # Clipped samples get no gradient; the unclipped one gets -ratio * A / N.
    grad = jax.grad(lambda lp: ppo.clipped_surrogate_loss(lp, old, adv, 0.2)[0])(old + jnp.log(ratio))
    np.testing.assert_allclose(grad, [0.0, 0.0, -1.1 * 2.0 / 3], rtol=1e-5, atol=1e-7)


def test_value_loss_with_and_without_clipping():
    values, old, targets = jnp.array([1.0, 2.0]), jnp.array([0.5, 2.5]), jnp.array([2.0, 2.0])
    # unclipped: 0.5 * mean([1, 0]) = 0.25
    assert float(ppo.value_loss(values, old, targets, None)) == pytest.approx(0.25)
    # clipped estimates 0.7, 2.3 -> squared errors 1.69, 0.09; max with [1, 0]; 0.5 * mean = 0.445
    assert float(ppo.value_loss(values, old, targets, 0.2)) == pytest.approx(0.445, rel=1e-6)


def test_normalize_advantages():
    z = ppo.normalize_advantages(jnp.array([1.0, 2.0, 3.0, 6.0]))
    assert float(jnp.mean(z)) == pytest.approx(0.0, abs=1e-6)
    assert float(jnp.std(z)) == pytest.approx(1.0, rel=1e-5)


def test_bc_decay_schedule():
    assert float(bc.bc_decay(jnp.array(0), 800_000)) == pytest.approx(1.0)
    assert float(bc.bc_decay(jnp.array(400_000), 800_000)) == pytest.approx(0.5)
    assert float(bc.bc_decay(jnp.array(900_000), 800_000)) == 0.0
    assert float(bc.bc_decay(jnp.array(5), 0)) == 0.0
    for steps, weight in ((400_000, 0.5), (780_000, 0.05), (9_000_000, 0.05)):  # bc_floor
        assert float(bc.bc_decay(jnp.array(steps), 800_000, 0.05)) == pytest.approx(weight)
    assert float(bc.bc_loss(jnp.array([[1.0, 0.0]]), jnp.array([[0.0, 0.0]]))) == pytest.approx(0.5)


def test_running_stats_equal_numpy_over_all_batches():
    rng = np.random.default_rng(0)
    a, b = rng.normal(3.0, 2.0, (50, 3)), rng.normal(-1.0, 0.5, (7, 3))
    s = normalize.update(normalize.update(normalize.init(3), jnp.asarray(a)), jnp.asarray(b))
    both = np.concatenate([a, b])
    np.testing.assert_allclose(s.mean, both.mean(0), rtol=1e-5)
    np.testing.assert_allclose(normalize.variance(s), both.var(0), rtol=1e-4)
    z = normalize.normalize(s, jnp.asarray(both))
    np.testing.assert_allclose(np.asarray(z).mean(0), 0.0, atol=1e-4)
    # before any data the normaliser is the identity; outliers are clipped to +-5
    assert np.allclose(normalize.normalize(normalize.init(3), jnp.ones(3)), 1.0)
    assert float(jnp.max(normalize.normalize(s, jnp.full((3,), 1e6)))) == normalize.NORMALIZED_CLIP
