"""Scripted experts for the seven manipulations and the long-horizon chain.

    from envs.lab.experts import scripted_policy
    policy = scripted_policy(env)              # env: a LabEnv (skill episodes or case=c)
    action = policy(state, rng)                # stateless form, (4,) action
    es = policy.init(state)                    # stateful form (recommended):
    action, es = policy.step(state, es, rng)   #   a small ExpertState threaded explicitly
    action, es, manip = policy.act(obs, es)    # the same on raw S, plus the manipulation

Both forms are pure JAX (jit, vmap; MJX and C MuJoCo backends alike) and read nothing but
`state.obs`, the noisy state S of observation.py, plus the scene's static map (where the
pads, the conveyor end, the drawer's and the door's axes are, the objects' sizes and
masses), which a human demonstrator also knows. No pipeline_state, no true positions, no
welding: the expert acts through the same 4-d action as a policy.

How it works
  1. Estimate (`estimate`): S gives every target relative to the gripper. Three targets
     are static (unpacking pad, rack pad, conveyor end), so their known world positions
     give the gripper's world position (noise averaged over three); every object's world
     position follows. From those: drawer opening, door angle, which manipulations are
     done (with tolerances widened by the noise level), and which object the hand holds
     (gripper closed, the pads touching it or standing at its width, the object between
     them). The stateful form filters this estimate (`filtered`): the gripper moves by its
     noise-free velocity, a held object (and what rests on it) moves with the gripper,
     others stay, and each position moves 0.3 of the way to its new measurement, that
     cuts the noise to ~0.42 of a single S (tolerances follow the remaining noise).
  2. Which manipulation: the one whose object the hand holds, else the first one of
     1..7 not done. The stateful form keeps that pointer monotone (ExpertState.pointer),
     so a noisy estimate of a finished manipulation cannot send the hand back to it, and
     remembers the manipulation the episode started with (ExpertState.start).
  3. A waypoint machine per manipulation, a reactive rule on the estimate (the phase
     is a function of S: holding or not, where the object is), gives a
     target point, a gripper command, a speed limit and a feed-forward acceleration
     (the weight of a carried object, the push of a button).
  4. A feedback controller drives the hand to the target: desired velocity
     kp * (target - grip) capped at vmax, and the acceleration reaching it in one
     decision given the hand's linear drag (config.LabControl).
  Skill episodes end with the return to the start ("home" in S, noise-free). Long-horizon
  episodes (LabEnv(case=c)) chain the manipulations and return home after the button.

Limits of the stateless form: it infers the episode's own manipulation from the scene,
so in a skill episode it returns home once the scene's next manipulation is not one of
env.subtasks (right for the chains (1, 3, 5, 7), (2, 4, 6) and single subtasks; with all
seven it would go on), and its "done" tests have no memory. Use the stateful form for
demonstrations and evaluation.

Push (6): the expert holds the rack's handle and slides the rack along the belt to the
conveyor end (feed-forward: the rack's sliding friction). A push with closed fingers on
the handle's end (tasks.PUSH_OFFSET) is laterally unstable: the rack yaws off the fingers
(0 of 20 episodes with a feedback push on S at 0.5 cm noise).
"""
from __future__ import annotations

import dataclasses
from typing import Optional, Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from flax import struct

from envs.lab import observation, tasks
from envs.lab.scene import RACK_HOLES_LOCAL

GRAVITY = 9.81
# Object indices of the estimate (the order of `Estimate.objects`).
DRAWER_HANDLE, COVER, DOOR_HANDLE, RACK_HANDLE, VIAL, BUTTON = range(6)
# The object each manipulation acts on.
MANIP_OBJECT = np.array([DRAWER_HANDLE, COVER, DOOR_HANDLE, RACK_HANDLE, VIAL, RACK_HANDLE, BUTTON])
VIAL_GRASP_ABOVE = 0.035  # m, the grip point this far above the vial's centre
# Long axis of each graspable object (drawer handle, cover, door handle, rack handle,
# vial): a held object may slide along it (half lengths: _Map.grasp_half_length).
GRASP_AXIS = np.array([[1, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 0], [0, 0, 1]], np.float32)
VIAL_SLIDE = 0.045  # m, how far the vial may slide down in the fingers and still count as held


@dataclasses.dataclass(frozen=True)
class ControllerGains:
  """Feedback controller and waypoint tolerances (metres, seconds)."""

  kp: float = 4.0  # 1/s: desired velocity per metre of position error
  kv: float = 5.0  # 1/s: velocity error correction (near dead-beat at 10 Hz with drag 7.5)
  v_travel: float = 0.35  # m/s free-hand travel
  v_carry: float = 0.2  # m/s carrying an object
  v_fine: float = 0.08  # m/s inserting, placing, turning
  clear: float = 0.12  # m above a target while still away from it
  funnel: float = 2.0  # allowed height above a target per metre of horizontal error
  close_tol: float = 0.006  # m, close the fingers within this of the grasp point (+ noise)
  keep_tol: float = 0.03  # m, keep them closed while the object stays this close
  filter_alpha: float = 0.3  # stateful form: weight of a new measurement (1 = no filtering)


@struct.dataclass
class ExpertState:
  """Memory of the stateful expert (both () int32).

  start: the manipulation (1..7) the episode started with (skill episodes return home
    when it is done); pointer: first manipulation not done yet, never decreasing
    (8 = all done); the rest: the filtered estimate (see ScriptedPolicy.filtered)."""

  start: jax.Array
  pointer: jax.Array
  grip: jax.Array  # (3,) filtered world position of the gripper
  vel: jax.Array  # (3,) gripper velocity at the last decision
  objects: jax.Array  # (6, 3) filtered object positions (Estimate.objects)
  hole: jax.Array  # (3,) filtered position of the designated hole (vial centre)


@struct.dataclass
class Estimate:
  """What the expert reads from S. Positions (3,) world, metres."""

  grip: jax.Array
  vel: jax.Array
  closed: jax.Array  # () commanded closed (latched)
  opening: jax.Array  # () finger opening 0..1
  force: jax.Array  # (2,) finger forces, 0..1
  objects: jax.Array  # (6, 3) drawer handle, cover, door handle, rack handle, vial, button top
  hole: jax.Array  # vial centre when it stands in the insertion hole
  holes: jax.Array  # (8, 3) vial centre in each hole
  home: jax.Array
  activated: jax.Array  # () button latched
  drawer_frac: jax.Array
  door_frac: jax.Array
  door_angle: jax.Array  # () handle angle about the hinge, world (rad)
  sigma: float = struct.field(pytree_node=False, default=0.0)  # m, noise left in a position


class _Map:
  """The scene's static map, read once from the compiled model (numpy)."""

  def __init__(self, env):
    s = env.scene
    m = s.model
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos0
    mujoco.mj_forward(m, d)
    self.static_names = ("unpacking_pad", "rack_pad", "conveyor_end")
    self.static_world = np.stack([np.asarray(tasks.cover_goal(s)), np.asarray(tasks.rack_pad_goal(s)),
                                  np.asarray(tasks.conveyor_goal(s))]).astype(np.float32)
    self.cover_goal, self.rack_goal, self.conveyor_goal = self.static_world
    self.drawer_handle_closed = np.array(d.site("drawer_handle").xpos, np.float32)
    self.drawer_axis = np.asarray(s.drawer_axis, np.float32)
    self.drawer_travel = env.thresholds.drawer_travel
    hinge_body = m.body("door")
    self.hinge = np.array(hinge_body.pos, np.float32)
    handle0 = np.array(d.site("door_handle").xpos, np.float32) - self.hinge
    self.door_radius = float(np.linalg.norm(handle0[:2]))
    self.door_angle0 = float(np.arctan2(handle0[1], handle0[0]))  # hinge axis is -z
    self.door_range = env.thresholds.door_range
    self.rack_inside_handle = (np.asarray(s.rack_inside) + np.asarray(s.rack_handle_local)).astype(np.float32)
    # vial centre in each hole, relative to the designated hole's (rack unrotated); the
    # expert inserts into the designated one (the scene's rack_hole site, S's "rack_hole")
    holes = np.concatenate([RACK_HOLES_LOCAL, np.zeros((8, 1), np.float32)], -1)
    self.holes_from_designated = (holes - np.asarray(s.rack_hole_local)[None] * [1, 1, 0]).astype(np.float32)
    self.insert_hole = int(np.argmin(np.linalg.norm(self.holes_from_designated[:, :2], axis=-1)))
    self.cabinet_top = s.cabinet_top
    self.rack_half_y = float(m.geom("rack_base").size[1])
    self.cabinet_top_y0 = float(m.geom("cabinet_top").pos[1] - m.geom("cabinet_top").size[1])
    self.vial_half = s.vial_half
    self.accel = s.control.accel_scale
    self.drag = s.control.drag
    w = lambda body: float(m.body(body).mass[0]) * GRAVITY / (s.hand_mass * s.control.accel_scale)
    self.ff_vial, self.ff_cover, self.ff_rack = w("vial"), w("cover"), w("rack")
    # sliding friction of the rack (with the vial) on the cabinet top / belt, as an action
    belt = [i for i in range(m.npair) if {m.pair_geom1[i], m.pair_geom2[i]} ==
            {m.geom("rack_base").id, m.geom("cabinet_top").id}]
    mu = float(m.pair_friction[belt[0], 0]) if belt else 1.0
    self.ff_rack_slide = mu * (self.ff_rack + self.ff_vial)
    self.pad_half = np.asarray(s.unpacking_pad_half, np.float32)
    self.pad_xy_tol = env.thresholds.pad_xy_tol
    # finger geometry: how far the pads reach from the grip point (open), and below it
    fx, fv = m.geom("finger_left_x"), m.geom("finger_left")
    finger_y = abs(float(m.body("finger_left").pos[1])) + s.finger_travel
    reach_x, reach_y, margin = float(fx.size[1] + fx.size[0]), finger_y + float(fx.size[0]), 0.01
    self.finger_below = float(fv.size[1] + fv.size[0])
    # closed fingers (pads at +-body offset) touch the button's sphere this far above its top
    r_b, r_f = float(m.geom("button").size[0]), float(fv.size[0])
    y_closed = abs(float(m.body("finger_left").pos[1]))
    self.button_touch = float(np.sqrt((r_b + r_f) ** 2 - y_closed ** 2) - r_b + fv.size[1])
    # finger-reach boxes around the objects the fingers can touch (half x, half y, top above
    # the object's observed point), read from the geoms: the hand rises above one before it
    # moves across it
    half, top = [], []
    for geom, site in (("drawer_handle", "drawer_handle"), ("cover", "cover"), ("door_handle", "door_handle"),
                       ("rack_handle", "rack_handle"), ("vial", "vial"), ("button", "button")):
      g = m.geom(geom)
      if g.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE:
        local = np.array([g.size[0], g.size[0], g.size[1] + g.size[0]])
      elif g.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE:
        local = np.full(3, g.size[0])
      else:
        local = np.array(g.size[:3])
      ext = np.abs(d.geom(geom).xmat.reshape(3, 3)) @ local  # world half extents
      half.append([ext[0] + reach_x + margin, ext[1] + reach_y + margin])
      top.append(d.geom(geom).xpos[2] + ext[2] - d.site(site).xpos[2])
    self.obstacle_half = np.array(half, np.float32)
    self.obstacle_top = np.array(top, np.float32)
    # finger opening (0..1) when closed on each graspable object (its half width across y)
    width = [float(m.geom("drawer_handle").size[0]), float(m.geom("cover").size[1]),
             float(m.geom("door_handle").size[0]), float(m.geom("rack_handle").size[0]),
             float(m.geom("vial").size[0])]
    self.grasp_opening = np.array([(w + r_f - y_closed) / s.finger_travel for w in width], np.float32)
    # half length along which a held bar may slide in the fingers (a pad's radius inside its end)
    bar = lambda name: float(m.geom(name).size[1])
    self.grasp_half_length = np.array([bar("drawer_handle"), float(m.geom("cover").size[0]) - 0.01,
                                       bar("door_handle"), bar("rack_handle"), VIAL_SLIDE], np.float32)


def _rel(obs, name):
  sl = observation.OBS_LAYOUT[name]
  v = obs[..., sl]
  return v[..., :1] * v[..., 1:4]


def _grasp_command(dist, near, est: Estimate, close_tol):
  """+1 open / -1 close: close when at the grasp point and slow; keep closed while the
  object stays between the fingers (`near`); reopen if the fingers shut on nothing."""
  slow = jnp.linalg.norm(est.vel) < 0.05
  shut_on_nothing = (est.opening < 0.04) & (jnp.max(est.force) < 0.05)
  keep = (est.closed > 0.5) & near & ~shut_on_nothing
  close = (est.closed < 0.5) & (dist < close_tol) & slow
  return jnp.where(keep | close, -1.0, 1.0)


class ScriptedPolicy:
  """See the module docstring. `policy(state, rng)`, `policy.init(state)`,
  `policy.step(state, expert_state, rng)`; `policy.act(obs, expert_state)` for raw S."""

  def __init__(self, env, gains: ControllerGains = ControllerGains()):
    self.env = env
    self.g = gains
    self.map = _Map(env)
    self.long_horizon = bool(env.long_horizon)
    self.subtasks = None if self.long_horizon else tuple(env.subtasks)
    # noise-aware tolerances: sigma of one noisy coordinate, and of an object-to-object error
    self.sigma = env.noise_cm / 100.0 / 3.0

  # ---------------------------------------------------------------- estimation
  def estimate(self, obs: jax.Array) -> Estimate:
    mp = self.map
    static_rel = jnp.stack([_rel(obs, n) for n in mp.static_names])
    grip = jnp.mean(jnp.asarray(mp.static_world) - static_rel, axis=0)
    lay = observation.OBS_LAYOUT
    names = ("drawer_handle", "cover", "door_handle", "rack", "vial", "button")
    objects = grip[None] + jnp.stack([_rel(obs, n) for n in names])
    hole_designated = grip + _rel(obs, "rack_hole")
    return self._derive(obs, grip, objects, hole_designated, self.sigma)

  def _derive(self, obs, grip, objects, hole_designated, sigma) -> Estimate:
    """The Estimate from world positions of the gripper, the objects and the hole."""
    mp = self.map
    lay = observation.OBS_LAYOUT
    holes = hole_designated[None] + jnp.asarray(mp.holes_from_designated)
    drawer_q = jnp.dot(objects[DRAWER_HANDLE] - jnp.asarray(mp.drawer_handle_closed), jnp.asarray(mp.drawer_axis))
    dh = objects[DOOR_HANDLE, :2] - jnp.asarray(mp.hinge[:2])
    angle = jnp.arctan2(dh[1], dh[0])
    return Estimate(
        grip=grip, vel=obs[lay["grip_vel"]], closed=obs[lay["grip_closed"]][0],
        opening=obs[lay["grip_opening"]][0], force=obs[lay["finger_force"]],
        objects=objects, hole=holes[mp.insert_hole], holes=holes,
        home=grip + _rel(obs, "home"), activated=obs[lay["button_activated"]][0],
        drawer_frac=drawer_q / mp.drawer_travel,
        door_frac=(mp.door_angle0 - angle) / mp.door_range, door_angle=angle, sigma=sigma,
    )

  def filtered(self, obs: jax.Array, es: ExpertState) -> Estimate:
    """Estimate from S fused with the previous one (stateful form): the gripper moves by
    its (noise-free) velocity, an object moves with the gripper while held (and what rests
    on it: the vial and cover in a pulled drawer, the vial in a carried rack), others stay;
    each position then moves a fraction `filter_alpha` toward its new measurement."""
    meas = self.estimate(obs)
    a = self.g.filter_alpha
    grip = es.grip + 0.5 * (es.vel + meas.vel) * self.env.control_dt
    shift = grip - es.grip
    # the filter's stationary noise: a / (2 - a) of the measurement variance
    sigma = self.sigma * float(np.sqrt(a / (2.0 - a)))
    prev = self._derive(obs, es.grip, es.objects, es.hole, sigma)
    holding, _ = self._held(prev, self.done_flags(prev))
    near, across = self._between_fingers(prev)
    held = holding & near & (across <= jnp.min(jnp.where(near, across, jnp.inf)))
    held = jnp.concatenate([held, jnp.zeros(1, bool)])  # (6,) the button is never held
    vial_in_rack = self.done_flags(prev)[4]
    moves = held | (held[DRAWER_HANDLE] & (jnp.arange(6) == COVER)) | (
        (held[DRAWER_HANDLE] | (held[RACK_HANDLE] & vial_in_rack)) & (jnp.arange(6) == VIAL))
    objects = es.objects + moves[:, None] * shift[None]
    hole = es.hole + held[RACK_HANDLE] * shift
    blend = lambda pred, m: pred + a * (m - pred)
    hole_meas = meas.hole - jnp.asarray(self.map.holes_from_designated)[self.map.insert_hole]
    return self._derive(obs, blend(grip, meas.grip), blend(objects, meas.objects), blend(hole, hole_meas), sigma)

  def _tol(self, base):
    """A tolerance widened by the noise of an object-to-object difference (3 sigma)."""
    return base + 3.0 * np.sqrt(2.0) * self.sigma

  def done_flags(self, est: Estimate) -> jax.Array:
    """(7,) bool: manipulation l looks done in the sequence sense (lenient tolerances)."""
    mp = self.map
    o = est.objects
    cover_d = jnp.abs(o[COVER] - jnp.asarray(mp.cover_goal))
    cover_on_pad = jnp.all(cover_d[:2] <= jnp.asarray(mp.pad_half) + self._tol(0.005)) & (cover_d[2] < self._tol(0.012))
    r = o[RACK_HANDLE]
    rack_placed = (jnp.abs(r[2] - mp.rack_goal[2]) < self._tol(0.012)) & (
        jnp.abs(r[1] - mp.rack_goal[1]) < mp.pad_xy_tol + self._tol(0.01)) & (
        r[0] > mp.rack_goal[0] - mp.pad_xy_tol - self._tol(0.01)) & (
        r[0] < mp.conveyor_goal[0] + mp.pad_xy_tol + self._tol(0.01))
    vial_hole = jnp.min(jnp.linalg.norm(est.holes[:, :2] - o[VIAL, None, :2], axis=-1))
    vial_z = jnp.min(jnp.abs(est.holes[:, 2] - o[VIAL, 2]))
    vial_in_rack = (vial_hole < self._tol(0.012)) & (vial_z < self._tol(0.012))
    at_conveyor = rack_placed & (jnp.linalg.norm(r[:2] - mp.conveyor_goal[:2]) < self._tol(0.03))
    return jnp.stack([est.drawer_frac >= 0.85, cover_on_pad, est.door_frac >= 0.7, rack_placed,
                      vial_in_rack, at_conveyor, est.activated > 0.5])

  def _first_not_done(self, done):
    idx = jnp.arange(1, 8, dtype=jnp.int32)
    return jnp.min(jnp.where(done, 8, idx)).astype(jnp.int32)

  def _grasp_points(self, est: Estimate):
    """(5, 3) where the grip point goes to grasp drawer handle, cover, door handle, rack
    handle, vial."""
    return est.objects.at[VIAL].add(jnp.array([0.0, 0.0, VIAL_GRASP_ABOVE]))[:BUTTON]

  def _between_fingers(self, est: Estimate):
    """(5,) bool: the object can be between the fingers: off the grip point by less than
    keep_tol across its long axis and by less than its half length along it (a grasp may
    slide along a bar)."""
    d = self._grasp_points(est) - est.grip[None]
    axis = jnp.asarray(GRASP_AXIS)
    along = jnp.abs(jnp.sum(d * axis, -1))
    across = jnp.linalg.norm(d - jnp.sum(d * axis, -1, keepdims=True) * axis, axis=-1)
    return (across < self.g.keep_tol) & (along < jnp.asarray(self.map.grasp_half_length)), across

  def _held(self, est: Estimate, done):
    """(holding, manipulation of the held object)."""
    near, across = self._between_fingers(est)
    which = jnp.argmin(jnp.where(near, across, jnp.inf))
    # in contact: the pads feel it, or they stopped at the object's width (the touch
    # sensors can read 0 for a decision while a grasp slides)
    at_width = est.opening < jnp.asarray(self.map.grasp_opening)[which] + 0.08
    holding = (est.closed > 0.5) & ((jnp.max(est.force) > 0.15) | at_width) & (est.opening > 0.03) & jnp.any(near)
    manip = jnp.array([1, 2, 3, 4, 5], jnp.int32)[which]
    manip = jnp.where((manip == 4) & done[4], 6, manip)  # the rack with the vial in it: Push
    return holding, manip

  # ---------------------------------------------------------------- public API
  def init(self, state: State) -> ExpertState:
    """The expert's memory at an episode start (reads state.obs only)."""
    return self.init_obs(state.obs)

  def init_obs(self, obs: jax.Array) -> ExpertState:
    est = self.estimate(obs)
    p = self._first_not_done(self.done_flags(est))
    hole = est.hole - jnp.asarray(self.map.holes_from_designated)[self.map.insert_hole]
    return ExpertState(start=p, pointer=p, grip=est.grip, vel=est.vel, objects=est.objects, hole=hole)

  def __call__(self, state: State, rng: Optional[jax.Array] = None) -> jax.Array:
    """Stateless form: the manipulation is inferred from S alone (see module docstring).
    rng is accepted for the policy interface; the expert is deterministic."""
    est = self.estimate(state.obs)
    done = self.done_flags(est)
    pointer = self._first_not_done(done)
    if self.long_horizon:
      returning = pointer >= 8
    else:
      returning = ~jnp.any(pointer == jnp.asarray(self.subtasks))
    return self._act(est, done, pointer, returning)[0]

  def step(self, state: State, es: ExpertState, rng: Optional[jax.Array] = None
           ) -> Tuple[jax.Array, ExpertState]:
    action, es, _ = self.act(state.obs, es)
    return action, es

  def act(self, obs: jax.Array, es: ExpertState) -> Tuple[jax.Array, ExpertState, jax.Array]:
    """obs (OBS_SIZE,) -> action (4,), next ExpertState, manipulation acted on (1..7,
    the last one during a return home)."""
    est = self.filtered(obs, es)
    done = self.done_flags(est)
    pointer = jnp.maximum(es.pointer, self._first_not_done(done))
    returning = (pointer >= 8) if self.long_horizon else (pointer != es.start)
    action, manip = self._act(est, done, pointer, returning)
    manip = jnp.where(returning & (pointer >= 8), 7, jnp.where(returning, es.start, manip))
    hole = est.hole - jnp.asarray(self.map.holes_from_designated)[self.map.insert_hole]
    es = es.replace(pointer=pointer, grip=est.grip, vel=est.vel, objects=est.objects, hole=hole)
    return action, es, manip

  # ---------------------------------------------------------------- control
  def _act(self, est: Estimate, done, pointer, returning):
    g, mp = self.g, self.map
    holding, held_manip = self._held(est, done)
    manip = jnp.where(holding, held_manip, pointer)
    returning = (returning & ~holding) | (manip >= 8)  # a held object is finished first
    plans = [self._pull(est, holding & (held_manip == 1)),
             self._pick_drop(est, holding & (held_manip == 2)),
             self._rotate_open(est, holding & (held_manip == 3)),
             self._pick_place(est, holding & (held_manip == 4)),
             self._pick_insert(est, holding & (held_manip == 5)),
             self._push(est, holding & (held_manip == 6)),
             self._button(est),
             self._return(est)]
    target, grip_cmd, vmax, ff = [jnp.stack(x) for x in zip(*plans)]
    i = jnp.where(returning, 7, jnp.clip(manip - 1, 0, 6))
    target, grip_cmd, vmax, ff = target[i], grip_cmd[i], vmax[i], ff[i]

    # free hand: rise above any touchable object in the way (not the one it goes for)
    free = ~holding
    target_obj = jnp.where(returning, -1, jnp.asarray(MANIP_OBJECT)[jnp.clip(manip - 1, 0, 6)])
    target = jnp.where(free, self._clear_obstacles(est, target, target_obj, done), target)
    # after the vial went into the rack, back off along -x before rising (the rack's
    # handle is next to the fingers)
    v = est.objects[VIAL]
    near_vial = (jnp.abs(est.grip[0] - v[0]) < 0.035) & (jnp.abs(est.grip[1] - v[1]) < 0.05) & (
        est.grip[2] < v[2] + mp.vial_half + 0.02)
    retreat = free & done[4] & near_vial & (manip != 5)
    target = jnp.where(retreat, jnp.array([v[0] - 0.06, est.grip[1], est.grip[2]]), target)
    # let the fingers open before moving away from what they held
    opening = free & (grip_cmd > 0) & (est.opening < 0.7) & (est.closed < 0.5)
    target = jnp.where(opening, est.grip, target)

    accel = self._servo(est, target, vmax) + ff
    action = jnp.concatenate([jnp.clip(accel, -1.0, 1.0), grip_cmd[None]]).astype(jnp.float32)
    return action, jnp.clip(manip, 1, 7).astype(jnp.int32)

  def _servo(self, est: Estimate, target, vmax):
    g, mp = self.g, self.map
    v_des = g.kp * (target - est.grip)
    speed = jnp.linalg.norm(v_des)
    v_des = v_des * jnp.minimum(1.0, vmax / jnp.maximum(speed, 1e-6))
    return (mp.drag * v_des + g.kv * (v_des - est.vel)) / mp.accel

  def _approach(self, est: Estimate, goal, clear=None):
    """Target on a funnel above `goal`: travel `clear` above it, descend as the horizontal
    error shrinks; rise vertically first when below the funnel and still away."""
    g = self.g
    clear = g.clear if clear is None else clear
    xy = jnp.linalg.norm(goal[:2] - est.grip[:2])
    z = goal[2] + jnp.clip(g.funnel * (xy - 0.004), 0.0, clear)
    below = (est.grip[2] < z - 0.03) & (xy > 0.03)
    return jnp.where(below, jnp.array([est.grip[0], est.grip[1], z]), jnp.array([goal[0], goal[1], z]))

  def _clear_obstacles(self, est: Estimate, target, target_obj, done):
    mp = self.map
    o = est.objects
    d = jnp.abs(o[:, :2] - est.grip[None, :2])
    inside = jnp.all(d < jnp.asarray(mp.obstacle_half), axis=-1)
    top = o[:, 2] + jnp.asarray(mp.obstacle_top)
    low = est.grip[2] - mp.finger_below < top + 0.01
    # the vial standing in the rack is handled by the retreat rule
    relevant = (jnp.arange(6) != target_obj) & ~((jnp.arange(6) == VIAL) & done[4])
    blocked = inside & low & relevant
    rise_z = jnp.max(jnp.where(blocked, top + mp.finger_below + 0.03, -jnp.inf))
    moving_away = jnp.linalg.norm(target[:2] - est.grip[:2]) > 0.02
    rise = jnp.any(blocked) & moving_away
    return jnp.where(rise, jnp.array([est.grip[0], est.grip[1], rise_z]), target)

  def _hold(self, est):
    return est.grip

  # Each plan: (target (3,), gripper command (), vmax (), feed-forward acceleration (3,)).
  def _grasp_plan(self, est, obj):
    """Approach object `obj` (index < BUTTON) on the funnel and close on it."""
    g = self.g
    point = self._grasp_points(est)[obj]
    dist = jnp.linalg.norm(point - est.grip)
    cmd = _grasp_command(dist, self._between_fingers(est)[0][obj], est, g.close_tol + 1.5 * est.sigma)
    target = self._approach(est, point)
    vmax = jnp.where(dist < 0.05, g.v_fine, g.v_travel)
    return target, cmd, vmax, jnp.zeros(3)

  def _pull(self, est, holding):
    mp, g = self.map, self.g
    h = est.objects[DRAWER_HANDLE]
    approach = self._grasp_plan(est, DRAWER_HANDLE)
    finished = est.drawer_frac >= 0.985
    # pull along the drawer axis to 3 cm beyond full travel (the joint limit stops it)
    open_point = jnp.asarray(mp.drawer_handle_closed) + jnp.asarray(mp.drawer_axis) * (mp.drawer_travel + 0.03)
    pull_target = jnp.array([h[0], open_point[1], h[2]])
    target = jnp.where(finished, est.grip, pull_target)
    cmd = jnp.where(finished, 1.0, -1.0)
    plan = (target, cmd, jnp.float32(0.15), jnp.zeros(3))
    return _select(holding, plan, approach)

  def _pick_drop(self, est, holding):
    mp, g = self.map, self.g
    c = est.objects[COVER]
    approach = self._grasp_plan(est, COVER)
    goal = jnp.asarray(mp.cover_goal)
    carry_z = goal[2] + 0.05
    xy = jnp.linalg.norm(goal[:2] - c[:2])
    lift = (xy > 0.03) & (c[2] < carry_z - 0.02)
    z = goal[2] + 0.004 + jnp.clip(3.0 * (xy - 0.006), 0.0, carry_z - goal[2])
    obj_target = jnp.where(lift, jnp.array([c[0], c[1], carry_z]), jnp.array([goal[0], goal[1], z]))
    finished = (jnp.abs(c[2] - goal[2]) < 0.008 + est.sigma) & (xy < 0.015)
    target = jnp.where(finished, est.grip, est.grip + obj_target - c)
    vmax = jnp.where(xy < 0.05, g.v_fine, g.v_carry)
    plan = (target, jnp.where(finished, 1.0, -1.0), vmax, jnp.array([0.0, 0.0, mp.ff_cover]))
    return _select(holding, plan, approach)

  def _rotate_open(self, est, holding):
    mp, g = self.map, self.g
    h = est.objects[DOOR_HANDLE]
    approach = self._grasp_plan(est, DOOR_HANDLE)
    finished = est.door_frac >= 0.94
    ahead = est.door_angle - 0.2  # the door opens as the handle angle decreases (hinge axis -z)
    arc = jnp.asarray(mp.hinge[:2]) + mp.door_radius * jnp.array([jnp.cos(ahead), jnp.sin(ahead)])
    turn = jnp.array([arc[0], arc[1], h[2]])
    target = jnp.where(finished, est.grip, est.grip + turn - h)
    plan = (target, jnp.where(finished, 1.0, -1.0), jnp.float32(0.15), jnp.zeros(3))
    return _select(holding, plan, approach)

  def _pick_place(self, est, holding):
    mp, g = self.map, self.g
    r = est.objects[RACK_HANDLE]
    approach = self._grasp_plan(est, RACK_HANDLE)
    goal = jnp.asarray(mp.rack_goal)
    z_high = goal[2] + 0.03
    inside_z = mp.rack_inside_handle[2]
    # the rack's base must leave the cabinet-top footprint (in y) before it rises past it
    y_out = mp.cabinet_top_y0 - mp.rack_half_y - 0.015
    xy = jnp.linalg.norm(goal[:2] - r[:2])
    below_top = r[2] < goal[2] - 0.01
    inside = below_top & (r[1] > y_out)
    lift_low = jnp.array([r[0], r[1], inside_z + 0.02])
    out = jnp.array([r[0], y_out - 0.02, inside_z + 0.02])
    z = goal[2] + 0.003 + jnp.clip(3.0 * (xy - 0.006), 0.0, z_high - goal[2])
    over = jnp.array([goal[0], goal[1], z])
    rise = jnp.array([r[0], r[1], z_high])
    obj_target = jnp.where(
        inside, jnp.where(r[2] < inside_z + 0.012, lift_low, out),
        jnp.where((r[2] < z_high - 0.015) & (xy > 0.02), rise, over))
    finished = (jnp.abs(r[2] - goal[2]) < 0.008 + est.sigma) & (xy < 0.012 + est.sigma)
    target = jnp.where(finished, est.grip, est.grip + obj_target - r)
    vmax = jnp.where(xy < 0.05, g.v_fine, g.v_carry)
    plan = (target, jnp.where(finished, 1.0, -1.0), vmax, jnp.array([0.0, 0.0, mp.ff_rack]))
    return _select(holding, plan, approach)

  def _pick_insert(self, est, holding):
    mp, g = self.map, self.g
    v = est.objects[VIAL]
    approach = self._grasp_plan(est, VIAL)
    hole = est.hole
    carry_z = hole[2] + 0.12  # vial bottom 2 cm above the rack's bars
    e = hole[:2] - v[:2]
    xy = jnp.linalg.norm(e)
    lift = (xy > 0.02) & (v[2] < carry_z - 0.015)
    # depth allowed by the alignment: x is the tight axis of a hole (6.5 mm clearance), y 14.5 mm
    align = jnp.maximum(jnp.abs(e[0]), jnp.abs(e[1]) / 2.0)
    z = hole[2] + 0.003 + jnp.clip(25.0 * (align - 0.002 - est.sigma), 0.0, carry_z - hole[2])
    obj_target = jnp.where(lift, jnp.array([v[0], v[1], carry_z]), jnp.array([hole[0], hole[1], z]))
    finished = (v[2] - hole[2] < 0.012 + est.sigma) & (xy < 0.012 + est.sigma)
    target = jnp.where(finished, est.grip, est.grip + obj_target - v)
    vmax = jnp.where(xy < 0.03, g.v_fine, g.v_carry)
    plan = (target, jnp.where(finished, 1.0, -1.0), vmax, jnp.array([0.0, 0.0, mp.ff_vial]))
    return _select(holding, plan, approach)

  def _push(self, est, holding):
    """Hold the rack's handle and slide the rack along the belt to the conveyor end."""
    mp, g = self.map, self.g
    r = est.objects[RACK_HANDLE]
    approach = self._grasp_plan(est, RACK_HANDLE)
    goal = jnp.asarray(mp.conveyor_goal)
    xy = jnp.linalg.norm(goal[:2] - r[:2])
    # finished once at the goal with the hand at rest (a grasp can slip along the handle
    # while the rack slides: the estimate, which moves the rack with the hand, needs the
    # measurements of a few still decisions to catch up)
    finished = (xy < 0.004 + est.sigma) & (jnp.linalg.norm(est.vel) < 0.01)
    obj_target = jnp.array([goal[0] + 0.004, goal[1], goal[2]])
    target = jnp.where(finished, est.grip, est.grip + obj_target - r)
    vmax = jnp.where(xy < 0.03, 0.05, 0.12)
    # feed-forward: the rack's sliding friction, along the way to the goal, fading out in
    # the last 5 mm so that the rack stops there
    e = goal[:2] - r[:2]
    push = mp.ff_rack_slide * jnp.clip(xy / 0.005, 0.0, 1.0) * e / jnp.maximum(xy, 1e-6)
    ff = jnp.where(finished, jnp.zeros(3), jnp.array([push[0], push[1], 0.0]))
    plan = (target, jnp.where(finished, 1.0, -1.0), vmax, ff)
    return _select(holding, plan, approach)

  def _button(self, est):
    """Press the button with closed fingers (closed once near it, so that they never
    drag anything along on the way)."""
    g = self.g
    b = est.objects[BUTTON]
    touch = b + jnp.array([0.0, 0.0, self.map.button_touch + 0.005])
    xy = jnp.linalg.norm(b[:2] - est.grip[:2])
    pressing = (xy < 0.008 + 1.5 * est.sigma) & (est.grip[2] < touch[2] + 0.015)
    target = jnp.where(pressing, jnp.array([b[0], b[1], est.grip[2]]), self._approach(est, touch))
    ff = jnp.where(pressing, jnp.array([0.0, 0.0, -0.8]), jnp.zeros(3))
    near = jnp.linalg.norm(touch - est.grip) < 0.08
    vmax = jnp.where(near, g.v_fine, g.v_travel)
    return target, jnp.where(near, -1.0, 1.0), vmax, ff

  def _return(self, est):
    return est.home, jnp.float32(1.0), jnp.float32(self.g.v_travel), jnp.zeros(3)


def _select(pred, a, b):
  return tuple(jnp.where(pred, x, y) for x, y in zip(a, b))


def scripted_policy(env, gains: ControllerGains = ControllerGains()) -> ScriptedPolicy:
  """The scripted expert for a LabEnv (skill episodes or the long horizon); see module doc."""
  return ScriptedPolicy(env, gains)
