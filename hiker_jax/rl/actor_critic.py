"""The actor and the two critics (extrinsic and intrinsic returns) as one parameter tree.

Networks come from `hiker_jax.nn.registry` (any of its names). Only each network's
"params" collection is trained; its other collections (DyKAN / KAN grid state) are kept
in `net_state` and changed by the network's own `update` after every PPO update.
A "multi_critic" network has one value head per subtask of the chain; the head is chosen
by the subtask each state belongs to (GTHSL-like asymmetric critic).
"""
from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from hiker_jax.nn.mlp import select_head

ROLES = ("actor", "critic_e", "critic_i")


@dataclasses.dataclass(frozen=True)
class ActorCritic:
    """actor/critic_e/critic_i: registry Networks; subtasks: the chain (head order)."""

    actor: Any
    critic_e: Any
    critic_i: Any
    action_size: int
    subtasks: tuple[int, ...]
    multi_head: bool
    init_log_std: float

    def network(self, role: str):
        return getattr(self, role)

    # -- initialisation -----------------------------------------------------------------
    def init(self, rng: jax.Array, observation_size: int) -> tuple[dict, dict]:
        """Returns (params, net_state): params {"actor", "log_std", "critic_e", "critic_i"},
        net_state {role: non-param collections}."""
        dummy = jnp.zeros((1, observation_size), jnp.float32)
        params, net_state = {}, {}
        for role, key in zip(ROLES, jax.random.split(rng, len(ROLES))):
            variables = dict(self.network(role).module.init(key, dummy))
            params[role] = variables.pop("params")
            net_state[role] = variables
        params["log_std"] = jnp.full((self.action_size,), self.init_log_std, jnp.float32)
        return params, net_state

    def _apply(self, role: str, params: dict, net_state: dict, x: jax.Array) -> jax.Array:
        variables = {"params": params[role], **net_state[role]}
        return self.network(role).module.apply(variables, x)

    # -- forward passes (x: normalised observations (N, D)) ---------------------------
    def policy_mean(self, params: dict, net_state: dict, x: jax.Array) -> jax.Array:
        return self._apply("actor", params, net_state, x)  # (N, A)

    def head_index(self, subtask: jax.Array) -> jax.Array:
        """Subtask ids (N,) -> head index in the chain (N,)."""
        table = np.zeros(8, np.int32)
        for i, s in enumerate(self.subtasks):
            table[s] = i
        return jnp.asarray(table)[subtask]

    def values(self, params: dict, net_state: dict, x: jax.Array, subtask: jax.Array):
        """(V_e, V_i), each (N,)."""
        out = []
        for role in ("critic_e", "critic_i"):
            v = self._apply(role, params, net_state, x)
            if self.multi_head:  # (N, heads, 1) -> the head of each state's subtask
                v = select_head(v, self.head_index(subtask))
            out.append(v.reshape(v.shape[0]))
        return out[0], out[1]

    # -- grid state ----------------------------------------------------------------------
    def update_state(self, params: dict, net_state: dict, step: jax.Array, x: jax.Array):
        """Each network's `update` (DyKAN growth / KAN refit / identity) after an optimiser step.

        Returns (params, net_state): a KAN refit rewrites its spline coefficients (params)
        to fit the moved grid, so the returned params must replace the old ones."""
        new_params, new_state = dict(params), {}
        for role in ROLES:
            variables = {"params": params[role], **net_state[role]}
            updated = dict(self.network(role).update(variables, step, x))
            new_params[role] = updated.pop("params")
            new_state[role] = updated
        return new_params, new_state

    def stats(self, params: dict, net_state: dict) -> dict[str, jax.Array]:
        out = {}
        for role in ROLES:
            variables = {"params": params[role], **net_state[role]}
            for key, value in self.network(role).stats(variables).items():
                out[f"{role}/{key}"] = value
        return out


KAN_GRID_UPDATES = 10  # grid refits of a KAN (2)-(4) in a run (pykan's grid_update_num)


def build(config, observation_size: int, action_size: int, total_iterations: int) -> ActorCritic:
    """Networks of the configured types from the registry.

    The `step` the networks' `update` sees counts optimiser steps (num_epochs x
    num_minibatches per training iteration), so KAN refits stop after half of the
    run's total_iterations (paper V-A: grids are updated only during the first half of
    training), KAN_GRID_UPDATES times in that half, at the end of iterations (and as
    many times in a behaviour-cloning start, whose steps count the same way)."""
    from hiker_jax.nn import registry

    def overrides(name: str) -> dict:
        kw = {"hidden": tuple(config.hidden)}
        keys = ("grid_step", "max_basis", "rank", "merge_interval") if name.startswith("dykan") else ("grid_step",)
        if name.startswith(("dykan", "kan")):
            for key in keys:
                if getattr(config, key) is not None:
                    kw[key] = getattr(config, key)
        if name.startswith("kan_qr"):
            updates_per_iteration = config.num_epochs * config.num_minibatches
            kw["update_until"] = total_iterations * updates_per_iteration // 2 + 1  # the half's last step too
            # KAN_GRID_UPDATES refits spread over that first half, each at the end of an
            # iteration (on its rollout's states), as pykan refits grid_update_num = 10 times:
            # refitting after every optimiser step made every KAN (2)-(4) run at 128 worlds
            # diverge in its BC start, and costs a least-squares solve per channel each time.
            every = max(1, (total_iterations // 2) // KAN_GRID_UPDATES)
            kw["update_every"] = every * updates_per_iteration
        if name == "multi_critic":
            kw["num_heads"] = len(config.subtasks)
        return kw

    multi_head = config.critic_network == "multi_critic"
    return ActorCritic(
        actor=registry.build(config.actor_network, action_size, **overrides(config.actor_network)),
        critic_e=registry.build(config.critic_network, 1, **overrides(config.critic_network)),
        critic_i=registry.build(config.critic_network, 1, **overrides(config.critic_network)),
        action_size=action_size,
        subtasks=tuple(config.subtasks),
        multi_head=multi_head,
        init_log_std=config.init_log_std,
    )
