"""The MJCF scene (assets/lab.xml) and the indices / geometry the task code reads from it.

Everything task code needs about the scene lives in one frozen `Scene`: qpos / qvel
addresses, sensor slices, static target positions and the local offsets used to build
start states. Values are read from the compiled model, never retyped here.
"""
from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any, Optional

import mujoco
import numpy as np

from envs.lab.config import ROBOTS, LabControl, LabTiming

ASSET = os.path.join(os.path.dirname(__file__), "assets", "lab.xml")

# Rack holes (rack body frame): 2 rows of 4, 57 mm pitch in a row (x), 73 mm between rows (y).
HOLE_PITCH_X = 0.057
HOLE_PITCH_Y = 0.073
RACK_HOLES_LOCAL = np.array(
    [[(i - 1.5) * HOLE_PITCH_X, (j - 0.5) * HOLE_PITCH_Y] for j in range(2) for i in range(4)],
    dtype=np.float32,
)  # (8, 2)
HOLE_HALF_CLEAR = np.array([HOLE_PITCH_X / 2 - 0.01, HOLE_PITCH_Y / 2 - 0.01], np.float32)  # bar r=1 cm

SENSORS = ("grip", "drawer_handle", "door_handle", "rack_handle", "rack_hole", "vial_bottom", "button")


@dataclasses.dataclass(frozen=True)
class Scene:
  """The compiled model plus the constants task code uses. Arrays are float32 numpy."""

  model: mujoco.MjModel
  qpos0: np.ndarray  # (nq,) model's default configuration
  # qpos addresses
  q_drawer: int
  q_door: int
  q_button: int
  q_vial: int  # 7: pos, quat
  q_cover: int
  q_rack: int
  q_hand: int  # 3: x, y, z offsets from home
  q_fingers: int  # 2: left, right opening (0 closed .. 0.0175 open)
  # qvel addresses
  v_vial: int
  v_cover: int
  v_rack: int
  v_hand: int
  # sensordata slices: name -> (start, stop)
  sensor: dict
  # static positions (world)
  home: np.ndarray  # gripper home (hand joints at 0)
  unpacking_pad: np.ndarray  # centre of the pad surface on the machine top
  unpacking_pad_half: np.ndarray  # (2,) half extent of the pad in x, y
  rack_pad: np.ndarray  # centre of the rack pad surface on the cabinet top
  conveyor_end: np.ndarray  # where the rack's centre ends after the push (surface height)
  drawer_closed: np.ndarray  # drawer body position at qpos 0
  drawer_axis: np.ndarray  # unit vector the drawer opens along
  vial_holder_local: np.ndarray  # vial axis foot in drawer frame
  cover_rest_local: np.ndarray  # cover bottom centre in drawer frame
  cabinet_floor_top: float
  cabinet_top: float  # top surface height (cabinet top and conveyor)
  rack_inside: np.ndarray  # rack body position inside the cabinet (nominal)
  rack_base_half_z: float
  rack_handle_local: np.ndarray
  rack_hole_local: np.ndarray  # designated target hole (bottom centre), rack frame
  vial_half: float  # half height of the vial (body origin to its bottom)
  cover_half_z: float
  button_rest_top: np.ndarray  # button top at rest
  finger_travel: float
  hand_mass: float
  timing: LabTiming
  control: LabControl
  # robot="panda" (envs/lab/panda.py): q_hand and v_hand are None, the arm's 7 joints are
  # at q_arm / v_arm and `arm` (panda.Arm) holds its kinematics and controller
  robot: str = "hand"
  q_arm: Optional[int] = None
  v_arm: Optional[int] = None
  arm: Any = None

  @property
  def push_distance(self) -> float:
    """Initial rack-to-conveyor-end distance when the rack sits on its pad (0.30 m)."""
    return float(np.linalg.norm(self.conveyor_end[:2] - self.rack_pad[:2]))

  @property
  def substeps(self) -> int:
    return self.timing.substeps


def _site(m, name):
  return np.array(m.site(name).pos, np.float64)


@functools.lru_cache(maxsize=8)
def load_scene(timing: LabTiming = LabTiming(), control: LabControl = LabControl(),
               robot: str = "hand") -> Scene:
  """Compiles assets/lab.xml with the given timing/control and collects its constants.
  robot: "hand" (the floating hand) or "panda" (the hand on a Panda arm, envs/lab/panda.py)."""
  panda = None
  if robot == "panda":
    from envs.lab import panda
    m = panda.compile_model(ASSET, timing)
  elif robot == "hand":
    m = mujoco.MjModel.from_xml_path(ASSET)
    m.opt.timestep = timing.physics_dt
  else:
    raise ValueError(f"unknown robot {robot!r}; valid robots: {', '.join(ROBOTS)}")
  hand = m.body("hand").id
  hand_mass = float(m.body_subtreemass[hand])
  # ROMAN: force = action x mass (ours: x accel_scale), linear drag 7.5 -> damping = drag x mass
  # (the Panda realises the same motion with its controller instead, panda.Arm.torques)
  if panda is None:
    for axis in "xyz":
      m.actuator_gear[m.actuator(f"hand_{axis}").id, 0] = hand_mass * control.accel_scale
      m.dof_damping[m.joint(f"hand_{axis}").dofadr[0]] = hand_mass * control.drag
  for side in ("left", "right"):
    m.actuator_gear[m.actuator(f"finger_{side}").id, 0] = control.grip_force

  d = mujoco.MjData(m)
  if panda is not None:  # the arm in its home posture: the grip at the hand's home
    q_home = panda.home_posture(m)
    d.qpos[panda.arm_qpos_slice(m)] = q_home
  mujoco.mj_forward(m, d)
  jq = lambda n: int(m.joint(n).qposadr[0])
  jv = lambda n: int(m.joint(n).dofadr[0])
  sensor = {}
  for name in SENSORS + ("finger_left", "finger_right") + (() if panda is None else ("grip_vel",)):
    s = m.sensor(name)
    sensor[name] = (int(s.adr[0]), int(s.adr[0] + s.dim[0]))

  drawer_body = m.body("drawer")
  rack_body = m.body("rack")
  cover_geom = m.geom("cover")
  base_geom = m.geom("rack_base")
  pad = m.site("unpacking_pad")
  return Scene(
      model=m,
      qpos0=np.array(m.qpos0, np.float32),
      q_drawer=jq("drawer"), q_door=jq("door"), q_button=jq("button"), q_vial=jq("vial"),
      q_cover=jq("cover"), q_rack=jq("rack"), q_fingers=jq("finger_left"),
      q_hand=jq("hand_x") if panda is None else None,
      v_vial=jv("vial"), v_cover=jv("cover"), v_rack=jv("rack"),
      v_hand=jv("hand_x") if panda is None else None,
      sensor=sensor,
      home=np.array(d.site("grip").xpos, np.float32),
      unpacking_pad=(_site(m, "unpacking_pad") - [0, 0, pad.size[2]]).astype(np.float32),
      unpacking_pad_half=np.array(pad.size[:2], np.float32),
      rack_pad=(_site(m, "rack_pad") - [0, 0, m.site("rack_pad").size[2]]).astype(np.float32),
      conveyor_end=np.array([*_site(m, "conveyor_end")[:2], _site(m, "rack_pad")[2] - m.site("rack_pad").size[2]], np.float32),
      drawer_closed=np.array(drawer_body.pos, np.float32),
      drawer_axis=np.array(m.jnt_axis[m.joint("drawer").id], np.float32),
      vial_holder_local=_site(m, "vial_holder").astype(np.float32),
      cover_rest_local=_site(m, "cover_rest").astype(np.float32),
      cabinet_floor_top=float(m.geom("cabinet_floor").pos[2] + m.geom("cabinet_floor").size[2]),
      cabinet_top=float(m.geom("cabinet_top").pos[2] + m.geom("cabinet_top").size[2]),
      rack_inside=np.array(rack_body.pos, np.float32),
      rack_base_half_z=float(base_geom.size[2]),
      rack_handle_local=_site(m, "rack_handle").astype(np.float32),
      rack_hole_local=_site(m, "rack_hole").astype(np.float32),
      vial_half=float(-m.site("vial_bottom").pos[2]),
      cover_half_z=float(cover_geom.size[2]),
      button_rest_top=np.array(d.site("button").xpos, np.float32),
      finger_travel=float(m.jnt_range[m.joint("finger_left").id, 1]),
      hand_mass=hand_mass,
      timing=timing,
      control=control,
      robot=robot,
      q_arm=None if panda is None else jq("joint1"),
      v_arm=None if panda is None else jv("joint1"),
      arm=None if panda is None else panda.Arm(m, control, timing, q_home),
  )
