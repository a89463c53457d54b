# %% [markdown]
# # The shipped skills: training curves, success, one episode
#
# `hiker_jax/checkpoints/hiker/skill1` and `skill2` are HIKER's two DyKAN skill models as
# trained on one H100 for 7.2 minutes each (`bash bench/gpu_skills.sh 7.2`; the README's
# "Trained skills" section has the exact commands). They are below the 90 % target; this
# notebook shows where they stand. Everything below runs on a CPU (C MuJoCo backend).

# %%
import csv
import os
os.environ.setdefault("MUJOCO_GL", "egl")
import jax
import matplotlib.pyplot as plt
import numpy as np

from envs.lab import LabEnv, render
from hiker_jax import policy_io, skill_eval

NAMES = {1: "Pull", 2: "Pick & Drop", 3: "Rotate Open", 4: "Pick & Place",
         5: "Pick & Insert", 6: "Push", 7: "Button"}
SKILLS = {1: "hiker_jax/checkpoints/hiker/skill1", 2: "hiker_jax/checkpoints/hiker/skill2"}
RESULTS = "results/h100-2026-12-12"

# %% [markdown]
# ## Training curves
# Success of the stochastic training policy over the episodes that ended in the last
# 800 decisions of every world (`success_window/` in `metrics.csv`). The first points
# are the behaviour-cloning start's short successful episodes; the curves still rise
# when the 7.2 minutes run out.

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 3.5), sharey=True)
for ax, k in zip(axes, SKILLS):
    with open(f"{RESULTS}/skill{k}/metrics.csv") as f:
        rows = list(csv.DictReader(f))
    for key in [c for c in rows[0] if c.startswith("success_window/") and not c.endswith("mean")]:
        pts = [(float(r["env_steps"]), float(r[key])) for r in rows if r[key] not in ("", None)]
        ax.plot(*zip(*pts), label=key.split("/")[1])
    ax.set(title=f"skill {k}", xlabel="environment steps", ylim=(-0.02, 1.02))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
axes[0].set_ylabel("success rate (window)")
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Deterministic success
# The policy mean, as the planner uses it; 20 episodes per manipulation here (the
# README's table has 100: `python -m hiker_jax.skill_eval --policy ... --episodes 100`).

# %%
success = {}
for k, path in SKILLS.items():
    policy = policy_io.load_policy(path)
    cells = skill_eval.evaluate_skill(policy, policy.config.subtasks, noise_cm=0.5, episodes=20,
                                      backend="mujoco")
    success.update({s: cells[s]["success"] for s in policy.config.subtasks})
    print(f"skill {k}:", {NAMES[s]: f"{100 * cells[s]['success']:.0f} %" for s in policy.config.subtasks})

fig, ax = plt.subplots(figsize=(8, 3))
ax.bar([NAMES[s] for s in range(1, 8)], [100 * success[s] for s in range(1, 8)],
       color=["C0" if s % 2 else "C1" for s in range(1, 8)])
ax.axhline(90, color="k", ls="--", lw=1, label="target 90 %")
ax.set(ylabel="success %", ylim=(0, 100), title="deterministic success at 0.5 cm (blue: skill 1, orange: skill 2)")
ax.legend()
plt.xticks(rotation=20)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## One episode of skill 1 on Pull

# %%
policy = policy_io.load_policy(SKILLS[1])
env = LabEnv(subtasks=(1,), noise_cm=0.5, backend="mujoco")
reset, step = jax.jit(env.reset), jax.jit(env.step)
act = jax.jit(lambda obs: jax.numpy.clip(policy.mean(obs), -1.0, 1.0))
state = reset(jax.random.PRNGKey(3))
states = [state]
for t in range(env.max_steps):
    state = step(state, act(state.obs))
    states.append(state)
    if bool(state.done):
        break
print(f"done after {t + 1} decisions ({(t + 1) * env.control_dt:.1f} s), success = {float(state.metrics['success'])}")

picks = np.linspace(0, len(states) - 1, 4).astype(int)
fig, axes = plt.subplots(1, 4, figsize=(16, 3.2))
for ax, i in zip(axes, picks):
    ax.imshow(render(env, states[i], width=320, height=240)[0])
    ax.set_title(f"decision {i}")
    ax.axis("off")
plt.tight_layout()
plt.show()
