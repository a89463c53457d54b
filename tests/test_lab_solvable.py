"""Each manipulation can be done in this scene by physics alone: a short waypoint script on
the TRUE state (no noise, C MuJoCo) reaches the subtask's success, i.e. the objective and
the return to the start. This checks the scene, not the experts (envs/lab/experts.py)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv, tasks

OPEN, CLOSE = 1.0, -1.0


class Script:
  """Position servo on the hand through the acceleration actions."""

  def __init__(self, env, seed):
    self.env = env
    self.step = jax.jit(env.step)
    self.state = jax.jit(env.reset)(jax.random.PRNGKey(seed))
    self.success = 0.0

  @property
  def f(self):
    return self.env.facts(self.state)

  def go(self, target, grip, n=60, tol=0.005, gain=8.0):
    """Servo toward target (3,) or target(facts) (re-read every step) with the gripper
    command held."""
    for _ in range(n):
      f = self.f
      err = np.asarray(target(f) if callable(target) else target) - np.asarray(f.grip)
      if np.linalg.norm(err) < tol and np.linalg.norm(np.asarray(f.grip_vel)) < 0.05:
        break
      a = np.clip(gain * err - 0.3 * np.asarray(f.grip_vel), -1, 1)
      self.state = self.step(self.state, jnp.array([*a, grip]))
      self.success = max(self.success, float(self.state.metrics["success"]))
      if float(self.state.done):
        break

  def hold(self, grip, n):
    self.go(np.asarray(self.f.grip), grip, n, tol=-1.0)


def _run(subtask, seed=0):
  env = LabEnv(subtasks=(subtask,), backend="mujoco", noise_cm=0.0)
  s = Script(env, seed)
  sc = env.scene
  home = np.asarray(s.state.pipeline_state.episode.start)
  if subtask == 1:  # hook the handle from above, pull 31 cm toward -y
    h = np.asarray(s.f.drawer_handle)
    s.go(h + [0, 0, 0.08], OPEN); s.go(h, OPEN); s.hold(CLOSE, 5)
    s.go(h + [0, -0.31, 0], CLOSE, 120, gain=4); s.hold(OPEN, 5)
    s.go(np.asarray(s.f.grip) + [0, 0, 0.1], OPEN)
  elif subtask == 2:  # cover from the drawer onto the unpacking pad
    c = np.asarray(s.f.cover)
    s.go(c + [0, 0, 0.1], OPEN); s.go(c, OPEN); s.hold(CLOSE, 5); s.go(c + [0, 0, 0.35], CLOSE)
    g = np.asarray(tasks.cover_goal(sc))
    s.go(g + [0, 0, 0.1], CLOSE); s.go(g + [0, 0, 0.01], CLOSE); s.hold(OPEN, 5); s.go(g + [0, 0, 0.1], OPEN)
  elif subtask == 3:  # grasp the handle from above, follow the door's arc to 120 deg
    h = np.asarray(s.f.door_handle)
    hinge = np.asarray(sc.model.body("door").pos[:2])
    s.go(h + [0, 0, 0.1], OPEN); s.go(h, OPEN); s.hold(CLOSE, 5)
    r, a0 = np.linalg.norm(h[:2] - hinge), np.arctan2(h[1] - hinge[1], h[0] - hinge[0])
    for k in range(1, 13):
      a = a0 - np.radians(10 * k)
      s.go([hinge[0] + r * np.cos(a), hinge[1] + r * np.sin(a), h[2]], CLOSE, 30, tol=0.01, gain=5)
    s.hold(OPEN, 5); s.go(np.asarray(s.f.grip) + [0, -0.05, 0.15], OPEN)
  elif subtask == 4:  # rack out of the cabinet, up, onto its pad
    h = np.asarray(s.f.rack_handle)
    s.go(h + [0, 0, 0.1], OPEN); s.go(h, OPEN); s.hold(CLOSE, 5)
    s.go(h + [0, 0, 0.05], CLOSE, 20); s.go(h + [0, -0.35, 0.05], CLOSE); s.go(h + [0, -0.35, 0.5], CLOSE)
    g = np.asarray(tasks.rack_pad_goal(sc))
    s.go(g + [0, 0, 0.06], CLOSE); s.go(g + [0, 0, 0.005], CLOSE, 40); s.hold(OPEN, 5); s.go(g + [0, 0, 0.1], OPEN)
  elif subtask == 5:  # vial out of the holder, over the target hole, down to its bottom
    v = np.asarray(s.f.vial)
    s.go(v + [0, 0, 0.12], OPEN); s.go(v + [0, 0, 0.04], OPEN); s.hold(CLOSE, 5); s.go(v + [0, 0, 0.55], CLOSE)
    held = np.asarray(s.f.grip) - np.asarray(s.f.vial)  # vial in the hand, measured once
    hole = lambda f: np.asarray(f.rack_hole) + held
    # through the bars, release 2.5 cm above the hole's bottom (below "too high": 3 cm)
    s.go(lambda f: hole(f) + [0, 0, 0.13], CLOSE); s.go(lambda f: hole(f) + [0, 0, 0.025], CLOSE, 60, tol=0.003)
    s.hold(OPEN, 5); s.go(np.asarray(s.f.grip) + [0, 0, 0.1], OPEN)
  elif subtask == 6:  # push the rack by its handle's end to the conveyor end
    pp = np.asarray(tasks.push_point(sc, s.f))
    s.hold(CLOSE, 3); s.go(pp + [-0.03, 0, 0.08], CLOSE); s.go(pp + [-0.03, 0, 0], CLOSE)
    end = np.asarray(tasks.conveyor_goal(sc)) + np.asarray(tasks.PUSH_OFFSET)
    s.go(end + [0.01, 0, 0], CLOSE, 150, gain=12); s.go(np.asarray(s.f.grip) + [-0.05, 0, 0.1], CLOSE)
  elif subtask == 7:  # press the button with closed fingers
    b = np.asarray(s.f.button)
    s.hold(CLOSE, 3); s.go(b + [0, 0, 0.06], CLOSE); s.go(b + [0, 0, -0.025], CLOSE, 20, tol=-1)
    s.go(b + [0, 0, 0.08], CLOSE)
  s.go(home, OPEN, 120, tol=0.01)
  return s


def _contacts_per_condim(env, state):
  """Active contacts per condim in C MuJoCo (which, unlike MJX, keeps all of them)."""
  import mujoco

  m = env.scene.model
  d = mujoco.MjData(m)
  raw = np.ascontiguousarray(np.asarray(state.pipeline_state.physics.raw)).view(np.float64)
  mujoco.mj_setState(m, d, raw, mujoco.mjtState.mjSTATE_FULLPHYSICS)
  mujoco.mj_forward(m, d)
  dims = [int(c.dim) for c in d.contact[: d.ncon]]
  return {k: dims.count(k) for k in set(dims)}


@pytest.mark.parametrize("subtask", tasks.SUBTASKS)
def test_waypoint_script_succeeds(subtask):
  s = _run(subtask, seed=1)
  assert s.success == 1.0, tasks.SUBTASK_NAMES[subtask]
  assert float(s.state.done) == 1.0  # success ends the episode
  # the most crowded scenes (everything placed) stay within MJX's contact cap
  cap = int(s.env.scene.model.numeric("max_contact_points").data[0])
  assert max(_contacts_per_condim(s.env, s.state).values()) <= cap
