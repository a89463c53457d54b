"""The chemistry lab of ROMAN / HIKER in MJX and C MuJoCo.

    from envs.lab import LabEnv, render
    env = LabEnv(subtasks=(1, 3, 5, 7), noise_cm=0.5, backend="mjx")   # or "mujoco"
    env = LabEnv(case=7, noise_cm=2.0)                                  # long horizon
    env = LabEnv(cases=(1, 2, 3, 4, 5, 6, 7))        # long horizon, case drawn per episode
    state = env.reset_to(key, case=3, noise_cm=1.5)  # case and noise level as data

Files: assets/lab.xml (scene), config.py (timing, control, thresholds), scene.py (indices
and constants read from the model), physics.py (MJX and C MuJoCo backends), tasks.py
(predicates, progress, reward terms), cases.py + starts.py (start scenes), noise.py,
observation.py (state S and OBS_LAYOUT), env.py (LabEnv), render.py.

Our readings of the facts file, where it leaves room:
- The vial stands upright in a three-bar holder in the drawer (the hand cannot rotate, so
  it must be grasped from above and inserted vertically); it has a small flat base so it
  stands on flat supports. The box cover lies beside it on the drawer floor.
- Only the hand's fingers touch objects; the hand body, the cabinet walls and the door
  panel have no contacts (as only declared <pair>s collide). The table catches dropped
  objects (frictionless: a dropped object has failed its subtask).
- Push moves the rack by its handle; "remaining distance" is measured along the push
  direction, with the rack kept on the pad-to-conveyor strip.
- S's flags (E) hold only the latched button state: every other subtask boundary shows in
  object positions.
"""
import os as _os

# Headless rendering: MuJoCo reads MUJOCO_GL once, when it is first imported.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
  _os.environ["MUJOCO_GL"] = "egl"

# mujoco-mjx 3.17 prints "Failed to import warp" to stdout when the optional Warp backend
# is absent; we use MJX's JAX implementation only, so keep that line out of our CLIs.
import contextlib as _contextlib  # noqa: E402
import io as _io  # noqa: E402

with _contextlib.redirect_stdout(_io.StringIO()):
  from mujoco import mjx as _mjx  # noqa: E402,F401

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
