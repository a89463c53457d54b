"""HIKER's state S, the same vector for skills and planner (paper section IV-B).

S = [G, M, E]:
  G  grip_vel (3) m/s; grip_closed (1) commanded 0/1; grip_opening (1) 0..1;
     finger_force (2) normal force per finger / grip force, in [0, 1]
  M  for every target in TARGETS, its position relative to the gripper as
     (distance, unit direction x, y, z): 4 numbers, no angle wrap-around
  E  button_activated (1): the latched button state, which no position shows
There is no subtask id in S. Object positions carry noise (noise.py) before S is formed;
the gripper's own state and its start (home) position do not.
`OBS_LAYOUT` maps names to slices of S.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.lab import tasks
from envs.lab.noise import position_noise
from envs.lab.scene import Scene

TARGETS = ("drawer_handle", "cover", "unpacking_pad", "door_handle", "rack", "rack_pad",
           "vial", "rack_hole", "conveyor_end", "button", "home")
NOISY_TARGETS = TARGETS[:-1]  # every object / goal position, not the gripper's home
TARGET_DOC = {
    "drawer_handle": "centre of the drawer handle bar",
    "cover": "centre of the box cover",
    "unpacking_pad": "where the cover's centre rests on the unpacking pad",
    "door_handle": "centre of the door handle bar",
    "rack": "centre of the rack's carrying handle",
    "rack_pad": "where the rack's handle is when the rack rests on its pad",
    "vial": "centre of the vial",
    "rack_hole": "where the vial's centre is when it stands in the target hole",
    "conveyor_end": "where the rack's handle is when the rack reached the conveyor end",
    "button": "top of the button",
    "home": "the gripper's start position of this episode",
}


def _layout():
  lay, i = {}, 0
  for name, n in (("grip_vel", 3), ("grip_closed", 1), ("grip_opening", 1), ("finger_force", 2)):
    lay[name] = slice(i, i + n)
    i += n
  for t in TARGETS:
    lay[t] = slice(i, i + 4)
    i += 4
  lay["button_activated"] = slice(i, i + 1)
  return lay, i + 1


OBS_LAYOUT, OBS_SIZE = _layout()


def target_positions(scene: Scene, f: tasks.Facts, start: jax.Array) -> jax.Array:
  """(11, 3) true positions of TARGETS."""
  return jnp.stack([
      f.drawer_handle, f.cover, tasks.cover_goal(scene), f.door_handle, f.rack_handle,
      tasks.rack_pad_goal(scene), f.vial, f.rack_hole, tasks.conveyor_goal(scene), f.button,
      start,
  ])


def spherical(rel: jax.Array) -> jax.Array:
  """(..., 3) -> (..., 4): distance and unit direction (no angle, so no wrap-around)."""
  d = jnp.linalg.norm(rel, axis=-1, keepdims=True)
  return jnp.concatenate([d, rel / jnp.maximum(d, 1e-6)], axis=-1)


def observe(scene: Scene, f: tasks.Facts, closed, activated, start, key, noise_cm):
  """S (OBS_SIZE,) float32 with fresh noise from key; noise_cm: a level in cm or a
  noise.NoiseLevel (data; see noise.py)."""
  pos = target_positions(scene, f, start)
  noise = position_noise(key, (len(NOISY_TARGETS), 3), noise_cm)
  pos = pos.at[: len(NOISY_TARGETS)].add(noise)
  m = spherical(pos - f.grip[None]).reshape(-1)
  obs = jnp.concatenate([
      f.grip_vel, jnp.reshape(closed, (1,)), jnp.reshape(f.finger_open, (1,)), f.finger_force,
      m, jnp.reshape(activated, (1,)),
  ]).astype(jnp.float32)
  return obs
