"""LabEnv on C MuJoCo (fast on CPU): API, errors, start states, caps, noise."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.wrappers import training as brax_training

from envs.lab import OBS_LAYOUT, OBS_SIZE, TARGETS, LabEnv
from envs.lab import cases, tasks
from envs.lab.config import LabTiming
from envs.lab.noise import position_noise


@pytest.fixture(scope="module")
def all_env():
  return LabEnv(subtasks=(1, 2, 3, 4, 5, 6, 7), noise_cm=0.0, backend="mujoco")


@pytest.mark.parametrize("kwargs, match", [
    (dict(subtasks=(0,)), "valid subtasks are 1..7"),
    (dict(subtasks=(8,)), "valid subtasks are 1..7"),
    (dict(subtasks=()), "empty"),
    (dict(subtasks=(1, 1)), "duplicates"),
    (dict(noise_cm=-0.5), "noise_cm"),
    (dict(backend="bullet"), "valid backends: mjx, mujoco"),
    (dict(case=0), "case must be one of"),
    (dict(case=8), "case must be one of"),
    (dict(case=3, subtasks=(2,)), "not both"),
])
def test_bad_arguments_raise_clear_errors(kwargs, match):
  kwargs.setdefault("backend", "mujoco")
  with pytest.raises(ValueError, match=match):
    LabEnv(**kwargs)


def test_wrong_action_shape_raises(all_env):
  state = all_env.reset(jax.random.PRNGKey(0))
  with pytest.raises(ValueError, match=r"shape \(4,\)"):
    all_env.step(state, jnp.zeros(3))


def test_sizes_and_layout(all_env):
  assert all_env.action_size == 4
  assert all_env.observation_size == OBS_SIZE == 3 + 1 + 1 + 2 + 4 * len(TARGETS) + 1
  covered = np.zeros(OBS_SIZE, int)
  for sl in OBS_LAYOUT.values():
    covered[sl] += 1
  assert (covered == 1).all()
  assert all_env.max_steps == 800 and LabEnv(case=1, backend="mujoco").max_steps == 2400


@pytest.mark.parametrize("subtask", tasks.SUBTASKS)
def test_start_state_has_earlier_subtasks_done_and_not_its_own(subtask):
  env = LabEnv(subtasks=(subtask,), noise_cm=0.0, backend="mujoco")
  reset = jax.jit(env.reset)
  for seed in range(3):
    state = reset(jax.random.PRNGKey(seed))
    assert int(state.info["subtask"]) == subtask
    p = env.predicates(state)
    act = state.pipeline_state.episode.activated
    done = np.asarray(tasks.chain_done(p, act))
    objective = np.asarray(tasks.objectives(p, act))
    assert done[: subtask - 1].all(), (subtask, done)
    assert not objective[subtask - 1], (subtask, objective)
    # the start state is at rest: a few steps of zero action change nothing much
    s = state
    for _ in range(3):
      s = env.step(s, jnp.zeros(4))
    dq = np.abs(np.asarray(s.pipeline_state.physics.view.qpos - state.pipeline_state.physics.view.qpos))
    assert dq.max() < 0.01, dq.max()


@pytest.mark.parametrize("case", cases.CASES)
def test_case_start_points_at_first_needed_manipulation(case):
  """Case c needs manipulations 8-c..7, and none of them is done in its start scene: the
  progress pointer is exactly 8-c in every one of 16 drawn scenes."""
  env = LabEnv(case=case, noise_cm=0.0, backend="mujoco")
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(case), 16))
  np.testing.assert_array_equal(np.asarray(state.info["subtask"]), 8 - case)
  assert not np.asarray(state.metrics["success"]).any()


def test_jit_vmap_and_brax_wrappers(all_env):
  env = brax_training.wrap(all_env, episode_length=5, action_repeat=1)
  keys = jax.random.split(jax.random.PRNGKey(1), 6)
  state = jax.jit(env.reset)(keys)
  assert state.obs.shape == (6, OBS_SIZE)
  step = jax.jit(env.step)
  subtasks = set(np.asarray(state.info["subtask"]).tolist())
  assert len(subtasks) > 1  # drawn per episode
  for _ in range(6):
    state = step(state, jnp.zeros((6, 4)))
  assert np.isfinite(np.asarray(state.obs)).all()


def test_time_cap_sets_done_and_truncation():
  env = LabEnv(subtasks=(7,), backend="mujoco", timing=LabTiming(skill_episode_s=0.3))
  state = env.reset(jax.random.PRNGKey(0))
  step = jax.jit(env.step)
  for i in range(3):
    state = step(state, jnp.zeros(4))
    assert float(state.done) == (1.0 if i == 2 else 0.0)
  assert float(state.info["truncation"]) == 1.0
  # plain AutoReset restores the start scene, episode state included
  wrapped = brax_training.AutoResetWrapper(env)
  s = wrapped.reset(jax.random.PRNGKey(0))
  wstep = jax.jit(wrapped.step)
  for _ in range(4):
    s = wstep(s, jnp.zeros(4))
  assert int(s.pipeline_state.episode.steps) == 1


def test_step_is_pure(all_env):
  state = all_env.reset(jax.random.PRNGKey(3))
  a = jnp.array([0.3, -0.2, 0.1, -1.0])
  s1 = jax.jit(all_env.step)(state, a)
  s2 = jax.jit(all_env.step)(state, a)
  np.testing.assert_array_equal(np.asarray(s1.obs), np.asarray(s2.obs))
  np.testing.assert_array_equal(np.asarray(s1.pipeline_state.physics.raw), np.asarray(s2.pipeline_state.physics.raw))


def test_gripper_command_latches(all_env):
  state = all_env.reset(jax.random.PRNGKey(0))
  step = jax.jit(all_env.step)
  sl = OBS_LAYOUT["grip_closed"]
  for cmd, expect in ((-0.95, 1.0), (0.0, 1.0), (0.5, 1.0), (0.95, 0.0), (-0.5, 0.0)):
    state = step(state, jnp.array([0.0, 0.0, 0.0, cmd]))
    assert float(state.obs[sl][0]) == expect, (cmd, expect)


def test_noise_statistics_match_the_model():
  n_cm = 1.5
  x = np.asarray(position_noise(jax.random.PRNGKey(0), (200_000, 3), n_cm))
  n = n_cm / 100
  assert np.abs(x).max() <= n + 1e-7
  assert abs(x.mean()) < 2e-4
  # N(0, (n/3)^2) clipped (not truncated) at 3 sigma: exact std from the normal's moments
  from scipy import stats
  inner = stats.norm.expect(lambda z: z * z, lb=-3, ub=3)
  clipped_std = np.sqrt(inner + 2 * 9 * stats.norm.sf(3)) * n / 3
  assert x.std() == pytest.approx(clipped_std, rel=0.01)
  assert np.mean(np.abs(x) >= n - 1e-7) == pytest.approx(0.0027, abs=0.0006)
  assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 0.01


def test_noise_only_on_object_positions():
  env0 = LabEnv(subtasks=(1,), noise_cm=0.0, backend="mujoco")
  env2 = LabEnv(subtasks=(1,), noise_cm=2.0, backend="mujoco")
  key = jax.random.PRNGKey(5)
  o0, o2 = np.asarray(env0.reset(key).obs), np.asarray(env2.reset(key).obs)
  for name in ("grip_vel", "grip_closed", "grip_opening", "finger_force", "home", "button_activated"):
    np.testing.assert_allclose(o0[OBS_LAYOUT[name]], o2[OBS_LAYOUT[name]], atol=1e-6)
  assert np.abs(o0[OBS_LAYOUT["vial"]] - o2[OBS_LAYOUT["vial"]]).max() > 1e-4
