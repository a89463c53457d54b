# %% [markdown]
# # The chemistry lab: scenes, stepping, state S, noise, the expert
#
# `envs.lab.LabEnv` is the lab of ROMAN / HIKER built from MuJoCo primitives. The same
# task code runs on MJX (`backend="mjx"`, GPU) and on C MuJoCo (`backend="mujoco"`, used
# here: fast on a CPU). Below: the start scenes of the seven manipulations and of the
# seven cases, stepping, the state S and its noise, and the scripted expert.
#
# Figures go to `HIKER_FIGURES` (default `docs/figures`); `HIKER_NB_SMALL=1` (tests)
# shortens the episodes and samples.

# %%
import os

if os.path.basename(os.getcwd()) == "notebooks" and os.path.isdir("../hiker_jax"):
    os.chdir("..")  # Jupyter starts in notebooks/; paths are from the root
SMALL = os.environ.get("HIKER_NB_SMALL") == "1"
FIGURES = os.environ.get("HIKER_FIGURES", "docs/figures")
FRAME = (240, 180) if not SMALL else (160, 120)  # frame width, height (pixels)
NOISE_SAMPLES = 40 if SMALL else 400  # noisy observations of a state per level
EXPERT_CASE = 7  # the case the expert plays
EXPERT_DECISIONS = 40 if SMALL else None  # None: to the end of the episode
SEED = 0

# %%
import jax
import jax.numpy as jnp
import numpy as np

from envs.lab import OBS_LAYOUT, SUBTASKS, LabEnv, render
from envs.lab.cases import CASES, case_needs
from envs.lab.experts import scripted_policy
from hiker_jax import analysis, plots
from hiker_jax.evaluation import NOISE_LEVELS

NAMES = plots.MANIPULATIONS
key = jax.random.PRNGKey(SEED)

# %% [markdown]
# ## Start scenes of the seven manipulations
# A skill episode of manipulation l starts with the manipulations before it already done
# (built, not played): one compiled reset of a batch over all seven, the first world of
# each manipulation shown.

# %%
env = LabEnv(subtasks=SUBTASKS, noise_cm=0.5, backend="mujoco")
pool_keys = jax.random.split(key, 16 * len(SUBTASKS))
pool = jax.jit(jax.vmap(env.reset))(pool_keys)
drawn = np.asarray(pool.info["subtask"])
first = {l: int(np.flatnonzero(drawn == l)[0]) for l in SUBTASKS}
frames = render(env, np.asarray(pool.pipeline_state.physics.view.qpos)[[first[l] for l in SUBTASKS]],
                width=FRAME[0], height=FRAME[1])
fig = plots.plot_frames(frames, [f"skill episode {l}: {NAMES[l]}" for l in SUBTASKS], cols=4)
plots.show(fig, f"{FIGURES}/lab_subtask_starts.png", colors=48)  # 48 colours: look the same, a quarter smaller

# %% [markdown]
# ## Start scenes of the seven evaluation cases
# Case c needs the last c manipulations (1: Button alone; 7: all). The
# case is data of the reset (`reset_to(key, case=c)`), so one program builds them all.

# %%
lh_env = LabEnv(cases=CASES, noise_cm=0.5, backend="mujoco")
case_starts = jax.jit(jax.vmap(lambda k, c: lh_env.reset_to(k, case=c)))(
    jax.random.split(jax.random.fold_in(key, 1), len(CASES)), jnp.asarray(CASES, jnp.int32))
frames = render(lh_env, np.asarray(case_starts.pipeline_state.physics.view.qpos), width=FRAME[0], height=FRAME[1])
fig = plots.plot_frames(frames, [f"case {c}: manipulations {case_needs(c)[0]}-{case_needs(c)[-1]}" for c in CASES],
                        cols=4)
plots.show(fig, f"{FIGURES}/lab_case_starts.png", colors=48)

# %% [markdown]
# ## Stepping the lab
# An action is three accelerations of the hand in [-1, 1] and a gripper command; one
# `step` is one decision (`control_dt`). Here, from the Pull scene above, open-loop:
# accelerate along +x, brake, close the gripper; traces from S and the step's reward.

# %%
step = jax.jit(env.step)
plan = ([jnp.array([1.0, 0.0, 0.0, 1.0])] * 5 + [jnp.array([-1.0, 0.0, 0.0, 1.0])] * 5
        + [jnp.array([0.0, 0.0, 0.0, -1.0])] * 10)
state = jax.tree.map(lambda a: a[first[1]], pool)
obs, rewards = [np.asarray(state.obs)], []
for action in plan:
    state = step(state, action)
    obs.append(np.asarray(state.obs))
    rewards.append(float(state.reward))
obs = np.stack(obs)
fig = plots.plot_rollout_trace(np.arange(len(obs)), {
    "hand velocity from S (m/s; x, y, z)": obs[:, OBS_LAYOUT["grip_vel"]],
    "gripper opening from S (0 closed, 1 open)": obs[:, OBS_LAYOUT["grip_opening"]],
    "reward of the step": np.r_[np.nan, rewards],
})
plots.show(fig, f"{FIGURES}/lab_step_traces.png")
print(f"{len(plan)} decisions = {len(plan) * env.control_dt:.1f} s of simulated time; "
      f"one decision = {env.timing.substeps} physics steps of {env.timing.physics_dt} s")

# %% [markdown]
# ## State S and what the noise does to it
# S is one vector for the skills and the planner: hand velocity and gripper state, finger
# forces, every target's position relative to the hand as (distance, unit direction) --
# no angle, so no wrap-around -- and the button flag that positions cannot express. There
# is no subtask id in S.
#
# Object and goal positions get noise before S is formed: per axis and observation,
# Gaussian with sigma n/3 clipped to +-n (n in cm). The level is data of the reset: one
# program steps the Pick & Insert start with many noise keys at every evaluation level,
# and at 0 for the truth.

# %%
zero = jnp.zeros(env.action_size)
scene_key = pool_keys[first[5]]


def next_obs(noise_cm, noise_key):
    s = env.reset_to(scene_key, noise_cm=noise_cm)
    s = s.replace(info={**s.info, "rng": noise_key})
    return env.step(s, zero).obs


sample = jax.jit(jax.vmap(next_obs))
levels = (0.0,) + tuple(NOISE_LEVELS)
keys = jax.random.split(jax.random.fold_in(key, 2), NOISE_SAMPLES)
observed = {n: np.asarray(sample(jnp.full(NOISE_SAMPLES, n, jnp.float32), keys)) for n in levels}
clean = observed[0.0][0]
print("observation size:", env.observation_size, " action size:", env.action_size)
for name, sl in OBS_LAYOUT.items():
    print(f"  {name:18s} S[{sl.start}:{sl.stop}]")
fig = plots.plot_state(clean, OBS_LAYOUT, title="S one decision into Pick & Insert, no noise")
plots.show(fig, f"{FIGURES}/lab_state.png")

# %% [markdown]
# The vial's position recovered from S (distance x direction) minus its noise-free value:

# %%
vial = OBS_LAYOUT["vial"]
truth = analysis.spherical_to_relative(clean, vial)
offsets = {n: 100.0 * (analysis.spherical_to_relative(o, vial) - truth) for n, o in observed.items() if n > 0}
for n, d in offsets.items():
    print(f"noise {n} cm: largest error per axis {np.abs(d).max():.2f} cm, std {d.std():.2f} cm (n/3 = {n / 3:.2f})")
fig = plots.plot_position_noise(offsets, "vial")
plots.show(fig, f"{FIGURES}/lab_noise.png")

# %% [markdown]
# ## The scripted expert plays a long-horizon case
# `envs.lab.experts` acts on the noisy S only. It plays case `EXPERT_CASE` to the end (or
# `EXPERT_DECISIONS` decisions); frames: the start and each decision where the progress
# pointer `info["subtask"]` moved past a manipulation.

# %%
expert = scripted_policy(lh_env)
step, act = jax.jit(lh_env.step), jax.jit(expert.step)
state = jax.tree.map(lambda a: a[CASES.index(EXPERT_CASE)], case_starts)
memory = expert.init(state)
qpos, pointer = [np.asarray(state.pipeline_state.physics.view.qpos)], [int(state.info["subtask"])]
for t in range(EXPERT_DECISIONS or lh_env.max_steps):
    action, memory = act(state, memory, None)
    state = step(state, action)
    qpos.append(np.asarray(state.pipeline_state.physics.view.qpos))
    pointer.append(int(state.info["subtask"]))
    if bool(state.done):
        break
pointer = np.array(pointer)
success = bool(state.metrics["success"])
print(f"case {EXPERT_CASE}: {len(pointer) - 1} decisions ({(len(pointer) - 1) * lh_env.control_dt:.1f} s), "
      f"success = {success}")
moves = [0] + [i for i in range(1, len(pointer)) if pointer[i] != pointer[i - 1]]
if moves[-1] != len(pointer) - 1:
    moves.append(len(pointer) - 1)
titles = []
for i in moves:
    if i == 0:
        titles.append(f"start (next: {pointer[0]} {NAMES.get(pointer[0], 'return')})")
    elif i == len(pointer) - 1 and pointer[i] == pointer[i - 1]:
        titles.append(f"decision {i}: end" + (", success" if success else ""))
    else:
        titles.append(f"decision {i}: {pointer[i - 1]} {NAMES.get(pointer[i - 1], '')} done")
frames = render(lh_env, np.stack([qpos[i] for i in moves]), width=FRAME[0], height=FRAME[1])
fig = plots.plot_frames(frames, titles, cols=5)
plots.show(fig, f"{FIGURES}/lab_expert_episode.png", colors=48)
