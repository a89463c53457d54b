"""GAIL (Ho & Ermon 2016) on states only, as ROMAN / HIKER configure ML-Agents' GAIL.

The discriminator D(s) = sigmoid(f(s)) estimates the probability that the state s came
from the demonstrations. It is trained with binary cross-entropy (expert -> 1, policy
-> 0) plus, optionally, ML-Agents' gradient penalty (weight * (||dD/ds|| - 1)^2 on states
interpolated between expert and policy batches). The intrinsic reward is ML-Agents' form
r_i = -log(1 - D(s)), which for a logit f(s) is exactly softplus(f(s)): it grows as the
policy's states look more like the expert's and needs no epsilon.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class Discriminator(nn.Module):
    """States (N, D) -> logits (N,). ML-Agents' encoder: `num_layers` dense layers of
    `encoding_size` units with swish activations, then one linear output."""

    hidden: Sequence[int] = (128, 128)

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        x = obs
        for width in self.hidden:
            x = nn.swish(nn.Dense(width)(x))
        return nn.Dense(1)(x)[..., 0]


def gail_reward(logits: jax.Array) -> jax.Array:
    """r_i = -log(1 - sigmoid(logits)) = softplus(logits)."""
    return jax.nn.softplus(logits)


def discriminator_loss(
    params,
    discriminator: Discriminator,
    expert_obs: jax.Array,
    policy_obs: jax.Array,
    rng: jax.Array,
    gradient_penalty: float,
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """BCE(expert -> 1, policy -> 0) + gradient_penalty * E[(||grad_s D(s_mix)|| - 1)^2].

    expert_obs, policy_obs: (N, D), already normalised like the policy's inputs.
    """
    expert_logits = discriminator.apply(params, expert_obs)
    policy_logits = discriminator.apply(params, policy_obs)
    # -log D(expert) - log(1 - D(policy)), both through log-sigmoid for stability.
    bce = -jnp.mean(jax.nn.log_sigmoid(expert_logits)) - jnp.mean(
        jax.nn.log_sigmoid(-policy_logits)
    )
    loss = bce
    aux = {
        "disc_bce": bce,
        "disc_expert_accuracy": jnp.mean((expert_logits > 0).astype(jnp.float32)),
        "disc_policy_accuracy": jnp.mean((policy_logits < 0).astype(jnp.float32)),
    }
    if gradient_penalty > 0.0:
        mix = jax.random.uniform(rng, (expert_obs.shape[0], 1), expert_obs.dtype)
        interpolated = mix * expert_obs + (1.0 - mix) * policy_obs

        def probability(s):
            return jax.nn.sigmoid(discriminator.apply(params, s[None])[0])

        grads = jax.vmap(jax.grad(probability))(interpolated)
        grad_norm = jnp.sqrt(jnp.sum(jnp.square(grads), axis=-1) + 1e-12)
        penalty = jnp.mean(jnp.square(grad_norm - 1.0))
        loss = loss + gradient_penalty * penalty
        aux["disc_gradient_penalty"] = penalty
    return loss, aux
