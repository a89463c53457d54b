"""Data parallelism through jax.sharding: worlds and rollout batch split along a "data"
mesh axis, everything else (parameters, optimiser, normaliser, discriminator) replicated.

The iteration is written for the global batch; jit with these shardings lets XLA split
the rollout and the minibatch work across devices, and the gradient of a global-batch
mean is then the average of the per-device gradients. Random numbers come from
partitionable threefry, so the result does not depend on the device count (up to float
rounding). For several hosts call `initialize_distributed()` first: jax.devices() then
spans all hosts and the same code runs on every process.
"""
from __future__ import annotations

import functools
from typing import Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

DATA_AXIS = "data"


def initialize_distributed() -> None:
    """jax.distributed.initialize() from the cluster environment (SLURM, TPU, ...)."""
    jax.distributed.initialize()


def make_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    devices = list(jax.devices() if devices is None else devices)
    return Mesh(np.asarray(devices), (DATA_AXIS,))


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P())


def batch_sharded(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P(DATA_AXIS))


def train_state_shardings(abstract_state, mesh: Mesh, num_envs: int):
    """Shardings for a TrainState: leaves of env_state and episode_return whose leading
    axis is the world axis are split; all other leaves are replicated."""
    rep, split = replicated(mesh), batch_sharded(mesh)

    def per_world(leaf):
        shape = getattr(leaf, "shape", ())
        return split if len(shape) >= 1 and shape[0] == num_envs else rep

    env_sh = jax.tree.map(per_world, abstract_state.env_state)
    rest = jax.tree.map(lambda _: rep, abstract_state)
    return rest.replace(env_state=env_sh, episode_return=split)


@functools.lru_cache(maxsize=4)
def _shardings(trainer, mesh: Mesh):
    """(TrainState shardings, replicated sharding) of a trainer on a mesh."""
    abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
    return train_state_shardings(abstract, mesh, trainer.num_envs), replicated(mesh)


@functools.lru_cache(maxsize=4)
def compile_trainer(trainer, mesh: Mesh):
    """(init, iteration, state_shardings): jitted with the mesh's shardings.

    init(rng) -> TrainState built directly in its sharded layout (works across hosts);
    iteration(state, demos) -> (state, metrics), donating the old state.
    Cached per (trainer, mesh), so training the same set-up again (a notebook, a resume
    in the same process) reuses the compiled program.
    """
    state_sh, rep = _shardings(trainer, mesh)
    init = jax.jit(trainer.init, in_shardings=rep, out_shardings=state_sh)
    iteration = jax.jit(
        trainer.iteration,
        in_shardings=(state_sh, rep),
        out_shardings=(state_sh, rep),
        donate_argnums=(0,),
    )
    return init, iteration, state_sh


@functools.lru_cache(maxsize=4)
def compile_pretrain(trainer, mesh: Mesh):
    """pretrain(state, demos) -> (state, {"bc_pretrain_loss": (steps,)}), jitted like the iteration."""
    state_sh, rep = _shardings(trainer, mesh)
    return jax.jit(trainer.pretrain, in_shardings=(state_sh, rep), out_shardings=(state_sh, rep),
                   donate_argnums=(0,))


def put_replicated(tree, mesh: Mesh):
    """Host arrays (the same on every process) -> arrays replicated over the mesh."""
    sharding = replicated(mesh)
    if jax.process_count() == 1:
        return jax.device_put(tree, sharding)
    return jax.tree.map(
        lambda x: jax.make_array_from_process_local_data(sharding, np.asarray(x), np.shape(x)), tree
    )
