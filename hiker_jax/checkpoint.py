"""Orbax checkpoints of the whole training state.

A checkpoint holds everything needed to continue bit-for-bit: parameters, grid state,
optimiser state, observation normaliser, discriminator and its optimiser, the batched
environment state, the step counters and the rng. Orbax writes each step into a
temporary directory and renames it when complete, so a crash never leaves a half-written
checkpoint that `latest_step` would pick. Layout: RUN/checkpoints/<iteration>/.
"""
from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp

# Orbax refuses zero-size arrays (MJX's Data has some, e.g. `act` in a scene without
# actuator state); they are stored as one-element placeholders and rebuilt on restore.
_PLACEHOLDER = (1,)


def _pack(state):
    return jax.tree.map(lambda a: jnp.zeros(_PLACEHOLDER, a.dtype) if a.size == 0 else a, state)


def _pack_abstract(abstract_state):
    def one(s):
        if s.size != 0:
            return s
        sharding = getattr(s, "sharding", None)
        if isinstance(sharding, jax.sharding.NamedSharding):
            sharding = jax.sharding.NamedSharding(sharding.mesh, jax.sharding.PartitionSpec())
        return jax.ShapeDtypeStruct(_PLACEHOLDER, s.dtype, sharding=sharding)

    return jax.tree.map(one, abstract_state)


def _unpack(restored, abstract_state):
    def one(r, s):
        if s.size != 0:
            return r
        sharding = getattr(s, "sharding", None)
        zeros = jnp.zeros(s.shape, s.dtype)
        return jax.device_put(zeros, sharding) if sharding is not None else zeros

    return jax.tree.map(one, restored, abstract_state)


class Checkpointer:
    def __init__(self, run_dir: str, keep: int = 3):
        self.directory = os.path.abspath(os.path.join(run_dir, "checkpoints"))
        self.manager = ocp.CheckpointManager(
            self.directory,
            options=ocp.CheckpointManagerOptions(max_to_keep=keep, create=True),
        )

    def save(self, iteration: int, state) -> None:
        self.manager.save(int(iteration), args=ocp.args.StandardSave(_pack(state)), force=True)
        self.manager.wait_until_finished()

    def latest_step(self) -> int | None:
        return self.manager.latest_step()

    def restore(self, abstract_state, step: int | None = None):
        """abstract_state: pytree of jax.ShapeDtypeStruct with shardings (the layout to
        restore into), e.g. from `abstract_like`."""
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no checkpoint under {self.directory}")
        restored = self.manager.restore(step, args=ocp.args.StandardRestore(_pack_abstract(abstract_state)))
        return _unpack(restored, abstract_state)

    def close(self) -> None:
        self.manager.close()


def abstract_like(abstract_state, shardings):
    """ShapeDtypeStructs of `abstract_state` carrying `shardings` (same tree)."""
    return jax.tree.map(
        lambda leaf, sh: jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, sharding=sh),
        abstract_state,
        shardings,
    )
