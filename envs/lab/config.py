"""Timing, control scaling and thresholds of the lab: the one place they are set.

ROMAN stepped Unity's physics at 1 ms and decided at 10 Hz. MJX pays per physics step, so
we step at 5 ms (grasps stay stable there with the Newton solver, see tests/test_lab_physics.py)
and keep ROMAN's 10 Hz decisions: 20 physics steps per environment step.
"""
from __future__ import annotations

import dataclasses

# The robots a LabEnv can carry the hand with (envs/lab/panda.py for the arm).
ROBOTS = ("hand", "panda")


@dataclasses.dataclass(frozen=True)
class LabTiming:
  """Simulation clock. All times in seconds."""

  physics_dt: float = 0.005  # MuJoCo/MJX timestep (ROMAN: 0.001)
  control_dt: float = 0.1  # one decision = one env step (ROMAN: 10 Hz)
  skill_episode_s: float = 80.0  # cap of a skill episode (facts file)
  long_episode_s: float = 240.0  # cap of the long-horizon episode (facts file)

  @property
  def substeps(self) -> int:
    """Physics steps per environment step."""
    n = round(self.control_dt / self.physics_dt)
    if abs(n * self.physics_dt - self.control_dt) > 1e-9:
      raise ValueError(f"control_dt {self.control_dt} is not a multiple of physics_dt {self.physics_dt}")
    return n

  @property
  def skill_steps(self) -> int:
    """Environment steps in a skill episode (800 at 10 Hz)."""
    return round(self.skill_episode_s / self.control_dt)

  @property
  def long_steps(self) -> int:
    """Environment steps in a long-horizon episode (2400 at 10 Hz)."""
    return round(self.long_episode_s / self.control_dt)


@dataclasses.dataclass(frozen=True)
class LabControl:
  """How the 4 action components drive the hand.

  Actions 0..2 are clipped to [-1, 1] and scaled by `accel_scale`: action 1.0 commands
  5 m/s^2 of Cartesian acceleration (motor gear = hand mass x accel_scale). With ROMAN's
  linear drag of 7.5 1/s the hand's top speed is accel_scale / drag = 0.67 m/s.
  Action 3 is the gripper command: below -0.9 closes, above 0.9 opens, otherwise the
  previous command is kept (latched in the state).
  """

  accel_scale: float = 5.0  # m/s^2 per unit action
  drag: float = 7.5  # 1/s, joint damping = drag x hand mass
  grip_force: float = 10.0  # N per finger (finger motor gear)
  close_below: float = -0.9
  open_above: float = 0.9


@dataclasses.dataclass(frozen=True)
class LabThresholds:
  """Success thresholds (facts file) and the tolerances of our predicates (ours, documented)."""

  drawer_travel: float = 0.30  # m
  drawer_open_frac: float = 0.95
  door_range: float = 2.0943951  # rad (120 deg)
  door_open_frac: float = 0.85
  button_travel: float = 0.02  # m
  button_press_frac: float = 0.80
  push_remaining_frac: float = 0.05  # skill 6: remaining distance / initial distance
  long_push_remaining_frac: float = 0.15  # long-horizon success
  return_radius: float = 0.10  # m, skill episodes
  long_return_radius: float = 0.30  # m, long-horizon success
  leave_radius: float = 1.5  # m, a skill episode ends when the hand leaves it
  # ours: "resting" = within these of the support surface and slower than rest_speed
  rest_height_tol: float = 0.01  # m
  rest_speed: float = 0.05  # m/s
  pad_xy_tol: float = 0.04  # m, rack centre to rack pad centre (each axis)
  upright_cos: float = 0.9  # vial axis . z (25.8 deg)
  hole_bottom_tol: float = 0.006  # m, vial bottom above the rack base top
  insert_too_high: float = 0.03  # m, releasing the vial higher than this above the hole bottom
  insert_penalty: float = 0.1  # one-off penalty (ours; ROMAN's value is not published)
