"""Data parallelism through jax.sharding: worlds and rollout batch split along a "data"
mesh axis, all else replicated. XLA splits the global-batch iteration over the devices;
partitionable threefry keeps results independent of the device count (up to float
rounding). Several hosts: call `initialize_distributed()` first, then run it on each.
"""
from __future__ import annotations

import functools
from typing import Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

DATA_AXIS = "data"


def initialize_distributed() -> None:
    """From the cluster environment (SLURM, TPU, ...)."""
    jax.distributed.initialize()


def make_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    devices = list(jax.devices() if devices is None else devices)
    return Mesh(np.asarray(devices), (DATA_AXIS,))


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P())


def train_state_shardings(abstract_state, mesh: Mesh, num_envs: int, world_axis: int = 0):
    """Shardings for a TrainState: env_state and episode_return leaves split on their world
    axis `world_axis` (1 under a leading seed axis), all else replicated."""
    rep = replicated(mesh)
    split = NamedSharding(mesh, P(*([None] * world_axis), DATA_AXIS))

    def per_world(leaf):
        shape = getattr(leaf, "shape", ())
        return split if len(shape) > world_axis and shape[world_axis] == num_envs else rep

    env_sh = jax.tree.map(per_world, abstract_state.env_state)
    rest = jax.tree.map(lambda _: rep, abstract_state)
    return rest.replace(env_state=env_sh, episode_return=split)


@functools.lru_cache(maxsize=4)
def _shardings(trainer, mesh: Mesh):
    abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
    return train_state_shardings(abstract, mesh, trainer.num_envs), replicated(mesh)


@functools.lru_cache(maxsize=4)
def compile_trainer(trainer, mesh: Mesh):
    """(init, iteration, state_shardings) jitted with the mesh's shardings: init(rng) builds
    the TrainState in its sharded layout (across hosts too); iteration(state, demos) ->
    (state, metrics) donates the old state. Cached per (trainer, mesh): training the same
    set-up again in one process (a notebook, a resume) reuses the compiled program."""
    state_sh, rep = _shardings(trainer, mesh)
    init = jax.jit(trainer.init, in_shardings=rep, out_shardings=state_sh)
    return init, _step(trainer.iteration, state_sh, rep), state_sh


def _step(fn, state_sh, rep):
    """fn(state, demos) -> (state, out) jitted, donating the state."""
    return jax.jit(fn, in_shardings=(state_sh, rep), out_shardings=(state_sh, rep), donate_argnums=(0,))


@functools.lru_cache(maxsize=4)
def compile_pretrain(trainer, mesh: Mesh):
    """pretrain(state, demos) -> (state, {"bc_pretrain_loss": (steps,)}), jitted like the iteration."""
    return _step(trainer.pretrain, *_shardings(trainer, mesh))


@functools.lru_cache(maxsize=4)
def compile_seeds(trainer, mesh: Mesh, num_seeds: int):
    """(init(keys (S, 2)), pretrain, iteration, state_shardings) of num_seeds runs in one
    program: each TrainState leaf and metric gains a leading seed axis S; demos are shared."""
    keys = jax.ShapeDtypeStruct((num_seeds, 2), np.uint32)
    abstract = jax.eval_shape(jax.vmap(trainer.init), keys)
    state_sh, rep = train_state_shardings(abstract, mesh, trainer.num_envs, world_axis=1), replicated(mesh)
    init = jax.jit(jax.vmap(trainer.init), in_shardings=rep, out_shardings=state_sh)
    pretrain, iteration = (_step(jax.vmap(f, (0, None)), state_sh, rep) for f in (trainer.pretrain, trainer.iteration))
    return init, pretrain, iteration, state_sh


def put_replicated(tree, mesh: Mesh):
    """Host arrays (the same on every process) replicated over the mesh."""
    sharding = replicated(mesh)
    if jax.process_count() == 1:
        return jax.device_put(tree, sharding)
    return jax.tree.map(
        lambda x: jax.make_array_from_process_local_data(sharding, np.asarray(x), np.shape(x)), tree
    )
