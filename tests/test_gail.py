"""The GAIL discriminator separates expert from random states on a toy case, and its
reward is ML-Agents' -log(1 - D(s))."""
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from hiker_jax.rl import gail


def test_reward_is_minus_log_one_minus_d():
    logits = jnp.array([-3.0, 0.0, 2.0, 30.0])
    d = jax.nn.sigmoid(logits)
    np.testing.assert_allclose(gail.gail_reward(logits)[:3], -jnp.log1p(-d[:3]), rtol=1e-5)
    assert np.isfinite(float(gail.gail_reward(logits)[3]))  # no log(0) when D saturates


# The 1-centred gradient penalty (ML-Agents' weight 10) keeps |dD/ds| near 1 between the
# two sets, so D cannot saturate: policy states near the expert cluster stay above 0.5.
@pytest.mark.parametrize("gradient_penalty, min_policy_accuracy", [(0.0, 0.9), (10.0, 0.75)])
def test_discriminator_separates_expert_from_random_states(gradient_penalty, min_policy_accuracy):
    rng = np.random.default_rng(0)
    # Expert states cluster around one corner; a random policy's states spread around the
    # start (the clusters are sqrt(5) ~ 2.2 apart, so even a gradient-penalised D separates).
    expert = rng.normal(1.0, 0.15, (2048, 5)).astype(np.float32)
    policy = rng.normal(0.0, 0.5, (2048, 5)).astype(np.float32)
    disc = gail.Discriminator(hidden=(128, 128))
    params = disc.init(jax.random.PRNGKey(0), jnp.zeros((1, 5)))
    opt = optax.adam(1e-3)
    opt_state = opt.init(params)

    @jax.jit
    def step(params, opt_state, key):
        k1, k2, k3 = jax.random.split(key, 3)
        e = jnp.asarray(expert)[jax.random.randint(k1, (256,), 0, 2048)]
        p = jnp.asarray(policy)[jax.random.randint(k2, (256,), 0, 2048)]
        grads, aux = jax.grad(gail.discriminator_loss, has_aux=True)(params, disc, e, p, k3, gradient_penalty)
        updates, opt_state = opt.update(grads, opt_state)
        return optax.apply_updates(params, updates), opt_state, aux

    for key in jax.random.split(jax.random.PRNGKey(1), 300):
        params, opt_state, aux = step(params, opt_state, key)
    # Fresh samples of both distributions.
    expert_test = jnp.asarray(rng.normal(1.0, 0.15, (500, 5)), jnp.float32)
    policy_test = jnp.asarray(rng.normal(0.0, 0.5, (500, 5)), jnp.float32)
    d_expert = jax.nn.sigmoid(disc.apply(params, expert_test))
    d_policy = jax.nn.sigmoid(disc.apply(params, policy_test))
    assert float(jnp.mean(d_expert > 0.5)) > 0.95
    assert float(jnp.mean(d_policy < 0.5)) > min_policy_accuracy
    assert float(jnp.mean(d_expert) - jnp.mean(d_policy)) > 0.5
    r_expert = gail.gail_reward(disc.apply(params, expert_test))
    r_policy = gail.gail_reward(disc.apply(params, policy_test))
    assert float(jnp.mean(r_expert)) > 3 * float(jnp.mean(r_policy))
