"""The 7-DoF Franka Panda arm carrying the lab's hand: MJCF, kinematics, dynamics, IK and
the task-space controller that makes the hand obey the hand's 4-d action.

    env = LabEnv(subtasks=(1, 3, 5, 7), robot="panda")      # same actions, same S

Model (written here from primitives, `build_xml`): Franka's published modified-DH
(Craig) kinematics, a = [0, 0, 0, 0.0825, -0.0825, 0, 0.088], d = [0.333, 0, 0.316, 0,
0.384, 0, 0], alpha = [0, -pi/2, pi/2, pi/2, -pi/2, pi/2, pi/2], flange d = 0.107; its
joint ranges and torque limits (87 Nm joints 1-4, 12 Nm joints 5-7); link masses, centres
of mass and inertia tensors from Franka's published dynamic identification (Gaz et al.,
RA-L 2019; approximate), reflected rotor inertia 0.1 kg m^2 (armature). The lab's hand
(lab.xml's "hand" body with its fingers, unchanged) is a child of link 7: its top face on
the flange, pointing down. Arm links have no contacts at all (visual capsules only), so
MJX pays nothing for them in collision; the fingers keep exactly the hand's contact pairs.

Base: on a 0.35 m pedestal at (0.25, -0.35) (BASE_POS), facing +y: on a grid of base
positions (x 0..0.25, y -0.45..-0.35, height 0.25..0.35) the one where multi-start IK
reaches every task point (x -0.44..0.60, y to 0.23, z 0.08..0.70 m, hand down) and every
corner of the hand's start box. The price: the hand's home (0, -0.25, 0.47) is only
0.27 m from the base axis, so the home posture has the elbow (joint 4) 0.1 rad from its
limit, and starts nearer the base than that wind the arm badly (measured: 3 of 5 drawer
episodes lost at a joint-1 limit with the hand's full start box). START_BOX therefore
keeps the hand's start box only for x <= home's x (half of it: x in [-0.3, 0] m from the
home, y and z as the hand's). There the scripted experts succeed in 138 of 140 skill
episodes (20 per manipulation, 0.5 cm noise, C MuJoCo, 400-decision cap; both misses
are door openings, 3: 18/20).

Control (`Arm.torques`, before every physics step on both backends): the desired grip
acceleration is the floating hand's own implicit-Euler response to the action,
(accel_scale a + f / m - drag v) / (1 + drag dt), f an external force estimated from the
acceleration residual, plus an orientation hold; a damped pseudo-inverse weighted against
joints near a limit turns it into joint accelerations, with posture and limit avoidance
in the null space; tau = M qdd + C qd + g - J^T f, clipped to the torque limits. M, J,
Jdot qd, C qd + g: the arm's tree in JAX (`Arm`, tested against MuJoCo's).

Cost (bench/panda.py, 2-core CPU): C MuJoCo 0.04x the hand's physics steps/s at 1 world,
0.28x at 64 (the arm needs one rollout callback per physics step, the hand one per env
step); MJX on CPU 0.01x: mjx.kinematics of the 11-deep body chain compiles to an 8x
larger XLA CPU program (14 ms a call against the hand's 0.6 ms).
"""
from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from typing import Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from envs.lab.physics import BACKENDS, MjxPhysics, MujocoPhysics, PhysicsState, PhysicsView, _reshape_out, precision_scope, sensors

# --- Franka's published kinematics (modified DH, Craig) and limits ---------------------
DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
DH_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)
FLANGE_D = 0.107
Q_LO = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
Q_HI = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
TAU_MAX = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # Nm
ARMATURE = 0.1  # kg m^2, reflected rotor inertia per joint
# Link masses (kg), centres of mass (link frame, m) and inertia tensors (kg m^2: xx yy zz
# xy xz yz) after Franka's dynamic identification (Gaz et al. 2019), approximate.
LINK_MASS = (4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522)
LINK_COM = (
    (0.003875, 0.002081, -0.04762), (-0.003141, -0.02872, 0.003495), (0.027518, 0.039252, -0.066502),
    (-0.05317, 0.104419, 0.027454), (-0.011953, 0.041065, -0.038437), (0.060149, -0.014117, -0.010517),
    (0.010517, -0.004252, 0.061597),
)
LINK_INERTIA = (
    (0.70337, 0.70661, 0.009117, -0.000139, 0.006772, 0.019169),
    (0.007962, 0.02811, 0.025995, -0.003925, 0.010254, 0.000704),
    (0.037242, 0.036155, 0.01083, -0.004761, -0.011396, -0.012805),
    (0.025853, 0.019552, 0.028323, 0.007796, -0.001332, 0.008641),
    (0.035549, 0.029474, 0.008627, -0.002117, -0.004037, 0.000229),
    (0.001964, 0.004354, 0.005433, 0.000109, -0.001158, 0.000341),
    (0.012516, 0.010027, 0.004815, -0.000428, -0.001196, -0.000741),
)
BASE_MASS = 0.629769

# --- where the arm stands and how the hand sits on it ----------------------------------
BASE_POS = (0.25, -0.35, 0.35)  # m, world; see the module docstring
BASE_YAW = np.pi / 2  # rad: the base's x axis points along world +y (into the lab)
HAND_LENGTH = 0.185  # m, flange face to the grip point (top of the hand's upper box)
HAND_YAW = 1.593  # rad, the hand's turn about the flange axis: puts joint 7 mid-range at home
# the home posture's branch (compile_model refines it to the hand's home exactly)
HOME_GUESS = (0.183, -1.463, 1.193, -2.969, 1.181, 1.614, 0.321)
# start region of the grip, relative to the home (the hand's: +-0.3, +-0.3, +-0.2 m; see
# the module docstring for why x stops at 0)
START_BOX = ((-0.3, -0.3, -0.2), (0.0, 0.3, 0.2))
START_IK_ITERS = 100


def _fmt(v) -> str:
  return " ".join(f"{x:.9g}" for x in v)


def _quat_mul(a, b):
  out = np.zeros(4)
  mujoco.mju_mulQuat(out, np.asarray(a, np.float64), np.asarray(b, np.float64))
  return out


def _quat_x(angle: float):
  return (np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0)


def _link_xml(i: int, inner: str) -> str:
  """Body link{i+1} (1-based name) in its parent's frame: pos = (a, -d sin(alpha),
  d cos(alpha)), quat = RotX(alpha), hinge about the body's z axis."""
  a, d, al = DH_A[i], DH_D[i], DH_ALPHA[i]
  pos = (a, -d * np.sin(al), d * np.cos(al))
  return (f'<body name="link{i + 1}" pos="{_fmt(pos)}" quat="{_fmt(_quat_x(al))}">'
          f'<joint name="joint{i + 1}" type="hinge" axis="0 0 1" range="{Q_LO[i]} {Q_HI[i]}" '
          f'armature="{ARMATURE}" damping="0"/>'
          f'<inertial pos="{_fmt(LINK_COM[i])}" mass="{LINK_MASS[i]}" fullinertia="{_fmt(LINK_INERTIA[i])}"/>'
          f'{inner}</body>')


def _visual(fromto, r, rgba="0.95 0.95 0.95 1") -> str:
  return f'<geom class="panda" type="capsule" fromto="{_fmt(fromto)}" size="{r}" rgba="{rgba}"/>'


def _arm_visuals(i: int) -> str:
  """Capsules of link{i+1}: the joint housing along z and the segment to the next joint."""
  out = [_visual((0, 0, -0.055, 0, 0, 0.055), 0.06 if i < 4 else 0.05)]
  if i < 6:
    a, d, al = DH_A[i + 1], DH_D[i + 1], DH_ALPHA[i + 1]
    nxt = (a, -d * np.sin(al), d * np.cos(al))
    if np.linalg.norm(nxt) > 1e-6:
      out.append(_visual((0, 0, 0, *nxt), 0.055 if i < 4 else 0.045))
  else:
    out.append(_visual((0, 0, 0, 0, 0, FLANGE_D), 0.045, "0.3 0.3 0.3 1"))
  return "".join(out)


def build_xml(lab_xml: str) -> str:
  """lab.xml's text -> the same lab with the hand on a Panda arm (see the module docstring).

  Edits: the hand's three slide joints and their motors go; the hand and its fingers lose
  gravcomp (the controller compensates gravity through the arm's torques); the arm's
  bodies, 7 torque motors and a `grip_vel` velocity sensor are added."""
  root = ET.fromstring(lab_xml)
  root.set("model", root.get("model", "lab") + "_panda")
  world = root.find("worldbody")
  hand = world.find("body[@name='hand']")
  custom = root.find("custom")
  if custom is None:
    custom = ET.SubElement(root, "custom")
  custom.append(ET.Element("numeric", {"name": "hand_home", "data": hand.get("pos")}))
  world.remove(hand)
  for j in hand.findall("joint"):
    hand.remove(j)
  for b in hand.iter("body"):
    b.attrib.pop("gravcomp", None)
  # the hand points down (its +z along link 7's -z), turned by HAND_YAW about link 7's z
  hand.set("pos", _fmt((0.0, 0.0, FLANGE_D + HAND_LENGTH)))
  hand.set("quat", _fmt(_quat_mul([np.cos(HAND_YAW / 2), 0.0, 0.0, np.sin(HAND_YAW / 2)], [0.0, 1.0, 0.0, 0.0])))
  default = root.find("default")
  ET.SubElement(default, "default", {"class": "panda"}).append(
      ET.Element("geom", {"contype": "0", "conaffinity": "0", "group": "1"}))

  # arm chain, innermost first
  inner = ET.tostring(hand, encoding="unicode")
  for i in reversed(range(7)):
    inner = _link_xml(i, _arm_visuals(i) + inner)
  base_quat = np.array([np.cos(BASE_YAW / 2), 0.0, 0.0, np.sin(BASE_YAW / 2)])
  base = (f'<body name="link0" pos="{_fmt(BASE_POS)}" quat="{_fmt(base_quat)}">'
          f'<inertial pos="-0.041018 -0.00014 0.049974" mass="{BASE_MASS}" diaginertia="0.003 0.003 0.003"/>'
          f'{_visual((0, 0, 0, 0, 0, 0.14), 0.07)}{inner}</body>')
  mount = (f'<geom name="panda_mount" class="panda" type="box" pos="{_fmt((BASE_POS[0], BASE_POS[1], BASE_POS[2] / 2))}" '
           f'size="0.11 0.11 {BASE_POS[2] / 2:.9g}" rgba="0.4 0.4 0.45 1"/>')
  world.append(ET.fromstring(mount))
  world.append(ET.fromstring(base))

  act = root.find("actuator")
  for m in list(act):
    if m.get("name", "").startswith("hand_"):
      act.remove(m)
  for i in reversed(range(7)):  # arm motors first: ctrl = [7 torques, 2 fingers]
    act.insert(0, ET.Element("motor", {"name": f"joint{i + 1}", "joint": f"joint{i + 1}", "gear": "1",
                                       "ctrlrange": f"{-TAU_MAX[i]} {TAU_MAX[i]}"}))
  sens = root.find("sensor")
  grip = sens.find("framepos[@name='grip']")
  sens.insert(list(sens).index(grip) + 1,
              ET.Element("framelinvel", {"name": "grip_vel", "objtype": "site", "objname": "grip"}))
  return ET.tostring(root, encoding="unicode")


# ============================================================================ kinematics
def spd_solve(a, b):
  """x with a x = b, a (n, n) small symmetric positive-definite, b (n,) or (n, k): unrolled
  Cholesky in plain array ops (no LAPACK call: XLA CPU hung on a batched solve in a loop)."""
  n = a.shape[0]
  vec = b.ndim == 1
  b = b[:, None] if vec else b
  cols = []  # columns of the lower factor L
  for j in range(n):
    s = a[j:, j] - sum(cols[k][j:] * cols[k][j] for k in range(j)) if j else a[j:, j]
    d = jnp.sqrt(jnp.maximum(s[0], 1e-12))
    cols.append(jnp.concatenate([jnp.zeros(j, a.dtype), s / d]))
  low = jnp.stack(cols, axis=1)
  y = []  # forward: L y = b
  for i in range(n):
    y.append((b[i] - sum(low[i, k] * y[k] for k in range(i))) / low[i, i] if i else b[0] / low[0, 0])
  x = [None] * n  # backward: L^T x = y
  for i in reversed(range(n)):
    x[i] = (y[i] - sum(low[k, i] * x[k] for k in range(i + 1, n))) / low[i, i]
  x = jnp.stack(x)
  return x[:, 0] if vec else x


def rotation_error(rot):
  """World-frame rotation vector (3,) taking rot (3, 3) to the identity: -log(rot)."""
  s = 0.5 * jnp.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])  # sin(t) axis
  c = jnp.clip(0.5 * (jnp.trace(rot) - 1.0), -1.0, 1.0)
  t = jnp.arccos(c)
  sin_t = jnp.sqrt(jnp.maximum(1.0 - c * c, 1e-12))
  scale = jnp.where(t < 1e-3, 1.0 + t * t / 6.0, t / jnp.maximum(sin_t, 0.05))
  return -s * scale


def _quat_mat(q) -> np.ndarray:
  m = np.zeros(9)
  mujoco.mju_quat2Mat(m, np.asarray(q, np.float64))
  return m.reshape(3, 3)


@dataclasses.dataclass(frozen=True)
class PandaGains:
  """Operational-space controller gains (SI units; accelerations per unit error)."""

  rot_kp: float = 400.0  # 1/s^2, orientation hold (natural frequency 20 rad/s)
  rot_kd: float = 40.0  # 1/s (critically damped)
  null_kp: float = 10.0  # 1/s^2, null-space pull toward the home posture
  null_kd: float = 6.0  # 1/s
  limit_margin: float = 0.25  # rad: joint-limit avoidance acts this close to a limit
  limit_kp: float = 200.0  # 1/s^2 per rad inside the margin
  limit_kd: float = 20.0  # 1/s, joint damping inside the margin
  limit_weight: float = 1e3  # a joint at its limit weighs this much more in the hand task
  damping: float = 1e-6  # m^2 (rad^2), added to J W^-1 J^T before inverting (singularities)
  f_gain: float = 0.1  # per physics step: external-force estimate's share of the residual
  f_max_factor: float = 2.0  # |estimated force| per axis <= this x the hand's full actuator force


class Arm:
  """The arm's kinematic tree in JAX, read from the compiled lab+panda model, and the
  controller and IK built on it. All methods are pure and shape-static (jit, vmap).

  Bodies: link1..link7 (joints 1..7 about their local z), and the hand and both fingers,
  carried by link 7 (the fingers at their current opening)."""

  def __init__(self, m: mujoco.MjModel, control, timing, q_home, gains: PandaGains = PandaGains()):
    self.gains, self.control, self.dt = gains, control, float(timing.physics_dt)
    links = [m.body(f"link{i + 1}") for i in range(7)]
    base = m.body("link0")
    self.base_pos = np.array(base.pos, np.float32)
    self.base_rot = _quat_mat(base.quat).astype(np.float32)
    self.link_pos = np.stack([b.pos for b in links]).astype(np.float32)  # in the parent frame
    self.link_rot = np.stack([_quat_mat(b.quat) for b in links]).astype(np.float32)
    self.qadr = np.array([m.joint(f"joint{i + 1}").qposadr[0] for i in range(7)])
    self.vadr = np.array([m.joint(f"joint{i + 1}").dofadr[0] for i in range(7)])
    assert (np.diff(self.qadr) == 1).all() and (np.diff(self.vadr) == 1).all()
    for i in range(7):
      j = m.joint(f"joint{i + 1}")
      assert np.allclose(j.axis, [0, 0, 1]) and np.allclose(j.pos, 0)
    self.armature = np.array([m.dof_armature[a] for a in self.vadr], np.float32)
    self.q_lo = np.array([m.jnt_range[m.joint(f"joint{i + 1}").id, 0] for i in range(7)], np.float32)
    self.q_hi = np.array([m.jnt_range[m.joint(f"joint{i + 1}").id, 1] for i in range(7)], np.float32)
    self.tau_max = np.array([m.actuator_ctrlrange[m.actuator(f"joint{i + 1}").id, 1] for i in range(7)], np.float32)
    # hand and fingers in link 7's frame
    hand = m.body("hand")
    r_h = _quat_mat(hand.quat)
    self.hand_pos, self.hand_rot = np.array(hand.pos, np.float32), r_h.astype(np.float32)
    self.grip_local = (hand.pos + r_h @ m.site("grip").pos).astype(np.float32)  # link 7 frame
    self.qf_adr = int(m.joint("finger_left").qposadr[0])
    com, inertia, mass, link, faxis = [], [], [], [], []
    for b in links:
      r_i = _quat_mat(b.iquat)
      com.append(b.ipos), inertia.append(r_i @ np.diag(b.inertia) @ r_i.T), mass.append(b.mass[0])
      link.append(b.id - links[0].id), faxis.append(np.zeros(3))
    for name in ("hand", "finger_left", "finger_right"):
      b = m.body(name)
      r_b = r_h if name == "hand" else r_h @ _quat_mat(b.quat)
      pos = hand.pos if name == "hand" else hand.pos + r_h @ b.pos
      r_i = r_b @ _quat_mat(b.iquat)
      com.append(pos + r_b @ b.ipos), inertia.append(r_i @ np.diag(b.inertia) @ r_i.T), mass.append(b.mass[0])
      link.append(6)
      if name == "hand":
        faxis.append(np.zeros(3))
      else:
        j = m.joint(name)
        assert m.jnt_type[j.id] == mujoco.mjtJoint.mjJNT_SLIDE
        faxis.append(r_b @ j.axis)
    self.body_com = np.array(com, np.float32)  # (10, 3) in the frame of link `body_link`
    self.body_inertia = np.array(inertia, np.float32)  # (10, 3, 3) about the COM, that frame
    self.body_mass = np.array(mass, np.float32)
    self.body_link = np.array(link)
    self.finger_axis = np.array(faxis, np.float32)  # (10, 3): COM offset per metre of opening
    self.gravity = np.array(m.opt.gravity, np.float32)
    self.hand_mass = float(m.body_subtreemass[hand.id])
    assert np.all(m.qpos0[self.qadr] == 0), "Arm's kinematics measure joint angles from 0"
    self.q_home = np.asarray(q_home, np.float32)  # home_posture(m)
    self.home = np.asarray(self.grip(jnp.asarray(self.q_home))[0], np.float32)

  # ---------------------------------------------------------------- forward kinematics
  def frames(self, q):
    """q (7,) -> link origins (7, 3) and rotations (7, 3, 3), world."""
    p, r = jnp.asarray(self.base_pos), jnp.asarray(self.base_rot)
    ps, rs = [], []
    for i in range(7):
      p = p + r @ self.link_pos[i]
      c, s = jnp.cos(q[i]), jnp.sin(q[i])
      rz = jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
      r = r @ self.link_rot[i] @ rz
      ps.append(p), rs.append(r)
    return jnp.stack(ps), jnp.stack(rs)

  def grip(self, q):
    """q (7,) -> grip point (3,) and hand rotation (3, 3), world."""
    p, r = self.frames(q)
    return p[6] + r[6] @ self.grip_local, r[6] @ self.hand_rot

  def _velocities(self, q, qd, qf):
    """Linear velocity of every body COM and of the grip point, and angular velocities."""
    p, r = self.frames(q)
    axes = r[:, :, 2]  # (7, 3) joint axes, world
    off = jnp.asarray(self.body_com) + jnp.asarray(self.finger_axis) * qf
    com = p[self.body_link] + jnp.einsum("bij,bj->bi", r[self.body_link], off)
    grip = p[6] + r[6] @ self.grip_local
    w_joint = axes * qd[:, None]  # (7, 3)
    w_cum = jnp.cumsum(w_joint, axis=0)
    w = w_cum[self.body_link]
    # v(x on link k) = sum_{j<=k} qd_j z_j x (x - p_j)
    def point_vel(x, k):
      mask = (jnp.arange(7) <= k)[:, None]
      return jnp.sum(jnp.where(mask, jnp.cross(w_joint, x[None] - p), 0.0), axis=0)
    v = jax.vmap(point_vel)(com, jnp.asarray(self.body_link))
    return v, w, point_vel(grip, 6), w_cum[6]

  def jacobians(self, q, qf):
    """Body COM Jacobians (10, 3, 7) linear and angular, grip Jacobian (6, 7)."""
    f = lambda qd: self._velocities(q, qd, qf)
    jv, jw, jg, jr = jax.jacfwd(f)(jnp.zeros(7, jnp.float32))
    return jv, jw, jnp.concatenate([jg, jr])

  def dynamics(self, q, qd, qf):
    """M (7, 7) with armature, bias C qd + g (7,) (MuJoCo's qfrc_bias over the arm's
    dofs with the fingers at rest), grip Jacobian J (6, 7) and Jdot qd (6,)."""
    jv, jw, jg = self.jacobians(q, qf)
    _, r = self.frames(q)
    rb = r[self.body_link]
    inertia = jnp.einsum("bij,bjk,blk->bil", rb, jnp.asarray(self.body_inertia), rb)  # world
    m = jnp.asarray(self.body_mass)
    mass_matrix = (jnp.einsum("b,bik,bil->kl", m, jv, jv) + jnp.einsum("bik,bij,bjl->kl", jw, inertia, jw)
                   + jnp.diag(jnp.asarray(self.armature)))
    (v, w, vg, wg), (a, alpha, ag, alphag) = jax.jvp(lambda qq: self._velocities(qq, qd, qf), (q,), (qd,))
    force = m[:, None] * (a - jnp.asarray(self.gravity))
    torque = jnp.einsum("bij,bj->bi", inertia, alpha) + jnp.cross(w, jnp.einsum("bij,bj->bi", inertia, w))
    bias = jnp.einsum("bik,bi->k", jv, force) + jnp.einsum("bik,bi->k", jw, torque)
    return mass_matrix, bias, jg, jnp.concatenate([ag, alphag])

  # ---------------------------------------------------------------- control
  CTL_SIZE = 15  # controller memory: external-force estimate (3), task velocity (6), command (6)

  def torques(self, qpos, qvel, accel_cmd, ctl):
    """One physics step of the controller: joint torques (7,) that make the hand respond
    to accel_cmd (3,) in [-1, 1] as the floating hand does, and the new controller memory
    ctl (CTL_SIZE,) (zeros at an episode start, at rest). qpos, qvel: the full model's.

    Desired hand acceleration: the floating hand's implicit-Euler update,
    (accel_scale * a + f / m - drag * v) / (1 + drag * dt), f the external force on the
    hand; orientation held by a critically damped PD. The external force is estimated
    from the acceleration residual (measured minus commanded hand acceleration over the
    last physics step): f += f_gain * m * residual, so that in steady state the hand moves
    as a hand of mass m (scene.hand_mass) would under the same force (a carried object's
    weight, a drawer's damping, the button's spring), while fast contact transients meet
    the arm's own inertia (a loop gain below 1 per step whatever the arm's inertia)."""
    g, c = self.gains, self.control
    q = qpos[self.qadr[0] : self.qadr[0] + 7]
    qd = qvel[self.vadr[0] : self.vadr[0] + 7]
    qf = jnp.mean(qpos[self.qf_adr : self.qf_adr + 2])
    mass_matrix, bias, jac, jdqd = self.dynamics(q, qd, qf)
    _, rot = self.grip(q)
    xd = jac @ qd
    f_ext, xd_prev, xdd_prev = ctl[:3], ctl[3:9], ctl[9:15]
    residual = (xd - xd_prev) / self.dt - xdd_prev
    f_max = g.f_max_factor * self.hand_mass * c.accel_scale
    f_ext = jnp.clip(f_ext + g.f_gain * self.hand_mass * residual[:3], -f_max, f_max)
    lin = (c.accel_scale * jnp.clip(accel_cmd, -1.0, 1.0) + f_ext / self.hand_mass - c.drag * xd[:3]) / (
        1.0 + c.drag * self.dt)
    ang = g.rot_kp * rotation_error(rot) - g.rot_kd * xd[3:]
    xdd = jnp.concatenate([lin, ang])
    # joint accelerations: the hand's (J qdd = xdd - Jdot qd) by a damped pseudo-inverse
    # weighted against joints near a limit, plus the posture / limit-avoidance
    # accelerations in what the hand task leaves free
    lo, hi = jnp.asarray(self.q_lo), jnp.asarray(self.q_hi)
    pen_lo = jnp.maximum(lo + g.limit_margin - q, 0.0)
    pen_hi = jnp.maximum(q - (hi - g.limit_margin), 0.0)
    near = jnp.maximum(pen_lo, pen_hi) / g.limit_margin  # 0 (free) .. 1 (at the limit)
    qdd0 = (g.null_kp * (jnp.asarray(self.q_home) - q) - g.null_kd * qd
            + g.limit_kp * (pen_lo - pen_hi) - g.limit_kd * (near > 0) * qd)
    w_inv = 1.0 / (1.0 + g.limit_weight * near ** 2)  # (7,) inverse joint weights
    jw = jac * w_inv[None, :]
    qdd = qdd0 + jw.T @ spd_solve(jw @ jac.T + g.damping * jnp.eye(6), xdd - jdqd - jac @ qdd0)
    # inverse dynamics; the estimated external force already acts on the hand (in xdd), so
    # the arm does not push it a second time
    tau = mass_matrix @ qdd + bias - jac[:3].T @ f_ext
    tau = jnp.clip(tau, -jnp.asarray(self.tau_max), jnp.asarray(self.tau_max))
    return tau, jnp.concatenate([f_ext, xd, xdd]).astype(jnp.float32)

  # ---------------------------------------------------------------- start states
  def start_target(self, u):
    """u (3,) in [-1, 1] (the hand's start jitter over its half-widths) -> the grip's start
    position, uniform over START_BOX (the part of the hand's start box the arm reaches)."""
    lo, hi = np.asarray(START_BOX, np.float32)
    return jnp.asarray(self.home) + (lo + hi) / 2 + u * (hi - lo) / 2

  def start_posture(self, u):
    """Joint angles (7,) with the grip at start_target(u), the hand world-aligned."""
    return self.ik(self.start_target(u), iters=START_IK_ITERS)

  # ---------------------------------------------------------------- inverse kinematics
  def ik(self, target, q0=None, iters: int = 60, damping: float = 1e-4):
    """Damped least-squares IK: joint angles (7,) putting the grip at target (3,) with the
    hand world-aligned, from q0 (default: the home posture), within the joint ranges;
    null space toward q0."""
    q0 = jnp.asarray(self.q_home if q0 is None else q0, jnp.float32)
    lo, hi = jnp.asarray(self.q_lo) + 1e-3, jnp.asarray(self.q_hi) - 1e-3

    def body(carry, _):
      q, target, q0 = carry
      p, rot = self.grip(q)
      err = jnp.concatenate([target - p, rotation_error(rot)])
      jac = self.jacobians(q, 0.0)[2]
      dq = jac.T @ spd_solve(jac @ jac.T + damping * jnp.eye(6), err)
      null = jnp.eye(7) - jac.T @ spd_solve(jac @ jac.T + 1e-6 * jnp.eye(6), jac)
      dq = dq + null @ (0.1 * (q0 - q))
      step = jnp.minimum(1.0, 0.3 / jnp.maximum(jnp.max(jnp.abs(dq)), 1e-9))
      return (jnp.clip(q + step * dq, lo, hi), target, q0), None

    (q, _, _), _ = jax.lax.scan(body, (q0, jnp.asarray(target, jnp.float32), q0), None, length=iters)
    return q


# ============================================================================ model
def compile_model(lab_asset: str, timing) -> mujoco.MjModel:
  """The lab with the Panda (build_xml) and its physics step. (qpos0 stays 0 for the arm:
  MuJoCo measures hinge angles from qpos0, and Arm's kinematics assume that.)"""
  with open(lab_asset) as f:
    m = mujoco.MjModel.from_xml_string(build_xml(f.read()))
  m.opt.timestep = timing.physics_dt
  return m


def home_posture(m: mujoco.MjModel, guess=None) -> np.ndarray:
  """The arm's home posture (7,) float64: the grip at the hand's home (the `hand_home`
  numeric build_xml stores: lab.xml's hand position), the hand world-aligned (host IK
  from HOME_GUESS)."""
  home = np.asarray(m.numeric("hand_home").data, np.float64)
  q, err = host_ik(m, home, HOME_GUESS if guess is None else guess)
  if err > 1e-6:
    raise RuntimeError(f"Panda home IK did not converge (error {err:.2e}); BASE_POS {BASE_POS} cannot reach {home}")
  return q


def arm_qpos_slice(m) -> slice:
  a = int(m.joint("joint1").qposadr[0])
  return slice(a, a + 7)


def host_ik(m: mujoco.MjModel, target, q0, iters: int = 200, posture=None) -> Tuple[np.ndarray, float]:
  """Float64 damped least-squares IK on the C model (grip at target, hand world-aligned),
  null space toward `posture` (default q0). Returns (q (7,), position + rotation error)."""
  d = mujoco.MjData(m)
  sl = arm_qpos_slice(m)
  dof = slice(int(m.joint("joint1").dofadr[0]), int(m.joint("joint1").dofadr[0]) + 7)
  lo, hi = m.jnt_range[m.joint("joint1").id : m.joint("joint1").id + 7].T
  site, hand = m.site("grip").id, m.body("hand").id
  q = np.array(q0, np.float64)
  posture = q.copy() if posture is None else np.asarray(posture, np.float64)
  jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
  err = np.inf
  for _ in range(iters):
    d.qpos[sl] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    rot = d.xmat[hand].reshape(3, 3)
    e = np.concatenate([np.asarray(target) - d.site_xpos[site], 0.5 * np.cross(rot.T, np.eye(3)).sum(0)])
    err = float(np.linalg.norm(e))
    if err < 1e-10:
      break
    mujoco.mj_jacSite(m, d, jp, jr, site)
    jac = np.concatenate([jp[:, dof], jr[:, dof]])
    inv = jac.T @ np.linalg.inv(jac @ jac.T + 1e-8 * np.eye(6))
    dq = inv @ e + (np.eye(7) - inv @ jac) @ (0.1 * (posture - q))
    q = np.clip(q + dq * min(1.0, 0.3 / max(np.abs(dq).max(), 1e-12)), lo, hi)
  return q, err


# ============================================================================ workspace
CLEAR = 0.12  # m, the experts' travel height above a target (experts.ControllerGains.clear)


def task_points(scene, thresholds) -> dict:
  """Where the grip must go in each manipulation: {subtask: (n, 3) float64 world points},
  from the scene's model (any robot): the grasp / contact points along each object's
  path from its start to its goal, and CLEAR above the start and the goal."""
  from envs.lab import tasks
  from envs.lab.experts import VIAL_GRASP_ABOVE

  m, th = scene.model, thresholds
  d = mujoco.MjData(m)
  up = np.array([0.0, 0.0, CLEAR])

  def site(name, **joints):
    d.qpos[:] = m.qpos0
    for j, v in joints.items():
      d.qpos[m.joint(j).qposadr[0]] = v
    mujoco.mj_kinematics(m, d)
    return np.array(d.site(name).xpos)

  fr = np.linspace(0.0, 1.0, 5)
  pull = np.array([site("drawer_handle", drawer=f * th.drawer_travel) for f in fr])
  rotate = np.array([site("door_handle", door=f * th.door_range) for f in fr])
  open_drawer = np.asarray(scene.drawer_axis) * th.drawer_travel
  cover0 = np.asarray(scene.drawer_closed) + open_drawer + scene.cover_rest_local + [0, 0, scene.cover_half_z]
  cover1 = np.asarray(tasks.cover_goal(scene), np.float64)
  handle_inside = np.asarray(scene.rack_inside) + scene.rack_handle_local
  rack_goal = np.asarray(tasks.rack_pad_goal(scene), np.float64)
  conveyor = np.asarray(tasks.conveyor_goal(scene), np.float64)
  vial0 = (np.asarray(scene.drawer_closed) + open_drawer + scene.vial_holder_local
           + [0, 0, scene.vial_half + VIAL_GRASP_ABOVE])
  vial1 = rack_goal - scene.rack_handle_local + scene.rack_hole_local + [0, 0, scene.vial_half + VIAL_GRASP_ABOVE]
  button = np.asarray(scene.button_rest_top, np.float64)
  return {
      1: np.concatenate([pull, pull[[0, -1]] + up]),
      2: np.array([cover0, cover0 + up, cover1, cover1 + up]),
      3: np.concatenate([rotate, rotate[[0, -1]] + up]),
      4: np.array([handle_inside, handle_inside + [0, -0.25, 0], rack_goal, rack_goal + up]),
      5: np.array([vial0, vial0 + up, vial1, vial1 + up]),
      6: np.array([rack_goal + f * (conveyor - rack_goal) for f in fr] + [conveyor + up]),
      7: np.array([button, button - [0, 0, th.button_travel], button + up]),
  }


def start_corners(arm) -> np.ndarray:
  """(9, 3): the START_BOX corners and its centre (world)."""
  u = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)] + [[0, 0, 0]], np.float32)
  return np.asarray(jax.vmap(arm.start_target)(jnp.asarray(u)), np.float64)


# ============================================================================ physics
def make_physics(scene, backend: str, nthread=None):
  """The lab's physics backends (physics.py) with the arm controller run before every
  physics step: ctrl = [3 hand-acceleration commands in [-1, 1], 2 finger commands]."""
  if backend == "mjx":
    return PandaMjxPhysics(scene)
  if backend == "mujoco":
    return PandaMujocoPhysics(scene, nthread=nthread)
  raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")


@struct.dataclass
class PandaPhysicsState(PhysicsState):
  """PhysicsState plus the arm controller's memory (Arm.CTL_SIZE,)."""

  ctl: jax.Array = None


def _ctl0():
  return jnp.zeros(Arm.CTL_SIZE, jnp.float32)


class PandaMjxPhysics(MjxPhysics):
  """MjxPhysics whose physics steps each start with the arm controller (Arm.torques)."""

  def init(self, qpos: jax.Array) -> PandaPhysicsState:
    s = super().init(qpos)
    return PandaPhysicsState(raw=s.raw, view=s.view, ctl=_ctl0())

  def step(self, state: PandaPhysicsState, ctrl: jax.Array) -> PandaPhysicsState:
    arm = self.scene.arm

    def body(carry, _):
      d, ctl = carry
      tau, ctl = arm.torques(d.qpos, d.qvel, ctrl[:3], ctl)
      d = d.replace(ctrl=jnp.concatenate([tau, ctrl[3:]]).astype(jnp.float32))
      return (mjx.step(self.model_no_sensors, d), ctl), None

    with precision_scope(self.matmul_precision):  # as MjxPhysics.step
      (d, ctl), _ = jax.lax.scan(body, (state.raw, state.ctl), None, length=self.substeps)
      d = sensors(self.model, d)  # the last step's sensors
    return PandaPhysicsState(raw=d, view=PhysicsView(d.qpos, d.qvel, d.sensordata), ctl=ctl)


class PandaMujocoPhysics(MujocoPhysics):
  """MujocoPhysics stepping one physics step per callback (mujoco.rollout, nstep=1), with
  the arm controller (Arm.torques, jitted JAX) in between: `substeps` callbacks per env
  step, each one for the whole vmapped batch."""

  def init(self, qpos: jax.Array) -> PandaPhysicsState:
    s = super().init(qpos)
    return PandaPhysicsState(raw=s.raw, view=s.view, ctl=_ctl0())

  def _host_step1(self, raw: np.ndarray, ctrl: np.ndarray):
    lead = raw.shape[:-1]
    states = np.ascontiguousarray(np.asarray(raw, np.uint32).reshape(-1, raw.shape[-1])).view(np.float64)
    ctrl = np.asarray(ctrl, np.float64).reshape(-1, 1, ctrl.shape[-1])
    with self._lock:
      out_state, out_sens = self._pool.rollout(self.model, self._datas, states, ctrl, nstep=1)
    raw, view = self._views(out_state[:, -1], out_sens[:, -1])
    return _reshape_out((raw, view), lead)

  def step(self, state: PandaPhysicsState, ctrl: jax.Array) -> PandaPhysicsState:
    arm = self.scene.arm

    def body(carry, _):
      raw, view, ctl = carry
      tau, ctl = arm.torques(view.qpos, view.qvel, ctrl[:3], ctl)
      full = jnp.concatenate([tau, ctrl[3:]]).astype(jnp.float32)
      raw, view = jax.pure_callback(self._host_step1, self._shapes, raw, full, vmap_method="broadcast_all")
      return (raw, view, ctl), None

    (raw, view, ctl), _ = jax.lax.scan(body, (state.raw, state.view, state.ctl), None, length=self.substeps)
    return PandaPhysicsState(raw=raw, view=view, ctl=ctl)
