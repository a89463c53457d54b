"""Behaviour cloning on demonstrations during the early part of training.

As in ML-Agents (ROMAN's trainer), behaviour cloning is its own Adam optimiser on the
actor, with learning rate strength x the PPO learning rate decayed linearly to zero over
`steps` environment steps; it takes one step after every PPO minibatch step (inside the
same jitted iteration). Because it has its own Adam, its step size does not depend on how
large the BC loss is next to the PPO loss. The loss is the mean squared error between the
policy's mean action on a demonstration state and the demonstrated action (clipped to the
action range); ML-Agents scores a sampled action instead, which also shrinks the std.
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax


@dataclasses.dataclass(frozen=True)
class Demonstrations:
    """Expert data as flat arrays over all demonstration steps.

    obs: (N, obs_dim) float32; actions: (N, action_dim) float32; subtask: (N,) int32
    (1..7); episode_start: (N,) bool (first step of each demonstrated episode).
    """

    obs: np.ndarray
    actions: np.ndarray
    subtask: np.ndarray
    episode_start: np.ndarray

    def __post_init__(self):
        n = self.obs.shape[0]
        if self.obs.ndim != 2 or self.actions.ndim != 2:
            raise ValueError(
                f"demonstrations: obs must be (N, obs_dim) and actions (N, action_dim); "
                f"got {self.obs.shape} and {self.actions.shape}"
            )
        for name in ("actions", "subtask", "episode_start"):
            if getattr(self, name).shape[0] != n:
                raise ValueError(
                    f"demonstrations: {name} has {getattr(self, name).shape[0]} rows, obs has {n}"
                )
        if n == 0:
            raise ValueError("demonstrations: no steps")

    @property
    def num_steps(self) -> int:
        return int(self.obs.shape[0])

    def check_compatible(self, observation_size: int, action_size: int, subtasks) -> None:
        if self.obs.shape[1] != observation_size or self.actions.shape[1] != action_size:
            raise ValueError(
                f"demonstrations have obs_dim={self.obs.shape[1]}, action_dim="
                f"{self.actions.shape[1]}; the environment has {observation_size}, {action_size}"
            )
        present = sorted(set(np.unique(self.subtask).tolist()))
        missing = sorted(set(subtasks) - set(present))
        if missing:
            raise ValueError(
                f"demonstrations cover subtasks {present}, the chain needs {sorted(subtasks)} "
                f"(missing {missing})"
            )

    def as_jax(self) -> dict[str, jax.Array]:
        return {
            "obs": jnp.asarray(self.obs, jnp.float32),
            "actions": jnp.asarray(self.actions, jnp.float32),
        }


def bc_decay(env_steps: jax.Array, steps: int, floor: float = 0.0) -> jax.Array:
    """max(floor, 1 - env_steps / steps): ML-Agents' linear learning-rate decay (floor 0),
    held at `floor` once it gets there (floor if steps <= 0)."""
    if steps <= 0:
        return jnp.full((), floor, jnp.float32)
    return jnp.clip(1.0 - env_steps.astype(jnp.float32) / float(steps), floor, 1.0)


def bc_optimizer(learning_rate: float, strength: float) -> optax.GradientTransformation:
    """Adam at strength x learning_rate; scale its updates by `bc_decay` for the schedule."""
    return optax.adam(strength * learning_rate)


def bc_loss(predicted_mean: jax.Array, demo_actions: jax.Array) -> jax.Array:
    """Mean squared error over steps and action dimensions. Both (N, A)."""
    return jnp.mean(jnp.square(predicted_mean - demo_actions))
