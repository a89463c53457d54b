"""Import mujoco.mjx with its import-time prints kept off stdout.

mujoco-mjx 3.17 prints "Failed to import warp" / "Failed to import mujoco_warp" when the
optional Warp backend is absent; this project uses MJX's JAX implementation only. Brax
imports mujoco.mjx, so the modules that import brax import this first (envs/lab does the
same for itself), and a CLI's one-line error stays one line.
"""
import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401
