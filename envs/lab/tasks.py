"""The seven manipulations: what the scene looks like (facts), success predicates,
progress terms and ROMAN-style shaped rewards, all written against a `PhysicsView`.

Subtasks are numbered 1..7 as in the facts file:
  1 Pull, 2 Pick & Drop (unbox), 3 Rotate Open, 4 Pick & Place, 5 Pick & Insert, 6 Push,
  7 Button.
Functions are pure and shape-static; per-subtask choices are made with array indexing so
the same code serves a vmapped batch of mixed subtasks.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from envs.lab.config import LabThresholds
from envs.lab.physics import PhysicsView
from envs.lab.scene import HOLE_HALF_CLEAR, RACK_HOLES_LOCAL, Scene

SUBTASKS = (1, 2, 3, 4, 5, 6, 7)
SUBTASK_NAMES = {1: "pull", 2: "pick_drop", 3: "rotate_open", 4: "pick_place",
                 5: "pick_insert", 6: "push", 7: "button"}
# Where the hand pushes the rack from in Push, relative to the handle's centre: just behind
# the handle's -x end (the fingers push the handle; no other part of the rack touches them).
PUSH_OFFSET = (-0.07, 0.0, 0.0)


def quat_rotate(q: jax.Array, v: jax.Array) -> jax.Array:
  """Rotates v (..., 3) by unit quaternion q (..., 4) in MuJoCo's (w, x, y, z) order."""
  w, u = q[..., :1], q[..., 1:]
  t = 2.0 * jnp.cross(u, v)
  return v + w * t + jnp.cross(u, t)


@struct.dataclass
class Facts:
  """Scene quantities of one world (true, noise-free). Positions (3,) in metres."""

  grip: jax.Array
  grip_vel: jax.Array
  finger_open: jax.Array  # () 0 closed .. 1 open
  finger_force: jax.Array  # (2,) normal force / grip force, clipped to [0, 1]
  drawer_frac: jax.Array  # () 0..1 of 0.30 m
  door_frac: jax.Array  # () 0..1 of 120 deg
  button_frac: jax.Array  # () press depth / 2 cm
  drawer_handle: jax.Array
  door_handle: jax.Array
  button: jax.Array  # top of the button
  cover: jax.Array  # cover centre
  cover_vel: jax.Array
  vial: jax.Array  # vial centre
  vial_bottom: jax.Array
  vial_vel: jax.Array
  vial_up: jax.Array  # () cos of the vial's tilt
  rack: jax.Array  # rack body origin (centre of the base)
  rack_vel: jax.Array
  rack_up: jax.Array  # () cos of the rack's tilt
  rack_handle: jax.Array
  rack_hole: jax.Array  # designated hole: where the vial's centre goes
  holes_xy: jax.Array  # (8, 2) all hole centres, world
  rack_quat: jax.Array


def facts(scene: Scene, th: LabThresholds, view: PhysicsView) -> Facts:
  q, v, s = view.qpos, view.qvel, view.sensordata
  sen = lambda name: s[scene.sensor[name][0] : scene.sensor[name][1]]
  z = jnp.array([0.0, 0.0, 1.0])
  vial_q = q[scene.q_vial + 3 : scene.q_vial + 7]
  rack_q = q[scene.q_rack + 3 : scene.q_rack + 7]
  rack = q[scene.q_rack : scene.q_rack + 3]
  holes = rack[None, :2] + quat_rotate(
      rack_q[None], jnp.concatenate([jnp.asarray(RACK_HOLES_LOCAL), jnp.zeros((8, 1))], -1)
  )[:, :2]
  rack_hole = rack + quat_rotate(rack_q, jnp.asarray(scene.rack_hole_local)) + z * scene.vial_half
  fingers = q[scene.q_fingers : scene.q_fingers + 2]
  force = jnp.concatenate([sen("finger_left"), sen("finger_right")]) / scene.control.grip_force
  return Facts(
      grip=sen("grip"),
      grip_vel=v[scene.v_hand : scene.v_hand + 3] if scene.robot == "hand" else sen("grip_vel"),
      finger_open=jnp.mean(fingers) / scene.finger_travel,
      finger_force=jnp.clip(force, 0.0, 1.0),
      drawer_frac=q[scene.q_drawer] / th.drawer_travel,
      door_frac=q[scene.q_door] / th.door_range,
      button_frac=-q[scene.q_button] / th.button_travel,
      drawer_handle=sen("drawer_handle"),
      door_handle=sen("door_handle"),
      button=sen("button"),
      cover=q[scene.q_cover : scene.q_cover + 3],
      cover_vel=v[scene.v_cover : scene.v_cover + 3],
      vial=q[scene.q_vial : scene.q_vial + 3],
      vial_bottom=sen("vial_bottom"),
      vial_vel=v[scene.v_vial : scene.v_vial + 3],
      vial_up=quat_rotate(vial_q, z)[2],
      rack=rack,
      rack_vel=v[scene.v_rack : scene.v_rack + 3],
      rack_up=quat_rotate(rack_q, z)[2],
      rack_handle=sen("rack_handle"),
      rack_hole=rack_hole,
      holes_xy=holes,
      rack_quat=rack_q,
  )


# ----------------------------------------------------------------------------- goals
def cover_goal(scene: Scene) -> jax.Array:
  """Where the cover's centre rests on the unpacking pad."""
  return jnp.asarray(scene.unpacking_pad) + jnp.array([0.0, 0.0, scene.cover_half_z])


def rack_pad_goal(scene: Scene) -> jax.Array:
  """Where the rack's handle is when the rack rests on its pad."""
  return jnp.asarray(scene.rack_pad) + jnp.array([0.0, 0.0, scene.rack_base_half_z]) + jnp.asarray(scene.rack_handle_local)


def conveyor_goal(scene: Scene) -> jax.Array:
  """Where the rack's handle is when the rack has reached the conveyor end."""
  return jnp.asarray(scene.conveyor_end) + jnp.array([0.0, 0.0, scene.rack_base_half_z]) + jnp.asarray(scene.rack_handle_local)


def push_point(scene: Scene, f: Facts) -> jax.Array:
  """Where the hand goes to push the rack toward +x (behind its handle's -x end)."""
  return f.rack_handle + jnp.asarray(PUSH_OFFSET)


# ----------------------------------------------------------------------------- predicates
def _resting(height, surface, speed, th):
  return (jnp.abs(height - surface) < th.rest_height_tol) & (speed < th.rest_speed)


def predicates(scene: Scene, th: LabThresholds, f: Facts) -> dict:
  """Boolean () predicates of the scene."""
  pad = jnp.asarray(scene.unpacking_pad)
  cover_on_pad = (
      jnp.all(jnp.abs(f.cover[:2] - pad[:2]) <= jnp.asarray(scene.unpacking_pad_half))
      & _resting(f.cover[2] - scene.cover_half_z, pad[2], jnp.linalg.norm(f.cover_vel), th)
  )
  rack_bottom = f.rack[2] - scene.rack_base_half_z
  rack_rest_top = _resting(rack_bottom, scene.cabinet_top, jnp.linalg.norm(f.rack_vel), th) & (f.rack_up > 0.97)
  rpad = jnp.asarray(scene.rack_pad)
  end = jnp.asarray(scene.conveyor_end)
  rack_on_pad = rack_rest_top & jnp.all(jnp.abs(f.rack[:2] - rpad[:2]) <= th.pad_xy_tol)
  # placed anywhere on the strip from the pad to the conveyor end (monotone chain progress)
  rack_on_strip = rack_rest_top & (jnp.abs(f.rack[1] - rpad[1]) <= th.pad_xy_tol) & (
      f.rack[0] >= rpad[0] - th.pad_xy_tol) & (f.rack[0] <= end[0] + th.pad_xy_tol)
  # remaining push: along the push direction (pad -> conveyor end); the end is a line across
  # the belt, and sideways drift is bounded by the strip test (pad_xy_tol) instead
  push_dir = (end[:2] - rpad[:2]) / scene.push_distance
  remaining = jnp.abs(jnp.dot(end[:2] - f.rack[:2], push_dir)) / scene.push_distance
  # vial standing in a hole: axis inside one hole's clearance, bottom on the base, upright
  rel = f.vial_bottom[None, :2] - f.holes_xy  # (8, 2) world; rack is upright when this matters
  in_hole_xy = jnp.any(jnp.all(jnp.abs(rel) <= jnp.asarray(HOLE_HALF_CLEAR), axis=-1))
  base_top = f.rack[2] + scene.rack_base_half_z
  vial_in_rack = in_hole_xy & (jnp.abs(f.vial_bottom[2] - base_top) < th.hole_bottom_tol) & (
      f.vial_up > th.upright_cos) & (f.rack_up > 0.97)
  return dict(
      drawer_open=f.drawer_frac >= th.drawer_open_frac,
      cover_on_pad=cover_on_pad,
      door_open=f.door_frac >= th.door_open_frac,
      rack_on_pad=rack_on_pad,
      rack_placed=rack_on_strip,
      vial_in_rack=vial_in_rack,
      rack_at_conveyor=rack_on_strip & (remaining <= th.push_remaining_frac),
      rack_near_conveyor=rack_on_strip & (remaining <= th.long_push_remaining_frac),
      push_remaining=remaining,
      button_pressed=f.button_frac >= th.button_press_frac,
  )


def objectives(p: dict, activated: jax.Array) -> jax.Array:
  """(7,) bool: the objective of each skill episode, subtasks 1..7."""
  return jnp.stack([p["drawer_open"], p["cover_on_pad"], p["door_open"], p["rack_on_pad"],
                    p["vial_in_rack"], p["rack_at_conveyor"], activated > 0])


def chain_done(p: dict, activated: jax.Array) -> jax.Array:
  """(7,) bool: manipulation l is done in the sequence sense (later states keep it done:
  a rack pushed on toward the conveyor still counts as placed)."""
  return jnp.stack([p["drawer_open"], p["cover_on_pad"], p["door_open"], p["rack_placed"],
                    p["vial_in_rack"], p["rack_at_conveyor"], activated > 0])


def progress_terms(p: dict, f: Facts, activated: jax.Array) -> jax.Array:
  """(7,) the planner's progress terms (facts file), each in [0, 1]."""
  f32 = lambda b: b.astype(jnp.float32)
  return jnp.stack([
      jnp.clip(f.drawer_frac, 0, 1), f32(p["cover_on_pad"]), jnp.clip(f.door_frac, 0, 1),
      f32(p["rack_placed"]), f32(p["vial_in_rack"]), 1.0 - jnp.clip(p["push_remaining"], 0, 1),
      activated,
  ])


# ----------------------------------------------------------------------------- rewards
def approach_target(scene: Scene, f: Facts, subtask: jax.Array) -> jax.Array:
  """(3,) where the hand must go first in subtask 1..7."""
  t = jnp.stack([f.drawer_handle, f.cover, f.door_handle, f.rack_handle, f.vial,
                 push_point(scene, f), f.button])
  return t[subtask - 1]


def object_and_goal(scene: Scene, f: Facts, subtask: jax.Array):
  """(3,), (3,), () : the carried object, its goal and whether subtask has one."""
  zero = jnp.zeros(3)
  obj = jnp.stack([zero, f.cover, zero, f.rack_handle, f.vial, f.rack_handle, zero])
  goal = jnp.stack([zero, cover_goal(scene), zero, rack_pad_goal(scene), f.rack_hole,
                    conveyor_goal(scene), zero])
  has = jnp.array([0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0])
  i = subtask - 1
  return obj[i], goal[i], has[i]


def normalised_closeness(d, d0):
  """1 - d / d0 clipped to [-1, 1] (ROMAN's "1 - normalised distance")."""
  return jnp.clip(1.0 - d / jnp.maximum(d0, 0.05), -1.0, 1.0)
