"""Scripted experts (envs/lab/experts.py) on C MuJoCo: every manipulation's expert
succeeds, the long-horizon expert solves the full chain, and the expert reads only S."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv, tasks
from envs.lab.experts import ExpertState, scripted_policy
from envs.lab.experts_rollout import make_rollout, mixed_reset

EPISODES_PER_SUBTASK = 2


@pytest.fixture(scope="module")
def skill_results():
  """One batched rollout (one compile) of skill episodes of all seven subtasks at 0.5 cm."""
  envs = [LabEnv(subtasks=(s,), noise_cm=0.5, backend="mujoco") for s in tasks.SUBTASKS]
  which = jnp.arange(7 * EPISODES_PER_SUBTASK, dtype=jnp.int32) % 7
  reset = mixed_reset(envs)
  run = make_rollout(envs[0], scripted_policy(envs[0]), steps=400, reset=lambda k: reset(k, which))
  return jax.device_get(run(jax.random.split(jax.random.PRNGKey(0), 7 * EPISODES_PER_SUBTASK)))


@pytest.mark.parametrize("subtask", tasks.SUBTASKS)
def test_expert_solves_each_manipulation(skill_results, subtask):
  mine = skill_results["subtask"] == subtask
  assert mine.sum() == EPISODES_PER_SUBTASK, skill_results["subtask"]
  assert skill_results["success"][mine].all(), (subtask, skill_results["length"][mine])
  # it finished well before the 80 s cap (800 decisions), return to start included
  assert skill_results["length"][mine].max() < 300


def test_objective_is_met_before_the_return_completes(skill_results):
  """objective: every solved skill episode met its objective; cut the button episodes a few
  decisions before they end and the button is pressed (objective) while the hand is not
  yet back at the start (no success)."""
  assert skill_results["objective"][skill_results["success"]].all()
  env = LabEnv(subtasks=(7,), noise_cm=0.5, backend="mujoco")
  keys = jax.random.split(jax.random.PRNGKey(5), 2)
  full = jax.device_get(make_rollout(env, scripted_policy(env))(keys))
  assert full["success"].all()
  cut = jax.device_get(make_rollout(env, scripted_policy(env), steps=int(full["length"].min()) - 3)(keys))
  assert cut["objective"].all() and not cut["success"].any()


@pytest.mark.parametrize("case", [1, 7])
def test_long_horizon_expert_solves_cases(case):
  env = LabEnv(case=case, noise_cm=0.5, backend="mujoco")
  out = jax.device_get(make_rollout(env, scripted_policy(env))(jax.random.split(jax.random.PRNGKey(case), 2)))
  assert out["success"].all(), out["length"]
  assert (out["length"] < env.max_steps).all()


@pytest.fixture(scope="module")
def chain_env():
  return LabEnv(subtasks=(1, 3, 5, 7), noise_cm=0.5, backend="mujoco")


def test_policy_reads_only_the_observation(chain_env):
  """Scrambling everything but state.obs (physics, episode state, info) changes nothing."""
  policy = scripted_policy(chain_env)
  state = chain_env.reset(jax.random.PRNGKey(3))
  scrambled = state.replace(
      pipeline_state=jax.tree.map(lambda x: jnp.zeros_like(x), state.pipeline_state),
      info={k: jnp.zeros_like(v) for k, v in state.info.items()},
      reward=jnp.float32(5.0), done=jnp.float32(0.0))
  both = jax.jit(lambda s, k: (policy(s, k), policy.step(s, policy.init(s), k)[0]))
  a = both(state, jax.random.PRNGKey(0))
  b = both(scrambled, jax.random.PRNGKey(1))
  np.testing.assert_array_equal(np.asarray(a[0]), np.asarray(b[0]))
  np.testing.assert_array_equal(np.asarray(a[1]), np.asarray(b[1]))


def test_stateless_and_stateful_forms_jit_and_vmap(chain_env):
  policy = scripted_policy(chain_env)
  states = jax.jit(jax.vmap(chain_env.reset))(jax.random.split(jax.random.PRNGKey(4), 8))
  rngs = jax.random.split(jax.random.PRNGKey(0), 8)
  a = jax.jit(jax.vmap(policy))(states, rngs)
  es = jax.jit(jax.vmap(policy.init))(states)
  assert isinstance(es, ExpertState) and es.pointer.shape == (8,)
  # the start pointer is the episode's subtask, read from S alone
  np.testing.assert_array_equal(np.asarray(es.start), np.asarray(states.info["subtask"]))
  b, es2 = jax.jit(jax.vmap(policy.step))(states, es, rngs)
  assert a.shape == b.shape == (8, 4) and np.isfinite(np.asarray(a)).all() and np.isfinite(np.asarray(b)).all()
  assert (np.abs(np.asarray(a)[:, :3]) <= 1.0).all() and (np.abs(np.asarray(b)[:, :3]) <= 1.0).all()
  # at the start the filtered estimate is the measurement itself
  meas = jax.vmap(policy.estimate)(states.obs)
  filt = jax.vmap(policy.filtered)(states.obs, es)
  np.testing.assert_allclose(np.asarray(filt.objects), np.asarray(meas.objects), atol=1e-6)
  np.testing.assert_allclose(np.asarray(es2.grip), np.asarray(meas.grip), atol=1e-6)


def test_stateless_form_solves_chain_episodes(chain_env):
  """policy(state, rng) alone (no memory) in a chain-1 env: episodes of 1, 3, 5, 7."""
  policy = scripted_policy(chain_env)
  reset, step = jax.jit(jax.vmap(chain_env.reset)), jax.jit(jax.vmap(chain_env.step))
  act = jax.jit(jax.vmap(policy))
  n = 6
  state = reset(jax.random.split(jax.random.PRNGKey(11), n))
  subtasks = np.asarray(state.info["subtask"])
  success, done = np.zeros(n, bool), np.zeros(n, bool)
  for _ in range(300):
    state = step(state, act(state, jax.random.split(jax.random.PRNGKey(0), n)))
    success |= ~done & (np.asarray(state.metrics["success"]) > 0)
    done |= np.asarray(state.done) > 0
    if done.all():
      break
  assert success.all(), (subtasks, success)


def test_mjx_backend_gives_the_same_actions():
  """On MJX (reset only: an MJX step compile is ~30 s on CPU) the expert, jitted and
  vmapped, decides as on C MuJoCo from the same start (S agrees within 1e-4)."""
  keys = jax.random.split(jax.random.PRNGKey(9), 4)
  actions = []
  for backend in ("mjx", "mujoco"):
    env = LabEnv(subtasks=tasks.SUBTASKS, noise_cm=0.5, backend=backend)
    policy = scripted_policy(env)
    states = jax.jit(jax.vmap(env.reset))(keys)
    es = jax.vmap(policy.init)(states)
    a, _ = jax.jit(jax.vmap(policy.step))(states, es, keys)
    actions.append(np.asarray(a))
  np.testing.assert_allclose(actions[0], actions[1], atol=2e-3)


def test_expert_succeeds_on_mjx():
  """The stateful expert inside one jitted, vmapped MJX rollout (a button episode, the
  shortest, in one world: one MJX compile, ~30 s on CPU)."""
  env = LabEnv(subtasks=(7,), noise_cm=0.5, backend="mjx")
  out = jax.device_get(make_rollout(env, scripted_policy(env), steps=120)(jax.random.split(jax.random.PRNGKey(2), 1)))
  assert out["success"].all(), out["length"]
