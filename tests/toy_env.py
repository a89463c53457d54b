"""A pure-JAX Brax env to test the learning code without MuJoCo: a point mass reaches its
subtask's goal (+10, the end) on the lab's interface (info["subtask"], info["truncation"],
metrics["success"], 4 actions: x, y accelerations, two ignored); steps cost 0.1 x distance."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

DT = 0.1


class ToyReachEnv(Env):
    def __init__(self, subtasks=(1, 3), max_steps: int = 30, goal_radius: float = 0.15):
        self.subtasks, self.max_steps, self.goal_radius = tuple(subtasks), max_steps, goal_radius
        angles = jnp.linspace(0.0, 2 * jnp.pi, len(self.subtasks), endpoint=False)
        self.goals = jnp.stack([jnp.cos(angles), jnp.sin(angles)], axis=-1)  # (S, 2)

    observation_size = property(lambda self: 6)
    action_size = property(lambda self: 4)
    backend = property(lambda self: "jax")

    def _obs(self, pos, vel, goal):
        return jnp.concatenate([pos, vel, goal - pos])

    def reset(self, rng: jax.Array) -> State:
        k_task, k_pos = jax.random.split(rng)
        index = jax.random.randint(k_task, (), 0, len(self.subtasks))
        pos = jax.random.uniform(k_pos, (2,), minval=-0.3, maxval=0.3)
        vel = jnp.zeros(2)
        goal = self.goals[index]
        info = {"subtask": jnp.asarray(self.subtasks)[index], "goal": goal, "pos": pos, "vel": vel,
                "steps": jnp.zeros((), jnp.int32), "truncation": jnp.zeros(())}
        return State(pipeline_state=None, obs=self._obs(pos, vel, goal), reward=jnp.zeros(()),
                     done=jnp.zeros(()), metrics={"success": jnp.zeros(())}, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        vel = 0.9 * info["vel"] + DT * 2.0 * jnp.clip(action[:2], -1.0, 1.0)
        pos = info["pos"] + DT * vel
        distance = jnp.linalg.norm(info["goal"] - pos)
        success = (distance < self.goal_radius).astype(jnp.float32)
        steps = info["steps"] + 1
        truncation = ((steps >= self.max_steps) & (success == 0)).astype(jnp.float32)
        reward = -0.1 * distance + 10.0 * success
        done = jnp.maximum(success, truncation)
        info = dict(info, pos=pos, vel=vel, steps=steps, truncation=truncation)
        return state.replace(obs=self._obs(pos, vel, info["goal"]), reward=reward, done=done,
                             metrics={"success": success}, info=info)


def expert_demonstrations(env: ToyReachEnv, num_episodes: int, rng: jax.Array):
    """A PD expert's rollouts: (obs, actions, subtask, episode_start)."""
    obs, actions, subtask, start = [], [], [], []
    for key in jax.random.split(rng, num_episodes):
        state = env.reset(key)
        for t in range(env.max_steps):
            o = np.asarray(state.obs)
            a = np.concatenate([np.clip(2.0 * o[4:6] - 1.0 * o[2:4], -1, 1), [0.0, 0.0]])
            obs.append(o), actions.append(a), subtask.append(int(state.info["subtask"])), start.append(t == 0)
            state = env.step(state, jnp.asarray(a, jnp.float32))
            if float(state.done):
                break
    return (np.asarray(obs, np.float32), np.asarray(actions, np.float32),
            np.asarray(subtask, np.int32), np.asarray(start, bool))


def small_config(name: str = "skill1", **overrides):
    """The named config sized for ToyReachEnv on a CPU (4 worlds x 8 steps)."""
    from hiker_jax import configs

    fields = dict(num_envs=4, unroll_length=8, num_minibatches=2, num_epochs=2, total_env_steps=4 * 8 * 4,
                  log_every_iterations=1, checkpoint_every_iterations=2, backend="mujoco", bc_steps=64)
    return configs.with_overrides(configs.get(name), {**fields, **overrides})


@functools.lru_cache(maxsize=2)
def toy_setup(seed: int = 0):
    """(env, Demonstrations) of the chain (1, 3, 5, 7)."""
    from hiker_jax.rl.bc import Demonstrations

    env = ToyReachEnv(subtasks=(1, 3, 5, 7))
    return env, Demonstrations(*expert_demonstrations(env, 12, jax.random.PRNGKey(seed)))
