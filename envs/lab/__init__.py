"""The chemistry lab of ROMAN / HIKER in MJX and C MuJoCo.

    from envs.lab import LabEnv, render
"""
import os as _os

# Headless rendering: MuJoCo reads MUJOCO_GL once, when it is first imported.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
  _os.environ["MUJOCO_GL"] = "egl"

from envs.lab.env import LabEnv  # noqa: E402
from envs.lab.observation import OBS_LAYOUT, OBS_SIZE, TARGETS
from envs.lab.tasks import SUBTASK_NAMES, SUBTASKS
from envs.lab.config import LabControl, LabThresholds, LabTiming


def render(*args, **kwargs):
  """See envs.lab.render.render (imported lazily: it needs a GL backend)."""
  from envs.lab.render import render as _render

  return _render(*args, **kwargs)


__all__ = ["LabEnv", "render", "OBS_LAYOUT", "OBS_SIZE", "TARGETS", "SUBTASKS", "SUBTASK_NAMES",
           "LabTiming", "LabControl", "LabThresholds"]
