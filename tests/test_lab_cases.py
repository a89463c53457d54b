"""LabEnv(cases=...): a case drawn per episode, reset_to with a forced case and noise level
as data (one program for every case / level), bit-identical to the constant forms."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv, OBS_LAYOUT
from envs.lab import noise as lab_noise

ACTIONS = [jnp.array([0.4, -0.3, 0.2, 1.0]), jnp.array([-0.2, 0.5, -0.1, -1.0])]


def _assert_same(a, b, steps=0, env_a=None, env_b=None, exact=True):
  """Two states equal (obs, positions, info), and after `steps` equal (jitted) steps: bit
  for bit, or (exact=False: a traced case) up to float32 rounding of the start scene.
  Compare jitted with jitted: eager and jitted float32 may differ in the last bit. A
  traced case is compared at reset only: resting contacts amplify last-bit differences."""
  same = np.testing.assert_array_equal if exact else (
      lambda x, y, **kw: np.testing.assert_allclose(x, y, rtol=0, atol=1e-6, **kw))
  for t in range(steps + 1):
    if t:
      a = jax.jit(env_a.step)(a, ACTIONS[t % 2])
      b = jax.jit(env_b.step)(b, ACTIONS[t % 2])
    same(np.asarray(a.obs), np.asarray(b.obs))
    same(np.asarray(a.pipeline_state.physics.view.qpos), np.asarray(b.pipeline_state.physics.view.qpos))
    if exact:
      np.testing.assert_array_equal(np.asarray(a.pipeline_state.physics.raw), np.asarray(b.pipeline_state.physics.raw))
    for k in ("subtask", "noise_cm", "noise_scale") + (("case",) if "case" in b.info else ()):
      np.testing.assert_array_equal(np.asarray(a.info[k]), np.asarray(b.info[k]), err_msg=k)
    same(np.asarray(a.reward), np.asarray(b.reward))


@pytest.fixture(scope="module")
def mixed():
  return LabEnv(cases=(2, 5, 6), noise_cm=0.5, backend="mujoco")


def test_cases_draws_every_listed_case_and_only_those(mixed):
  keys = jax.random.split(jax.random.PRNGKey(0), 48)
  state = jax.jit(jax.vmap(mixed.reset))(keys)
  case = np.asarray(state.info["case"])
  assert state.info["case"].dtype == jnp.int32 and case.shape == (48,)
  counts = {c: int((case == c).sum()) for c in (2, 5, 6)}
  assert set(case.tolist()) == {2, 5, 6} and min(counts.values()) >= 8, counts
  # the long-horizon pointer starts at the drawn case's first manipulation (or past it)
  assert np.all(np.asarray(state.info["subtask"]) >= 8 - case)
  assert mixed.case is None and mixed.cases == (2, 5, 6) and mixed.long_horizon
  assert mixed.max_steps == 2400


def test_drawn_case_is_the_start_scene_of_that_case(mixed):
  """reset of LabEnv(cases=...) that drew case c is LabEnv(case=c)'s reset of the same key."""
  reset = jax.jit(mixed.reset)
  singles = {c: LabEnv(case=c, noise_cm=0.5, backend="mujoco") for c in (2, 5, 6)}
  seen = set()
  for seed in range(12):
    key = jax.random.PRNGKey(100 + seed)
    state = reset(key)
    c = int(state.info["case"])
    if c in seen:
      continue
    seen.add(c)
    single = singles[c]
    _assert_same(state, jax.jit(single.reset)(key), exact=False)
  assert seen == {2, 5, 6}


def test_reset_to_forces_any_case_as_data(mixed):
  """One compiled reset_to serves every case 1..7 (also ones not in `cases`)."""
  reset_to = jax.jit(lambda k, c: mixed.reset_to(k, case=c))
  key = jax.random.PRNGKey(7)
  for c in range(1, 8):
    single = LabEnv(case=c, noise_cm=0.5, backend="mujoco")
    state = reset_to(key, jnp.int32(c))
    assert int(state.info["case"]) == c
    _assert_same(state, jax.jit(single.reset)(key), exact=False)
  assert reset_to._cache_size() == 1
  # a case given as a Python int is LabEnv(case=c)'s reset bit for bit
  single = LabEnv(case=1, noise_cm=0.5, backend="mujoco")
  _assert_same(jax.jit(lambda k: mixed.reset_to(k, case=1))(key), jax.jit(single.reset)(key), steps=2,
               env_a=mixed, env_b=single)
  assert int(jax.jit(LabEnv(case=4, backend="mujoco").reset)(key).info["case"]) == 4


@pytest.mark.parametrize("kwargs, match", [
    (dict(case=3, cases=(1, 2)), "not both"),
    (dict(cases=()), "cases is empty"),
    (dict(cases=(0, 3)), r"cases \[0\] invalid; case must be one of"),
    (dict(cases=(1, 8)), r"cases \[8\] invalid"),
    (dict(cases=(1, 2), subtasks=(3,)), "not both"),
])
def test_bad_cases_arguments_raise_clear_errors(kwargs, match):
  with pytest.raises(ValueError, match=match):
    LabEnv(backend="mujoco", **kwargs)


def test_bad_reset_to_arguments_raise_clear_errors(mixed):
  key = jax.random.PRNGKey(0)
  with pytest.raises(ValueError, match="needs a long-horizon LabEnv"):
    LabEnv(subtasks=(1,), backend="mujoco").reset_to(key, case=1)
  with pytest.raises(ValueError, match="case must be one of"):
    mixed.reset_to(key, case=8)
  with pytest.raises(ValueError, match="noise_cm must be a finite number >= 0"):
    mixed.reset_to(key, noise_cm=-1.0)
  with pytest.raises(ValueError, match="noise_cm must be a finite number >= 0"):
    lab_noise.level(float("nan"))


def test_noise_level_as_data_matches_the_constant_noise_env():
  """A table of levels picked by a traced index: one program, bit-identical observations
  (reset and steps) to LabEnv(noise_cm=n) for the same key; level 0 is noise-free."""
  levels = (0.0, 0.3, 0.5, 2.0)
  table = lab_noise.levels(levels)
  env = LabEnv(subtasks=(1, 4), noise_cm=0.5, backend="mujoco")
  reset_to = jax.jit(lambda k, i: env.reset_to(k, noise_cm=lab_noise.pick(table, i)))
  step = jax.jit(env.step)
  key = jax.random.PRNGKey(11)
  obs = {}
  for i, n in enumerate(levels):
    const = LabEnv(subtasks=(1, 4), noise_cm=n, backend="mujoco")
    state = reset_to(key, jnp.int32(i))
    assert float(state.info["noise_cm"]) == np.float32(n)
    _assert_same(state, jax.jit(const.reset)(key), steps=2, env_a=env, env_b=const)
    s = step(step(state, ACTIONS[1]), ACTIONS[0])
    assert float(s.info["noise_cm"]) == np.float32(n)  # kept by step
    obs[n] = np.asarray(state.obs)
  assert reset_to._cache_size() == 1
  # noise 0 as data: exactly the true positions; other levels move object positions only
  assert np.abs(obs[2.0] - obs[0.0]).max() > 1e-3
  for name in ("grip_vel", "grip_closed", "grip_opening", "finger_force", "home", "button_activated"):
    np.testing.assert_array_equal(obs[0.0][OBS_LAYOUT[name]], obs[2.0][OBS_LAYOUT[name]])
  # a plain number and a traced float level (converted on the device, within a float32
  # rounding) work too
  np.testing.assert_array_equal(np.asarray(jax.jit(lambda k: env.reset_to(k, noise_cm=2.0))(key).obs), obs[2.0])
  traced = jax.jit(lambda k, n: env.reset_to(k, noise_cm=n))(key, jnp.float32(2.0))
  np.testing.assert_allclose(np.asarray(traced.obs), obs[2.0], rtol=1e-6, atol=1e-7)


def test_case_and_noise_together_in_one_program():
  env = LabEnv(cases=(1, 7), noise_cm=0.5, backend="mujoco")
  table = lab_noise.levels((0.5, 1.5))
  fn = jax.jit(jax.vmap(lambda k, c, i: env.reset_to(k, case=c, noise_cm=lab_noise.pick(table, i))))
  keys = jax.random.split(jax.random.PRNGKey(3), 4)
  c = jnp.array([3, 1, 7, 5], jnp.int32)
  i = jnp.array([0, 1, 1, 0], jnp.int32)
  state = fn(keys, c, i)
  np.testing.assert_array_equal(np.asarray(state.info["case"]), [3, 1, 7, 5])
  np.testing.assert_array_equal(np.asarray(state.info["noise_cm"]), np.float32([0.5, 1.5, 1.5, 0.5]))
  for w in (1, 2):
    single = LabEnv(case=int(c[w]), noise_cm=(0.5, 1.5)[int(i[w])], backend="mujoco")
    np.testing.assert_allclose(np.asarray(state.obs[w]), np.asarray(jax.jit(single.reset)(keys[w]).obs), rtol=0, atol=1e-6)
