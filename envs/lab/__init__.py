"""The chemistry lab of ROMAN / HIKER in MJX and C MuJoCo.

    from envs.lab import LabEnv, render
"""
from envs.lab.env import LabEnv
from envs.lab.observation import OBS_LAYOUT, OBS_SIZE, TARGETS
from envs.lab.tasks import SUBTASK_NAMES, SUBTASKS
from envs.lab.config import LabControl, LabThresholds, LabTiming


def render(*args, **kwargs):
  """See envs.lab.render.render (imported lazily: it needs a GL backend)."""
  from envs.lab.render import render as _render

  return _render(*args, **kwargs)


__all__ = ["LabEnv", "render", "OBS_LAYOUT", "OBS_SIZE", "TARGETS", "SUBTASKS", "SUBTASK_NAMES",
           "LabTiming", "LabControl", "LabThresholds"]
