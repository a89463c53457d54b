"""Batched expert rollouts: one jitted, vmapped lax.scan to the episode cap, with every
world frozen from the step its episode ends (per-world done masking). Shared by the
tests, the demonstration recorder (demos.py) and bench/experts.py; MJX or C MuJoCo.

    run = make_rollout(env, scripted_policy(env), record=False)
    out = run(keys)          # keys (n, 2) -> dict of arrays, see make_rollout
"""
from __future__ import annotations

from typing import Callable, Optional

import jax
import jax.numpy as jnp

from envs.lab.experts import ScriptedPolicy


def make_rollout(env, policy: ScriptedPolicy, steps: Optional[int] = None, record: bool = False
                 ) -> Callable[[jax.Array], dict]:
  """Returns run(keys (n, 2)) -> dict, jitted:
    success (n,) bool    the episode met its goal (env metrics["success"])
    length (n,) int32    env steps until done (the cap if never done)
    subtask (n,) int32   info["subtask"] at reset (skill) / the case's first manipulation
  and with record=True, per step t < steps (time-major):
    obs (T, n, OBS_SIZE) float32, action (T, n, 4) float32,
    manip (T, n) int32 the manipulation the expert acted on, valid (T, n) bool (t < length).
  steps defaults to env.max_steps (the episode cap)."""
  steps = env.max_steps if steps is None else int(steps)
  reset = jax.vmap(env.reset)
  env_step = jax.vmap(env.step)
  act = jax.vmap(policy.act)
  init = jax.vmap(policy.init)

  def run(keys):
    state = reset(keys)
    es = init(state)
    n = keys.shape[0]
    carry0 = (state, es, jnp.zeros(n, bool), jnp.zeros(n, bool), jnp.zeros(n, jnp.int32))

    def body(carry, _):
      state, es, done, success, length = carry
      action, es_next, manip = act(state.obs, es)
      nxt = env_step(state, action)
      keep = lambda old, new: jnp.where(done.reshape(done.shape + (1,) * (new.ndim - 1)), old, new)
      out = (state.obs, action, manip, ~done) if record else None
      state = jax.tree.map(keep, state, nxt)
      es = jax.tree.map(keep, es, es_next)
      success = success | (~done & (nxt.metrics["success"] > 0))
      length = length + (~done).astype(jnp.int32)
      done = done | (nxt.done > 0)
      return (state, es, done, success, length), out

    (state, es, done, success, length), rec = jax.lax.scan(body, carry0, None, length=steps)
    out = dict(success=success, length=length, subtask=carry0[0].info["subtask"])
    if record:
      out.update(obs=rec[0], action=rec[1], manip=rec[2], valid=rec[3])
    return out

  return jax.jit(run)
