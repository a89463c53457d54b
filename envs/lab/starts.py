"""Builds a start configuration (qpos) from a start-scene row (cases.py), directly: the
earlier manipulations' results are placed, not played. Objects are placed resting on
their supports (zero gap), the hand with its fingers open.

Randomisation: the drawer / door / push fractions of the row (uniform), and the gripper
start: home + U(-0.3, 0.3) m in x and y and U(-0.2, 0.2) m in z (ROMAN's jitter; with the
home at (0, -0.25, 0.47) no start puts a finger inside an object).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.lab.config import LabThresholds
from envs.lab.scene import Scene
from envs.lab.tasks import quat_rotate

GRIPPER_JITTER = (0.3, 0.3, 0.2)  # m, half-widths in x, y, z



def draw_hand_offset(key: jax.Array) -> jax.Array:
  """(3,) a gripper start relative to home: U(-1, 1) x GRIPPER_JITTER per axis, in m."""
  return jax.random.uniform(key, (3,), minval=-1.0, maxval=1.0) * jnp.asarray(GRIPPER_JITTER)


def build_qpos(scene: Scene, th: LabThresholds, spec: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
  """spec (9,) row of cases.SUBTASK_STARTS / CASE_STARTS -> (qpos (nq,) float32, the
  gripper's start offset from home (3,) m, as draw_hand_offset drew it)."""
  k_drawer, k_door, k_push, k_hand = jax.random.split(key, 4)
  u = lambda k, lo, hi: lo + (hi - lo) * jax.random.uniform(k)
  drawer_q = u(k_drawer, spec[0], spec[1]) * th.drawer_travel
  door_q = u(k_door, spec[2], spec[3]) * th.door_range
  push = u(k_push, spec[6], spec[7]) * scene.push_distance
  cover_on_pad, rack_mode, vial_in_rack = spec[4], spec[5], spec[8]

  unit_quat = jnp.array([1.0, 0.0, 0.0, 0.0])
  drawer = jnp.asarray(scene.drawer_closed) + jnp.asarray(scene.drawer_axis) * drawer_q

  # rack: inside the cabinet, on its pad, or pushed toward the conveyor end
  pad = jnp.asarray(scene.rack_pad) + jnp.array([0.0, 0.0, scene.rack_base_half_z])
  end = jnp.asarray(scene.conveyor_end) + jnp.array([0.0, 0.0, scene.rack_base_half_z])
  toward_end = (end - pad) / jnp.linalg.norm(end - pad)
  rack = jnp.select(
      [rack_mode == 0, rack_mode == 1], [jnp.asarray(scene.rack_inside), pad], pad + toward_end * push
  )
  rack_quat = unit_quat

  # vial: in the drawer's holder, or in the rack's target hole
  up = jnp.array([0.0, 0.0, scene.vial_half])
  vial_drawer = drawer + jnp.asarray(scene.vial_holder_local) + up
  vial_rack = rack + quat_rotate(rack_quat, jnp.asarray(scene.rack_hole_local)) + up
  vial = jnp.where(vial_in_rack > 0, vial_rack, vial_drawer)

  # cover: on the drawer floor, or on the unpacking pad
  cz = jnp.array([0.0, 0.0, scene.cover_half_z])
  cover = jnp.where(
      cover_on_pad > 0, jnp.asarray(scene.unpacking_pad) + cz,
      drawer + jnp.asarray(scene.cover_rest_local) + cz,
  )

  hand = draw_hand_offset(k_hand)
  q = jnp.asarray(scene.qpos0)
  q = q.at[scene.q_drawer].set(drawer_q).at[scene.q_door].set(door_q).at[scene.q_button].set(0.0)
  q = q.at[scene.q_vial : scene.q_vial + 7].set(jnp.concatenate([vial, unit_quat]))
  q = q.at[scene.q_cover : scene.q_cover + 7].set(jnp.concatenate([cover, unit_quat]))
  q = q.at[scene.q_rack : scene.q_rack + 7].set(jnp.concatenate([rack, rack_quat]))
  if scene.robot == "panda":  # the arm's joints that put the grip there (panda.Arm.start_posture)
    q = q.at[scene.q_arm : scene.q_arm + 7].set(scene.arm.start_posture(hand / jnp.asarray(GRIPPER_JITTER)))
  else:
    q = q.at[scene.q_hand : scene.q_hand + 3].set(hand)
  q = q.at[scene.q_fingers : scene.q_fingers + 2].set(scene.finger_travel)
  return q.astype(jnp.float32), hand
