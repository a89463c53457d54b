"""Two physics backends behind one small interface, so that all task code is shared.

Both backends advance the scene by one environment step (`Scene.substeps` physics steps
with the control held) and return a `PhysicsView`: qpos, qvel and sensordata in float32,
the only physics quantities the task code reads.

* `MjxPhysics`: mjx.put_model / mjx.step in a lax.scan; the raw state is an mjx.Data.
  Physics steps run with sensors disabled; sensors are evaluated once per env step.
  Its matrix products are traced at `matmul_precision` ("highest" by default, i.e. true
  float32): JAX's default on recent NVIDIA GPUs is TF32 (10 mantissa bits), which MuJoCo
  Playground documents as degrading MJX on Ampere and later cards. Only the physics is
  affected; the networks keep the default. The environment variable
  HIKER_MJX_MATMUL_PRECISION overrides it (e.g. "default", for an A/B run); on a CPU
  "default" and "highest" both compute in float32.
* `MujocoPhysics`: C MuJoCo through jax.pure_callback into mujoco.rollout (a persistent
  thread pool, one MjData per thread made once). A vmapped batch reaches ONE callback
  (vmap_method="broadcast_all"). The raw state is MuJoCo's full physics state in
  float64, carried through JAX as uint32 words (the float64 bytes, np.ndarray.view), so
  it is exact without jax_enable_x64 and the step stays pure and jittable.

In both, sensordata comes from the last physics step's forward pass (MuJoCo computes
sensors before integrating), i.e. it lags qpos by one physics step (5 ms) identically.
"""
from __future__ import annotations

import contextlib
import copy
import os
import threading
from typing import Any, Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx
from mujoco import rollout as mj_rollout

from envs.lab.scene import Scene

BACKENDS = ("mjx", "mujoco")
# jax.default_matmul_precision's values that this module accepts for MJX's physics
MATMUL_PRECISIONS = ("default", "high", "highest", "bfloat16", "tensorfloat32", "float32")


def mjx_matmul_precision(value: str | None = None) -> str:
  """The precision MJX physics is traced with: `value`, else $HIKER_MJX_MATMUL_PRECISION,
  else "highest". ValueError for anything but MATMUL_PRECISIONS."""
  value = value or os.environ.get("HIKER_MJX_MATMUL_PRECISION") or "highest"
  if value not in MATMUL_PRECISIONS:
    raise ValueError(f"MJX matmul precision {value!r} is not one of {', '.join(MATMUL_PRECISIONS)}")
  return value


def precision_scope(value: str):
  """The trace-time context for MJX physics at `value`; "default" adds none (JAX's own
  default, exactly what an unwrapped trace gets)."""
  return contextlib.nullcontext() if value == "default" else jax.default_matmul_precision(value)


@struct.dataclass
class PhysicsView:
  """What task code sees of the physics. qpos (nq,), qvel (nv,), sensordata (nsensordata,)."""

  qpos: jax.Array
  qvel: jax.Array
  sensordata: jax.Array


@struct.dataclass
class PhysicsState:
  """Backend state (`raw`: mjx.Data or uint32 float64 words) and its view."""

  raw: Any
  view: PhysicsView


class MjxPhysics:
  """MJX backend. Everything is traced JAX; jit/vmap/grad as usual."""

  name = "mjx"

  def __init__(self, scene: Scene, matmul_precision: str | None = None):
    self.scene = scene
    self.matmul_precision = mjx_matmul_precision(matmul_precision)
    m = scene.model
    self.model = mjx.put_model(m)
    m_fast = _copy_model(m)
    m_fast.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    self.model_no_sensors = mjx.put_model(m_fast)
    self.substeps = scene.substeps

  def init(self, qpos: jax.Array) -> PhysicsState:
    """qpos (nq,) float32 -> state at rest: kinematics and position sensors computed.

    Start states put nothing in the fingers, so the touch sensors are 0 (as C MuJoCo's
    mj_forward gives); running only kinematics keeps a second full MJX step out of the
    compiled program.
    """
    with precision_scope(self.matmul_precision):
      d = mjx.make_data(self.model)
      d = d.replace(qpos=qpos.astype(jnp.float32))
      d = mjx.kinematics(self.model, d)
      d = mjx.sensor_pos(self.model, d)
    return PhysicsState(raw=d, view=PhysicsView(d.qpos, d.qvel, d.sensordata))

  def step(self, state: PhysicsState, ctrl: jax.Array) -> PhysicsState:
    """Holds ctrl (nu,) for `substeps` physics steps; sensors from the last one's forward."""
    d = state.raw.replace(ctrl=ctrl.astype(jnp.float32))

    def body(d, _):
      return mjx.step(self.model_no_sensors, d), None

    with precision_scope(self.matmul_precision):
      d, _ = jax.lax.scan(body, d, None, length=self.substeps)
      # d still holds the last step's pre-integration kinematics and constraint forces,
      # which is exactly where C MuJoCo's mj_step evaluates its sensors.
      d = sensors(self.model, d)
    return PhysicsState(raw=d, view=PhysicsView(d.qpos, d.qvel, d.sensordata))


def sensors(model, d):
  """MJX's position, velocity and acceleration sensors of d, as C MuJoCo's mj_step has them."""
  d = mjx.sensor_pos(model, d)
  d = mjx.sensor_vel(model, d)
  return mjx.sensor_acc(model, d)


def _copy_model(m: mujoco.MjModel) -> mujoco.MjModel:
  return copy.deepcopy(m)


class MujocoPhysics:
  """C MuJoCo backend through jax.pure_callback into mujoco.rollout."""

  name = "mujoco"
  _SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

  def __init__(self, scene: Scene, nthread: int | None = None):
    self.scene = scene
    self.model = scene.model
    self.substeps = scene.substeps
    self.nthread = max(1, nthread or os.cpu_count() or 1)
    self.nstate = mujoco.mj_stateSize(self.model, self._SPEC)
    self._datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
    self._pool = mj_rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
    self._lock = threading.Lock()  # one rollout at a time per pool / MjData set
    m = self.model
    self._shapes = (
        jax.ShapeDtypeStruct((2 * self.nstate,), jnp.uint32),
        PhysicsView(
            jax.ShapeDtypeStruct((m.nq,), jnp.float32),
            jax.ShapeDtypeStruct((m.nv,), jnp.float32),
            jax.ShapeDtypeStruct((m.nsensordata,), jnp.float32),
        ),
    )

  def __del__(self):
    try:
      self._pool.close()
    except Exception:  # interpreter shutdown
      pass

  # -- host side ---------------------------------------------------------------------
  def _views(self, states64: np.ndarray, sensordata: np.ndarray) -> Tuple[np.ndarray, PhysicsView]:
    m = self.model
    qpos = states64[:, 1 : 1 + m.nq]  # FULLPHYSICS: time, qpos, qvel, act, ...
    qvel = states64[:, 1 + m.nq : 1 + m.nq + m.nv]
    raw = np.ascontiguousarray(states64).view(np.uint32)
    return raw, PhysicsView(qpos.astype(np.float32), qvel.astype(np.float32), sensordata.astype(np.float32))

  def _host_init(self, qpos: np.ndarray):
    lead = qpos.shape[:-1]
    qpos = np.asarray(qpos, np.float64).reshape(-1, qpos.shape[-1])
    m, d = self.model, mujoco.MjData(self.model)
    states = np.empty((qpos.shape[0], self.nstate))
    sens = np.empty((qpos.shape[0], m.nsensordata))
    for i, q in enumerate(qpos):
      mujoco.mj_resetData(m, d)
      d.qpos[:] = q
      mujoco.mj_forward(m, d)
      mujoco.mj_getState(m, d, states[i], self._SPEC)
      sens[i] = d.sensordata
    raw, view = self._views(states, sens)
    return _reshape_out((raw, view), lead)

  def _host_step(self, raw: np.ndarray, ctrl: np.ndarray):
    lead = raw.shape[:-1]
    states = np.ascontiguousarray(np.asarray(raw, np.uint32).reshape(-1, raw.shape[-1])).view(np.float64)
    ctrl = np.asarray(ctrl, np.float64).reshape(-1, 1, ctrl.shape[-1])
    ctrl = np.repeat(ctrl, self.substeps, axis=1)
    with self._lock:
      out_state, out_sens = self._pool.rollout(
          self.model, self._datas, states, ctrl, nstep=self.substeps
      )
    raw, view = self._views(out_state[:, -1], out_sens[:, -1])
    return _reshape_out((raw, view), lead)

  # -- traced side -------------------------------------------------------------------
  def init(self, qpos: jax.Array) -> PhysicsState:
    raw, view = jax.pure_callback(
        self._host_init, self._shapes, qpos.astype(jnp.float32), vmap_method="broadcast_all"
    )
    return PhysicsState(raw=raw, view=view)

  def step(self, state: PhysicsState, ctrl: jax.Array) -> PhysicsState:
    raw, view = jax.pure_callback(
        self._host_step, self._shapes, state.raw, ctrl.astype(jnp.float32),
        vmap_method="broadcast_all",
    )
    return PhysicsState(raw=raw, view=view)


def _reshape_out(tree, lead):
  return jax.tree.map(lambda x: np.reshape(x, tuple(lead) + x.shape[1:]), tree)


def make_physics(scene: Scene, backend: str, nthread: int | None = None):
  """backend: "mjx" or "mujoco". A Panda scene gets these backends with its arm
  controller before every physics step (envs/lab/panda.py)."""
  if scene.robot == "panda":
    from envs.lab import panda

    return panda.make_physics(scene, backend, nthread=nthread)
  if backend == "mjx":
    return MjxPhysics(scene)
  if backend == "mujoco":
    return MujocoPhysics(scene, nthread=nthread)
  raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")
