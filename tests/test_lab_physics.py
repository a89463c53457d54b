"""Physics of the lab: stability under random and maximal actions (C MuJoCo), grasps held
by friction alone (C MuJoCo), and MJX / C MuJoCo parity (the suite's one MJX compile)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv


@pytest.fixture(scope="module")
def cenv():
  return LabEnv(subtasks=(1, 2, 3, 4, 5, 6, 7), noise_cm=0.5, backend="mujoco")


def test_random_actions_stay_finite_and_physical(cenv):
  """64 worlds x 60 env steps (76,800 physics steps) of random actions, half of them at
  full acceleration: finite observations, no object below its support, no explosion."""
  n, steps = 64, 60
  reset = jax.jit(jax.vmap(cenv.reset))
  step = jax.jit(jax.vmap(cenv.step))
  state = reset(jax.random.split(jax.random.PRNGKey(0), n))
  key = jax.random.PRNGKey(1)
  s = cenv.scene
  for t in range(steps):
    key, k1, k2 = jax.random.split(key, 3)
    a = jax.random.uniform(k1, (n, 4), minval=-1, maxval=1)
    a = jnp.where(jax.random.bernoulli(k2, 0.5, (n, 1)), jnp.sign(a), a)  # bang-bang half the time
    state = step(state, a)
    obs = np.asarray(state.obs)
    assert np.isfinite(obs).all()
    q = np.asarray(state.pipeline_state.physics.view.qpos)
    v = np.asarray(state.pipeline_state.physics.view.qvel)
    assert np.abs(v).max() < 20.0, np.abs(v).max()  # m/s or rad/s: no explosion
    for adr, half in ((s.q_vial, s.vial_half), (s.q_cover, s.cover_half_z), (s.q_rack, s.rack_base_half_z)):
      assert (q[:, adr + 2] > half - 0.01).all(), (t, adr, q[:, adr + 2].min())  # above the table
    assert (q[:, s.q_drawer] > -0.005).all() and (q[:, s.q_drawer] < 0.305).all()
    assert (q[:, s.q_door] > -0.02).all() and (q[:, s.q_door] < 2.12).all()
    assert (q[:, s.q_button] > -0.021).all() and (q[:, s.q_button] < 0.001).all()
    state = jax.tree.map(lambda x: x, state)
  # MJX keeps only the 16 deepest contacts per condim group (lab.xml, max_contact_points):
  # check on C MuJoCo, which keeps all, that no state here needs more
  import mujoco
  m = s.model
  d = mujoco.MjData(m)
  raw = np.ascontiguousarray(np.asarray(state.pipeline_state.physics.raw)).view(np.float64)
  cap = int(m.numeric("max_contact_points").data[0])
  for world in raw:
    mujoco.mj_setState(m, d, world, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    dims = [int(c.dim) for c in d.contact[: d.ncon]]
    for dim in set(dims):
      assert dims.count(dim) <= cap, (dim, dims.count(dim))
  # the rack, which these random hands do not reach, rests on one of its supports (the
  # cabinet's floor or top, by the scene's draw): within 1 cm, in every world
  rack_z = q[:, s.q_rack + 2]
  assert ((np.abs(rack_z - (s.cabinet_floor_top + s.rack_base_half_z)) < 0.01)
          | (np.abs(rack_z - (s.cabinet_top + s.rack_base_half_z)) < 0.01)).all(), rack_z


def _servo(env, state, target, grip, n):
  step = jax.jit(env.step)
  for _ in range(n):
    f = env.facts(state)
    a = np.clip(8.0 * (np.asarray(target) - np.asarray(f.grip)) - 0.3 * np.asarray(f.grip_vel), -1, 1)
    state = step(state, jnp.array([*a, grip]))
  return state


@pytest.mark.parametrize("subtask, obj, dz", [(5, "vial", 0.04), (2, "cover", 0.0), (4, "rack_handle", 0.0)])
def test_grasp_holds_by_friction(subtask, obj, dz):
  """Close on the object with true positions, lift 25 cm, carry 28 cm sideways: it stays
  in the hand (no weld: the only link is the finger contacts)."""
  env = LabEnv(subtasks=(subtask,), noise_cm=0.0, backend="mujoco")
  state = env.reset(jax.random.PRNGKey(0))
  pos = lambda s: np.asarray(getattr(env.facts(s), obj))
  o = pos(state)
  state = _servo(env, state, o + [0, 0, 0.10], 1.0, 40)
  state = _servo(env, state, o + [0, 0, dz], 1.0, 30)
  state = _servo(env, state, o + [0, 0, dz], -1.0, 10)
  rel0 = pos(state) - np.asarray(env.facts(state).grip)
  state = _servo(env, state, o + [0, 0, 0.25], -1.0, 40)
  assert pos(state)[2] > o[2] + 0.18
  state = _servo(env, state, o + [0.2, -0.2, 0.25], -1.0, 40)
  rel = pos(state) - np.asarray(env.facts(state).grip)
  assert np.abs(rel - rel0).max() < 0.025, rel - rel0  # slip below 2.5 cm over 8 s
  assert np.asarray(env.facts(state).finger_force).min() > 0.5


@pytest.fixture(scope="module")
def mjx_env():
  return LabEnv(subtasks=(1, 2, 3, 4, 5, 6, 7), noise_cm=0.5, backend="mjx")


def test_mjx_and_mujoco_agree(mjx_env, cenv):
  """Same start, same actions (3 env steps = 60 physics steps, the hand moving and the
  gripper closing): MJX (float32) and C MuJoCo (float64) positions agree within 1 mm."""
  key = jax.random.PRNGKey(7)
  sm = jax.jit(mjx_env.reset)(key)
  sc = jax.jit(cenv.reset)(key)
  np.testing.assert_allclose(np.asarray(sm.obs), np.asarray(sc.obs), atol=1e-4)
  step_m, step_c = jax.jit(mjx_env.step), jax.jit(cenv.step)
  for a in ([1.0, -0.5, -1.0, 1.0], [0.2, 0.8, 0.0, -1.0], [-1.0, 0.0, 0.5, 0.0]):
    sm, sc = step_m(sm, jnp.array(a)), step_c(sc, jnp.array(a))
    qm = np.asarray(sm.pipeline_state.physics.view.qpos)
    qc = np.asarray(sc.pipeline_state.physics.view.qpos)
    np.testing.assert_allclose(qm, qc, atol=1e-3)
    np.testing.assert_allclose(np.asarray(sm.obs), np.asarray(sc.obs), atol=5e-3)
    assert float(sm.reward) == pytest.approx(float(sc.reward), abs=1e-4)


def test_mjx_physics_traces_its_products_in_true_float32(monkeypatch):
  """Every matrix product of an MJX env step's physics is traced at HIGHEST (on GPUs JAX's
  default is TF32), except the few MJX itself pins (at HIGH); "default" (e.g. from
  $HIKER_MJX_MATMUL_PRECISION) leaves ours unset; an unknown precision is an error naming
  the valid ones."""
  import re

  from envs.lab.physics import MjxPhysics

  scene = LabEnv(subtasks=(6,), backend="mujoco").scene
  ctrl = jnp.zeros(scene.model.nu)

  def precisions(physics):  # each dot_general's precision parameter ("" where unset)
    # Abstract start state: tracing needs only shapes, and an eager MJX init costs ~18 s.
    state = jax.eval_shape(physics.init, jnp.asarray(scene.model.qpos0, jnp.float32))
    eqns = str(jax.make_jaxpr(physics.step)(state, ctrl))
    params = [m.group(1) for m in re.finditer(r"dot_general\[(.*?)\n\s*\]", eqns, re.S)]
    return [re.search(r"precision=\((\S+),", p).group(1) if "precision=" in p else "" for p in params]

  ours = precisions(MjxPhysics(scene))
  assert len(ours) > 50 and ours.count("Precision.HIGHEST") >= len(ours) - 4, ours
  assert set(ours) <= {"Precision.HIGHEST", "Precision.HIGH"}, set(ours)
  monkeypatch.setenv("HIKER_MJX_MATMUL_PRECISION", "default")
  physics = MjxPhysics(scene)
  default = precisions(physics)
  assert physics.matmul_precision == "default" and "Precision.HIGHEST" not in default
  assert default.count("") == ours.count("Precision.HIGHEST")
  with pytest.raises(ValueError, match="tf33.*highest"):
    MjxPhysics(scene, matmul_precision="tf33")
