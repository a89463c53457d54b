"""Offscreen rendering of lab states to RGB frames, PNG files or an MP4, via mujoco.Renderer.

Headless GL: MuJoCo picks its GL backend from MUJOCO_GL when `mujoco` is first imported.
Use MUJOCO_GL=egl on the GPU machine and MUJOCO_GL=egl or osmesa on a CPU (Mesa's EGL
works without a display; OSMesa needs Debian's libosmesa6). envs.lab sets MUJOCO_GL=egl
when it is unset and there is no display. MP4 needs imageio-ffmpeg.
"""
from __future__ import annotations

import os
from typing import List, Optional

import mujoco
import numpy as np


def _renderer(m, width, height) -> mujoco.Renderer:
  """mujoco.Renderer on the GL backend MUJOCO_GL names now (default egl), even when
  `mujoco` was imported before MUJOCO_GL was set (it otherwise keeps its import-time pick)."""
  from mujoco.rendering.classic import gl_context

  backend = os.environ.get("MUJOCO_GL", "egl").lower()
  if backend == "osmesa":
    from mujoco.osmesa import GLContext
  elif backend == "egl":
    from mujoco.egl import GLContext
  else:
    from mujoco.glfw import GLContext
  saved = getattr(gl_context, "GLContext", None)
  gl_context.GLContext = GLContext
  try:
    return mujoco.Renderer(m, height=height, width=width)
  finally:
    gl_context.GLContext = saved


def _qpos_frames(env, trajectory) -> np.ndarray:
  """(T, nq) qpos from a State, a sequence of States (unbatched), or an array."""
  if hasattr(trajectory, "pipeline_state"):
    trajectory = [trajectory]
  if isinstance(trajectory, (list, tuple)) and trajectory and hasattr(trajectory[0], "pipeline_state"):
    return np.stack([np.asarray(s.pipeline_state.physics.view.qpos) for s in trajectory])
  q = np.asarray(trajectory, np.float64)
  if q.ndim == 1:
    q = q[None]
  if q.ndim != 2 or q.shape[1] != env.scene.model.nq:
    raise ValueError(f"trajectory must be State(s) or qpos of shape (T, {env.scene.model.nq}), got {q.shape}")
  return q


def render(env, trajectory, path: Optional[str] = None, camera: str = "overview",
           width: int = 640, height: int = 480, fps: Optional[float] = None) -> List[np.ndarray]:
  """Renders each configuration of `trajectory` (see _qpos_frames) from `camera`.

  Returns the frames (H, W, 3) uint8. With `path`: "*.mp4" writes a video at `fps`
  (default: the env's control rate, real time), "*.png" writes one PNG per frame
  (path itself for one frame, else path with _0000, _0001, ... before the suffix).
  """
  m = env.scene.model
  if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
    raise ValueError(f"width x height at most {m.vis.global_.offwidth} x {m.vis.global_.offheight}")
  q = _qpos_frames(env, trajectory)
  d = mujoco.MjData(m)
  renderer = _renderer(m, width, height)
  frames = []
  try:
    for qpos in q:
      d.qpos[:] = qpos
      mujoco.mj_forward(m, d)
      renderer.update_scene(d, camera=camera)
      frames.append(renderer.render().copy())
  finally:
    renderer.close()
  if path is not None:
    import imageio

    if path.endswith(".mp4"):
      imageio.mimwrite(path, frames, fps=fps or 1.0 / env.control_dt, macro_block_size=1)
    elif path.endswith(".png"):
      if len(frames) == 1:
        imageio.imwrite(path, frames[0])
      else:
        stem = path[:-4]
        for i, f in enumerate(frames):
          imageio.imwrite(f"{stem}_{i:04d}.png", f)
    else:
      raise ValueError(f"path must end in .mp4 or .png, got {path!r}")
  return frames
