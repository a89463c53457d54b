"""Batched expert rollouts: one jitted, vmapped lax.while_loop to the episode cap, with every
world frozen from the step its episode ends. Shared by the tests, demos.py, the DAgger
labeller and bench/experts.py; MJX or C MuJoCo.

    run = make_rollout(env, scripted_policy(env), record=False)
    out = run(keys)        # keys (n, 2) -> dict of arrays, see make_rollout
"""
from __future__ import annotations

import time
from typing import Callable, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from envs.lab.experts import ScriptedPolicy


def mixed_reset(envs: Sequence) -> Callable[[jax.Array, jax.Array], object]:
  """reset(keys (n, 2), which (n,) int32) -> batched State: world i starts as
  envs[which[i]].reset(keys[i]). The envs must share one scene and step (e.g. LabEnv
  skill episodes of different subtasks, or long-horizon episodes of different cases), so
  one compiled rollout covers them all; under vmap every branch runs (only at reset)."""
  branches = [e.reset for e in envs]
  return jax.vmap(lambda k, i: jax.lax.switch(i, branches, k))


def make_rollout(env, policy: ScriptedPolicy, steps: Optional[int] = None, record: bool = False,
                 reset: Optional[Callable[[jax.Array], object]] = None, record_starts: bool = False,
                 driver: Optional[Callable[[jax.Array, jax.Array], jax.Array]] = None
                 ) -> Callable[[jax.Array], dict]:
  """Returns run(keys (n, 2)) -> dict, jitted:
    success (n,) bool    the episode met its goal (env metrics["success"])
    objective (n,) bool  skill episodes: the objective was met at some step, the hand back
                         at the start or not (long horizon: False)
    length (n,) int32    env steps until done (the cap if never done)
    subtask (n,) int32   info["subtask"] at reset (skill) / the case's first manipulation
  and with record=True, per step t < steps (time-major, zero past an episode's end):
    obs (T, n, OBS_SIZE) float32   the noisy S the expert acted on
    action (T, n, 4) float32
    manip (T, n) int32             the manipulation the expert acted on (1..7)
    pointer (T, n) int32           info["subtask"] of that step (long horizon: the scene's
                                   progress; skill episodes: the episode's subtask)
    valid (T, n) bool              t < length
    driven (T, n, 4) float32       with a driver: the action it executed
  and with record_starts=True (long horizon; start_bank.py's played starts):
    start_qpos (n, 8, nq) float32  qpos at the first step the pointer reached m (row m)
    start_taken (n, 8) bool        row m was reached after the episode's first pointer
    start_home (n, 3) float32      the episode's gripper start ("home" in S)
  steps defaults to env.max_steps (the episode cap). The loop is a lax.while_loop that
  stops early once every world is done (same result as running to the cap).
  reset: keys (n, 2) -> batched start State (default vmap(env.reset)); env.step steps it.
  driver: driver(obs (n, OBS_SIZE), expert_action (n, 4)) -> the action executed (n, 4)
  (default: the expert's); `action` still records the expert's: labels (DAgger)."""
  steps = env.max_steps if steps is None else int(steps)
  reset = jax.vmap(env.reset) if reset is None else reset
  env_step = jax.vmap(env.step)
  act = jax.vmap(policy.act)
  init = jax.vmap(policy.init)

  def run(keys):
    state = reset(keys)
    es = init(state)
    n = keys.shape[0]
    rec = None
    if record:
      rec = dict(obs=jnp.zeros((steps, n, env.observation_size), jnp.float32),
                 action=jnp.zeros((steps, n, env.action_size), jnp.float32),
                 manip=jnp.zeros((steps, n), jnp.int32), pointer=jnp.zeros((steps, n), jnp.int32),
                 valid=jnp.zeros((steps, n), bool))
      if driver is not None:
        rec["driven"] = jnp.zeros_like(rec["action"])
    if record_starts:
      nq = state.pipeline_state.physics.view.qpos.shape[-1]
      rec = dict(rec or {}, start_qpos=jnp.zeros((n, 8, nq), jnp.float32),
                 start_taken=jnp.zeros((n, 8), bool))
    carry0 = (jnp.int32(0), state, es, jnp.zeros(n, bool), jnp.zeros(n, bool), jnp.zeros(n, jnp.int32), rec)

    def cond(carry):
      t, _, _, done, _, _, _ = carry
      return (t < steps) & ~jnp.all(done)

    def body(carry):
      t, state, es, done, success, length, rec = carry
      action, es_next, manip = act(state.obs, es)
      executed = action if driver is None else driver(state.obs, action)
      nxt = env_step(state, executed)
      keep = lambda old, new: jnp.where(done.reshape(done.shape + (1,) * (new.ndim - 1)), old, new)
      if record:
        live = ~done
        rec = dict(rec, obs=rec["obs"].at[t].set(jnp.where(live[:, None], state.obs, 0.0)),
                   action=rec["action"].at[t].set(jnp.where(live[:, None], action, 0.0)),
                   manip=rec["manip"].at[t].set(jnp.where(live, manip, 0)),
                   pointer=rec["pointer"].at[t].set(jnp.where(live, state.info["subtask"], 0)),
                   valid=rec["valid"].at[t].set(live))
        if driver is not None:
          rec["driven"] = rec["driven"].at[t].set(jnp.where(live[:, None], executed, 0.0))
      if record_starts:  # the first scene of each manipulation the pointer moves on to
        pointer = nxt.info["subtask"]
        moved = ~done & (pointer != state.info["subtask"])
        new = jax.nn.one_hot(pointer, 8, dtype=bool) & ~rec["start_taken"] & moved[:, None]
        qpos = nxt.pipeline_state.physics.view.qpos
        rec = dict(rec, start_taken=rec["start_taken"] | new,
                   start_qpos=jnp.where(new[..., None], qpos[:, None, :], rec["start_qpos"]))
      state = jax.tree.map(keep, state, nxt)
      es = jax.tree.map(keep, es, es_next)
      success = success | (~done & (nxt.metrics["success"] > 0))
      length = length + (~done).astype(jnp.int32)
      done = done | (nxt.done > 0)
      return (t + 1, state, es, done, success, length, rec)

    t, state, es, done, success, length, rec = jax.lax.while_loop(cond, body, carry0)
    out = dict(success=success, length=length, subtask=carry0[1].info["subtask"],
               objective=state.pipeline_state.episode.reached > 0)
    if record:
      out.update({k: v for k, v in rec.items() if not k.startswith("start_")})
    if record_starts:
      out.update(start_qpos=rec["start_qpos"], start_taken=rec["start_taken"],
                 start_home=carry0[1].pipeline_state.episode.start)
    return out

  return jax.jit(run)


def rollout_cells(envs: Sequence, policy, episodes: int, key: jax.Array,
                  steps: Optional[int] = None) -> dict:
  """`episodes` episodes of each env in `envs` (one scene and step, e.g. skill episodes of
  different subtasks) in ONE compiled rollout: world i plays envs[i % K], reset from
  split(key, K * episodes)[i]. policy: init/act as make_rollout's. Returns
  {"cells": [{"episodes", "success", "mean_decisions", "max_decisions"}] in envs' order,
   "compile_s", "wall_s", "worlds", "env_steps", "decision_cap"}."""
  env = envs[0]
  n = episodes * len(envs)
  which = jnp.arange(n, dtype=jnp.int32) % len(envs)
  reset = mixed_reset(envs)
  cap = env.max_steps if steps is None else min(int(steps), env.max_steps)
  run = make_rollout(env, policy, steps=cap, reset=lambda keys: reset(keys, which))
  keys = jax.random.split(key, n)
  t0 = time.perf_counter()
  compiled = run.lower(keys).compile()
  compile_s = time.perf_counter() - t0
  t0 = time.perf_counter()
  out = jax.device_get(compiled(keys))
  wall = time.perf_counter() - t0
  which = np.asarray(which)
  cells = []
  for i in range(len(envs)):
    mine = which == i
    ok = out["success"][mine]
    lengths = out["length"][mine][ok]
    cells.append(dict(episodes=int(mine.sum()), success=float(ok.mean()),
                      objective=float(out["objective"][mine].mean()),
                      mean_decisions=float(lengths.mean()) if ok.any() else None,
                      max_decisions=int(out["length"][mine].max())))
  return dict(cells=cells, compile_s=compile_s, wall_s=wall, worlds=n,
              env_steps=int(out["length"].sum()), decision_cap=cap)
