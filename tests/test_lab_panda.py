"""The Panda arm (envs/lab/panda.py): the hand path unchanged, the arm's JAX kinematics and
dynamics against MuJoCo's, tracking of the floating hand's motion, reachability of every
manipulation's workspace, the scripted experts with the arm, and MJX / C MuJoCo parity.

Measured (C MuJoCo, 2-core CPU; bounds ~2x that):
  tracking (free space, 13 targets over the manipulations' travel points, 4 s of the
    same actions): the grip within 0.40 cm of the floating hand's at 12 targets and 1.86
    cm at the conveyor end + CLEAR (the reach's edge: joint 1 inside its limit margin,
    the hand drifts 1.3 cm/s there); mean acceleration per decision within 0.22 m/s^2
    (the first decision; a full action is 5 m/s^2).
  reachability: 44 points, 28 by IK from home, the rest from <= 10 random starts.
The hand reference was recorded with main's hand env (before the arm existed) by
`python tests/test_lab_panda.py --record`.
"""
import os
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from envs.lab import LabEnv, tasks

REFERENCE = os.path.join(os.path.dirname(__file__), "data", "lab_hand_reference.npz")
TRACK_POS_BOUND = 0.008  # m, see the module docstring
TRACK_EDGE_BOUND = 0.04  # m, at the edge of the reach (EDGE_TARGET)
TRACK_ACC_BOUND = 0.5  # m/s^2
EDGE_TARGET = 10  # _track_targets' conveyor end + CLEAR (0.60, 0.225, 0.70)
REACH_TOL = 1e-4  # m + rad
REACH_STARTS = 40


def hand_reference():
  """The hand env's recorded trajectory: 2 worlds of LabEnv(subtasks=(1, 3, 5, 7), 0.5 cm,
  C MuJoCo), reset from split(PRNGKey(0), 2), 10 decisions of a fixed action pattern (the
  gripper closes at step 5). Returns qpos (10, 2, nq), obs (10, 2, 52) float32."""
  env = LabEnv(subtasks=(1, 3, 5, 7), noise_cm=0.5, backend="mujoco")
  step = jax.jit(jax.vmap(env.step))
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 2))
  qpos, obs = [], []
  for t in range(10):
    a = jnp.array([[np.sin(0.7 * t), np.cos(0.5 * t), -0.5, 1.0 if t < 5 else -1.0],
                   [-0.8, 0.3 * np.sin(t), 0.6, 0.0]], jnp.float32)
    state = step(state, a)
    qpos.append(np.asarray(state.pipeline_state.physics.view.qpos)), obs.append(np.asarray(state.obs))
  return np.stack(qpos), np.stack(obs)


def test_hand_path_unchanged_bit_for_bit(xla_fast_compile):
  """The physics (C MuJoCo, float64) bit for bit; S (float32, computed by XLA) bit for bit
  under XLA's default optimisation, the reference's, and within a float32 rounding
  (~1 ulp) under the suite's fast-compile flags (tests/conftest.py), which round a few
  of S's entries differently."""
  ref = np.load(REFERENCE)
  qpos, obs = hand_reference()
  np.testing.assert_array_equal(qpos, ref["qpos"])
  if xla_fast_compile:
    np.testing.assert_allclose(obs, ref["obs"], rtol=5e-7, atol=1e-8)
  else:
    np.testing.assert_array_equal(obs, ref["obs"])


@pytest.fixture(scope="module")
def penv():
  return LabEnv(subtasks=tuple(tasks.SUBTASKS), noise_cm=0.5, backend="mujoco", robot="panda")


def test_kinematics_and_dynamics_match_mujoco(penv):
  """Arm.grip / dynamics (JAX, float32) against mj_kinematics, mj_jacSite, mj_fullM,
  qfrc_bias and mj_jacDot (float64) at random postures, velocities and finger openings."""
  sc, arm = penv.scene, penv.scene.arm
  m = sc.model
  d = mujoco.MjData(m)
  rng = np.random.default_rng(0)
  dyn = jax.jit(arm.dynamics)
  grip = jax.jit(arm.grip)
  site = m.site("grip").id
  dof = slice(sc.v_arm, sc.v_arm + 7)
  for _ in range(4):
    q = rng.uniform(arm.q_lo, arm.q_hi)
    qd = rng.uniform(-1.5, 1.5, 7)
    qf = rng.uniform(0.0, sc.finger_travel)
    d.qpos[:] = m.qpos0
    d.qpos[sc.q_arm : sc.q_arm + 7] = q
    d.qpos[sc.q_fingers : sc.q_fingers + 2] = qf
    d.qvel[:] = 0
    d.qvel[dof] = qd
    mujoco.mj_forward(m, d)
    p, rot = grip(jnp.asarray(q, jnp.float32))
    np.testing.assert_allclose(np.asarray(p), d.site_xpos[site], atol=2e-5)
    np.testing.assert_allclose(np.asarray(rot), d.xmat[m.body("hand").id].reshape(3, 3), atol=2e-5)
    mass, bias, jac, jdqd = dyn(jnp.asarray(q, jnp.float32), jnp.asarray(qd, jnp.float32), jnp.float32(qf))
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, jr, site)
    np.testing.assert_allclose(np.asarray(jac), np.concatenate([jp, jr])[:, dof], atol=2e-5)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    np.testing.assert_allclose(np.asarray(mass), full[dof, dof], atol=2e-4, rtol=1e-4)
    np.testing.assert_allclose(np.asarray(bias), d.qfrc_bias[dof], atol=2e-3, rtol=1e-4)
    dp, dr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacDot(m, d, dp, dr, np.array(d.site_xpos[site]), m.site_bodyid[site])
    np.testing.assert_allclose(np.asarray(jdqd), np.concatenate([dp, dr])[:, dof] @ qd, atol=2e-4)


def _track_targets(env):
  """(13, 3): the manipulations' free-space travel points (CLEAR above where the grip
  works: first and last of each path) and a far start point."""
  from envs.lab import panda

  pts = panda.task_points(env.scene, env.thresholds)
  sel = [pts[1][-2], pts[1][-1], pts[2][1], pts[2][3], pts[3][-2], pts[3][-1], pts[4][1], pts[4][3],
         pts[5][1], pts[5][3], pts[6][-1], pts[7][2]]
  return np.array(sel + [np.asarray(env.scene.home) + [-0.25, 0.25, -0.15]], np.float32)


def _grip_and_vel(env, view):
  f = tasks.facts(env.scene, env.thresholds, view)
  return f.grip, f.grip_vel


def test_arm_tracks_the_floating_hand(penv):
  """P-D actions of the floating hand toward each target, replayed on the arm from the
  same start and scene: the grip's path and its per-decision acceleration stay within the
  TRACK bounds of the hand's (free space: no finger contact)."""
  henv = LabEnv(subtasks=tuple(tasks.SUBTASKS), noise_cm=0.5, backend="mujoco")
  targets = jnp.asarray(_track_targets(henv))
  n, steps, dt = targets.shape[0], 40, henv.control_dt
  keys = jax.random.split(jax.random.PRNGKey(5), n)
  q_arm = jax.vmap(penv.reset)(keys).pipeline_state.physics.view.qpos
  start = jax.vmap(lambda q: penv.physics.init(q).view)(q_arm)
  p0 = jax.vmap(lambda v: _grip_and_vel(penv, v)[0])(start)
  hs = henv.scene
  q_hand = jax.vmap(henv.reset)(keys).pipeline_state.physics.view.qpos
  q_hand = q_hand.at[:, hs.q_hand : hs.q_hand + 3].set(p0 - jnp.asarray(hs.home))

  def rollout(env, qpos, actions=None):
    step = jax.jit(jax.vmap(env.physics.step))
    state = jax.jit(jax.vmap(env.physics.init))(qpos)
    g, v = jax.vmap(lambda s: _grip_and_vel(env, s))(state.view)
    gs, vs, acts, touch = [g], [v], [], []
    for t in range(steps):
      if actions is None:  # fingers open (+1)
        a = jnp.concatenate([jnp.clip(3.0 * (targets - g) - 0.6 * v, -1.0, 1.0), jnp.ones((n, 2))], axis=1)
      else:
        a = actions[t]
      state = step(state, a)
      g, v = jax.vmap(lambda s: _grip_and_vel(env, s))(state.view)
      gs.append(g), vs.append(v), acts.append(a)
      sen = state.view.sensordata
      touch.append(sen[:, env.scene.sensor["finger_left"][0]] + sen[:, env.scene.sensor["finger_right"][0]])
    return np.stack(gs), np.stack(vs), jnp.stack(acts), np.stack(touch)

  gh, vh, actions, touch_h = rollout(henv, q_hand)
  gp, vp, _, touch_p = rollout(penv, q_arm, actions)
  assert np.abs(gh[0] - gp[0]).max() < 1e-5  # the same start
  assert np.abs(gh[-1] - np.asarray(targets)).max() < 0.02  # the hand got there
  assert touch_h.max() == 0 and touch_p.max() == 0  # free space
  pos_err = np.linalg.norm(gp - gh, axis=-1)
  acc_err = np.linalg.norm(np.diff(vp, axis=0) - np.diff(vh, axis=0), axis=-1) / dt
  print("tracking (cm, m/s^2):", np.round(pos_err.max(axis=0) * 100, 2), acc_err.max())
  edge = np.arange(n) == EDGE_TARGET
  assert pos_err[:, ~edge].max() < TRACK_POS_BOUND, pos_err.max(axis=0)
  assert pos_err[:, edge].max() < TRACK_EDGE_BOUND, pos_err.max(axis=0)
  assert acc_err.max() < TRACK_ACC_BOUND, acc_err.max(axis=0)


def test_every_workspace_point_is_reachable(penv):
  """Every panda.task_points point and start box corner: host IK (float64, C model) from
  home, else from up to REACH_STARTS fixed random postures, puts the grip there with the
  hand world-aligned (position + rotation error < REACH_TOL) within the joint ranges."""
  from envs.lab import panda

  sc, arm = penv.scene, penv.scene.arm
  m = sc.model
  pts = panda.task_points(sc, penv.thresholds)
  pts = np.concatenate(list(pts.values()) + [panda.start_corners(arm)])
  seeds = [arm.q_home] + list(np.random.default_rng(0).uniform(arm.q_lo, arm.q_hi, (REACH_STARTS, 7)))
  worst, starts = 0.0, []
  for x in pts:
    for k, q0 in enumerate(seeds):
      q, err = panda.host_ik(m, x, q0, iters=150)
      if err < REACH_TOL:
        break
    assert err < REACH_TOL, (x, err)
    assert (q >= arm.q_lo - 1e-6).all() and (q <= arm.q_hi + 1e-6).all()
    worst, starts = max(worst, err), starts + [k]
  print(f"reachability: {len(pts)} points, max error {worst:.1e}, from home: {starts.count(0)}, "
        f"most starts needed {max(starts) + 1}")


EXPERT_EPISODES = 1  # per manipulation here; on 20 per manipulation: 138 / 140 (envs/lab/panda.py)


def test_experts_succeed_with_the_arm(penv):
  """The scripted experts (the hand's, unchanged) on the arm, 0.5 cm noise, every
  manipulation, C MuJoCo."""
  from envs.lab.experts import scripted_policy
  from envs.lab.experts_rollout import make_rollout, mixed_reset

  envs = [LabEnv(subtasks=(s,), noise_cm=0.5, backend="mujoco", robot="panda") for s in tasks.SUBTASKS]
  which = jnp.arange(7 * EXPERT_EPISODES, dtype=jnp.int32) % 7
  reset = mixed_reset(envs)
  run = make_rollout(envs[0], scripted_policy(envs[0]), steps=300, reset=lambda k: reset(k, which))
  out = jax.device_get(run(jax.random.split(jax.random.PRNGKey(0), 7 * EXPERT_EPISODES)))
  print("experts with the arm:", dict(zip(out["subtask"].tolist(), out["length"].tolist())))
  assert sorted(out["subtask"].tolist()) == sorted(list(tasks.SUBTASKS) * EXPERT_EPISODES)
  assert out["success"].all(), (out["subtask"], out["length"])


def test_mjx_and_mujoco_agree_for_the_arm(penv):
  """One start, one decision (20 physics steps, the arm controller in each) of a fixed
  action on both backends' physics: the arm's joints and the grip agree to float32 /
  solver tolerance (free space). (The physics alone, the MJX start made by mjx.put_data:
  the env's reset and task code are shared by the backends, and compiling them for MJX
  would double this test's time.)"""
  from mujoco import mjx

  from envs.lab import panda

  qpos = jax.jit(penv.reset)(jax.random.PRNGKey(2)).pipeline_state.physics.view.qpos
  ctrl = jnp.array([0.6, -0.4, 0.3, 1.0, 1.0])
  m = penv.scene.model
  d = mujoco.MjData(m)
  d.qpos[:] = np.asarray(qpos)
  mujoco.mj_forward(m, d)
  out = {}
  for b in ("mjx", "mujoco"):
    phys = panda.make_physics(penv.scene, b)
    if b == "mjx":
      raw = mjx.put_data(m, d)
      view = panda.PhysicsView(raw.qpos, raw.qvel, raw.sensordata)
      s0 = panda.PandaPhysicsState(raw=raw, view=view, ctl=jnp.zeros(panda.Arm.CTL_SIZE, jnp.float32))
    else:
      s0 = jax.jit(phys.init)(qpos)
    run = jax.jit(lambda s: phys.step(s, ctrl).view)
    view = run(s0)
    out[b] = (np.asarray(view.qpos), np.asarray(_grip_and_vel(penv, view)[0]))
  sl = slice(penv.scene.q_arm, penv.scene.q_arm + 7)
  print("mjx - mujoco: joints", np.abs(out["mjx"][0][sl] - out["mujoco"][0][sl]).max(),
        "grip", np.abs(out["mjx"][1] - out["mujoco"][1]).max())
  assert np.linalg.norm(out["mujoco"][1] - d.site("grip").xpos) > 0.01  # it moved
  np.testing.assert_allclose(out["mjx"][0][sl], out["mujoco"][0][sl], atol=2e-3)
  np.testing.assert_allclose(out["mjx"][1], out["mujoco"][1], atol=1e-3)


if __name__ == "__main__" and "--record" in sys.argv:
  qpos, obs = hand_reference()
  np.savez_compressed(REFERENCE, qpos=qpos, obs=obs)
  print("wrote", REFERENCE, qpos.shape, obs.shape)
