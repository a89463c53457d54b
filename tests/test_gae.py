"""GAE against values worked out by hand (gamma = 0.9, lambda = 0.8, so gamma*lambda = 0.72)."""
import jax.numpy as jnp
import numpy as np
import pytest

from hiker_jax.rl.gae import compute_gae

REWARDS = jnp.array([[1.0], [2.0], [3.0]])  # (T=3, B=1)
VALUES = jnp.array([[0.5], [1.0], [1.5]])
BOOTSTRAP = jnp.array([2.0])
NONE = jnp.zeros((3, 1))


def _gae(terminations=NONE, truncations=NONE, gamma=0.9, lam=0.8):
    adv, target = compute_gae(REWARDS, VALUES, BOOTSTRAP, terminations, truncations, gamma, lam)
    return np.asarray(adv[:, 0]), np.asarray(target[:, 0])


def test_no_episode_end():
    # delta_2 = 3 + 0.9*2.0 - 1.5 = 3.3; delta_1 = 2 + 0.9*1.5 - 1 = 2.35; delta_0 = 1 + 0.9 - 0.5 = 1.4
    # A_2 = 3.3; A_1 = 2.35 + 0.72*3.3 = 4.726; A_0 = 1.4 + 0.72*4.726 = 4.80272
    adv, target = _gae()
    np.testing.assert_allclose(adv, [4.80272, 4.726, 3.3], rtol=1e-6)
    np.testing.assert_allclose(target, [5.30272, 5.726, 4.8], rtol=1e-6)


def test_termination_cuts_bootstrap_and_recursion():
    # terminal at t=1: delta_1 = 2 - 1 = 1, A_1 = 1; A_0 = 1.4 + 0.72*1 = 2.12; A_2 unchanged.
    adv, _ = _gae(terminations=jnp.array([[0.0], [1.0], [0.0]]))
    np.testing.assert_allclose(adv, [2.12, 1.0, 3.3], rtol=1e-6)


def test_truncation_masks_the_cut_transition():
    # truncated at t=1: its successor is unknown, so A_1 = 0 (target = V); A_0 = 1.4 + 0.72*0.
    adv, target = _gae(truncations=jnp.array([[0.0], [1.0], [0.0]]))
    np.testing.assert_allclose(adv, [1.4, 0.0, 3.3], rtol=1e-6)
    assert target[1] == pytest.approx(1.0)


def test_lambda_one_gives_discounted_return_minus_value():
    adv, target = _gae(gamma=0.5, lam=1.0)
    # returns: G_2 = 3 + 0.5*2 = 4; G_1 = 2 + 0.5*4 = 4; G_0 = 1 + 0.5*4 = 3
    np.testing.assert_allclose(target, [3.0, 4.0, 4.0], rtol=1e-6)
    np.testing.assert_allclose(adv, [2.5, 3.0, 2.5], rtol=1e-6)


def test_columns_are_independent_worlds():
    rewards = jnp.concatenate([REWARDS, 2 * REWARDS], axis=1)
    values = jnp.concatenate([VALUES, VALUES], axis=1)
    adv, _ = compute_gae(rewards, values, jnp.array([2.0, 2.0]), jnp.zeros((3, 2)), jnp.zeros((3, 2)), 0.9, 0.8)
    alone, _ = compute_gae(2 * REWARDS, VALUES, BOOTSTRAP, NONE, NONE, 0.9, 0.8)
    np.testing.assert_allclose(adv[:, 0], [4.80272, 4.726, 3.3], rtol=1e-6)
    np.testing.assert_allclose(adv[:, 1], alone[:, 0], rtol=1e-6)
