"""Rendering (skipped with the reason when no headless GL backend loads)."""
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs.lab import LabEnv, render


@pytest.fixture(scope="module")
def env():
  return LabEnv(subtasks=(1,), backend="mujoco")


def _frames_or_skip(env, states, **kw):
  """render(...) where a GL context can be made; a skip naming the backend where none can.
  Only the context is probed: a failure inside render itself fails the test."""
  from envs.lab.render import _renderer  # the context render() makes (MUJOCO_GL's backend)

  try:
    _renderer(env.scene.model, 16, 16).close()
  except Exception as e:  # no GL backend: EGL / OSMesa missing
    pytest.skip(f"no headless GL backend (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {e}")
  return render(env, states, **kw)


def test_render_png_and_mp4(env, tmp_path):
  s = env.reset(jax.random.PRNGKey(0))
  states = [s]
  for _ in range(4):
    s = env.step(s, jnp.array([1.0, 0.0, 0.0, 0.0]))
    states.append(s)
  frames = _frames_or_skip(env, states, width=160, height=120, path=str(tmp_path / "f.png"))
  assert len(frames) == 5 and frames[0].shape == (120, 160, 3)
  assert frames[0].std() > 5  # a scene, not a blank image
  assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.01  # the hand moved
  assert (tmp_path / "f_0004.png").exists()
  pytest.importorskip("imageio_ffmpeg")
  render(env, states, width=160, height=120, path=str(tmp_path / "v.mp4"))
  assert (tmp_path / "v.mp4").stat().st_size > 1000
