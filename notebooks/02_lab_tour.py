# %% [markdown]
# # The chemistry lab: seven manipulations, state S, a scripted expert
#
# `envs.lab.LabEnv` is the lab of ROMAN / HIKER built from MuJoCo primitives. The same
# task code runs on MJX (GPU, `backend="mjx"`) and on C MuJoCo (`backend="mujoco"`, used
# here: fast on a CPU). This notebook renders the start scene of every manipulation,
# then runs the scripted expert (which sees only the noisy state S) through one skill
# episode and plots what it saw.

# %%
import os
os.environ.setdefault("MUJOCO_GL", "egl")
import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from envs.lab import LabEnv, render
from envs.lab.experts import scripted_policy

NAMES = {1: "Pull", 2: "Pick & Drop", 3: "Rotate Open", 4: "Pick & Place",
         5: "Pick & Insert", 6: "Push", 7: "Button"}

# %% [markdown]
# ## Start scene of each manipulation
# A skill episode of manipulation l starts with the manipulations before it already
# done (built directly, not played).

# %%
fig, axes = plt.subplots(2, 4, figsize=(14, 6))
for ax in axes.flat:
    ax.axis("off")
for l, ax in zip(range(1, 8), axes.flat):
    env = LabEnv(subtasks=(l,), noise_cm=0.5, backend="mujoco")
    state = jax.jit(env.reset)(jax.random.PRNGKey(l))
    ax.imshow(render(env, state, width=320, height=240)[0])
    ax.set_title(f"{l}: {NAMES[l]}")
plt.tight_layout()
plt.show()

# %% [markdown]
# ## State S
# One vector for the skills and the planner: gripper velocity and state, finger forces,
# every target's position relative to the gripper in a spherical form without angle
# wrap-around, and the flags positions cannot express.

# %%
env = LabEnv(subtasks=(1,), noise_cm=0.5, backend="mujoco")
print("observation size:", env.observation_size, " action size:", env.action_size)
for name, sl in env.obs_layout.items():
    print(f"  {name:18s} {sl}")

# %% [markdown]
# ## The scripted expert on Pull (manipulation 1)

# %%
policy = scripted_policy(env)
reset, step, act = jax.jit(env.reset), jax.jit(env.step), jax.jit(policy.step)
state = reset(jax.random.PRNGKey(0))
expert_state = policy.init(state)
rng = jax.random.PRNGKey(1)
states, rewards = [state], []
for t in range(env.max_steps):
    rng, key = jax.random.split(rng)
    action, expert_state = act(state, expert_state, key)
    state = step(state, action)
    states.append(state)
    rewards.append(float(state.reward))
    if bool(state.done):
        break
print(f"done after {t + 1} decisions ({(t + 1) * env.control_dt:.1f} s), success = {float(state.metrics['success'])}")

# %%
fig, ax = plt.subplots(1, 2, figsize=(12, 3))
ax[0].plot(np.cumsum(rewards[:-1]))
ax[0].set(xlabel="decision", ylabel="shaped reward (cumulative, without the bonus)")
ax[1].imshow(render(env, states[-1], width=400, height=300)[0])
ax[1].axis("off")
ax[1].set_title("last frame")
plt.show()
