"""LabEnv: the chemistry lab as a Brax environment, on MJX or C MuJoCo.

    env = LabEnv(subtasks=(1, 3, 5, 7), noise_cm=0.5, backend="mjx")   # skill episodes
    env = LabEnv(case=7, noise_cm=2.0, backend="mujoco")                # long horizon
    env = LabEnv(cases=(1, 2, 3, 4, 5, 6, 7), noise_cm=2.0)              # case drawn per episode
    env = LabEnv(subtasks=(1, 3, 5, 7), robot="panda")                  # the hand on a Panda arm
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    state = jax.jit(env.step)(state, jnp.zeros(4))
    state = jax.jit(env.reset_to)(key, case=jnp.int32(3), noise_cm=jnp.float32(1.5))

Long horizon: `cases=` draws the episode's case uniformly from the entries of `cases` at
every reset (from the reset key; a repeated case is drawn more often); `case=c` is
`cases=(c,)`. `reset_to(rng, case=None, noise_cm=None)` resets with a given case (long
horizon; any of 1..7, may be traced) and/or noise level (a number, a traced () level in
cm or a noise.NoiseLevel; default: the constructor's), so one compiled program can serve
every case and noise level. Steps depend on neither the case nor `cases`; the noise level
of an episode is data in state.info (noise.py), set at reset and kept by step.
With the same key: a noise level given as a number or a noise.NoiseLevel (also one picked
from a table by a traced index) gives bit-identical observations to LabEnv(noise_cm=n); a
case given as a Python int is LabEnv(case=c)'s reset bit for bit; a traced case (and the
case LabEnv(cases=...) draws) builds the same start scene as LabEnv(case=c) up to float32
rounding: XLA simplifies the start-scene arithmetic differently when the scene row is
data than when it is a constant (measured: last-bit differences, at most 3e-8 m, in a few
qpos entries). Resting contacts can amplify that over steps, so such episodes are equal
in distribution, not bit for bit (the former lax.switch over per-case envs under vmap did
not reproduce the unbatched start scenes bit for bit either).

robot="hand" (default) is the floating hand; robot="panda" carries the same hand on a
7-DoF Franka Panda arm whose controller makes the hand follow the same 4-d action, with
the same S (envs/lab/panda.py): every skill, planner and checkpoint runs on either.

One env step = one decision at 10 Hz (config.LabTiming). Episode state that must reset
with the scene (subtask, start position, latches, step counter) lives in
`state.pipeline_state.episode`, so Brax's AutoResetWrapper (which restores
pipeline_state and obs) restores it too; `state.info` mirrors it for readers:
  info["subtask"]     manipulation 1..7 of this episode; long horizon: the first needed
                      manipulation not yet done (the scene's progress, latched)
  info["truncation"]  1.0 when the episode ended at its time cap
  info["rng"]         key for the observation noise of the next step
  info["case"]        long horizon only: the episode's evaluation case 1..7 (int32)
  info["noise_cm"]    the episode's noise level in cm (float32), and info["noise_scale"]
                      (2,) float32: its clip bound n and sigma n / 3 in metres, which the
                      observation noise uses (noise.NoiseLevel; computed on the host in
                      float64 for a level given as a number, as before noise was data)
  metrics["success"]  1.0 once the episode's goal is met (the step that ends it)
`done` is 1 at success, at the time cap (with truncation 1), when a skill episode's hand
leaves 1.5 m around its start, or if the physics state stops being finite.
"""
from __future__ import annotations

from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State
from flax import struct

from envs.lab import cases as cases_mod
from envs.lab import noise as noise_mod
from envs.lab import observation, tasks
from envs.lab.config import ROBOTS, LabControl, LabThresholds, LabTiming
from envs.lab.physics import BACKENDS, PhysicsState, make_physics
from envs.lab.scene import load_scene
from envs.lab.starts import build_qpos, draw_hand_offset

DEFAULT_SUBTASKS = (1, 3, 5, 7)  # skill model 1's chain (HIKER's dual chain)
SUCCESS_BONUS = 1000.0
# ROMAN's per-step shaping weights (facts file, "Rewards")
W_APPROACH, W_GRIP, W_OBJECT, W_SUBGOAL, W_RETURN, W_PLANNER = 5e-4, 5e-4, 1e-3, 5e-3, 5e-4, 1e-3


@struct.dataclass
class EpisodeState:
  """Per-episode task state, all () float32/int32 unless noted."""

  subtask: jax.Array  # int32: skill subtask, or the long-horizon pointer
  steps: jax.Array  # int32 env steps taken
  closed: jax.Array  # latched gripper command (1 closed)
  start: jax.Array  # (3,) gripper start position
  approach_d0: jax.Array  # initial hand-to-target distance
  object_d0: jax.Array  # initial object-to-goal distance
  home_d_at_goal: jax.Array  # hand-to-start distance when the objective was first met
  reached: jax.Array  # objective met at some step (latched)
  activated: jax.Array  # button activated (latched)
  penalized: jax.Array  # insert-from-too-high penalty given


@struct.dataclass
class LabPipelineState:
  physics: PhysicsState
  episode: EpisodeState


class LabEnv(Env):
  """See module docstring. Attributes for other code:
  obs_layout (name -> slice of S), targets (names of the 11 targets of S), timing,
  control, thresholds, max_steps (episode cap in env steps), control_dt, scene,
  subtasks (skill episodes) or cases (long horizon; case = cases[0] when it is one case,
  else None), noise_cm (the default level), long_horizon, robot ("hand" or "panda"),
  start_bank (start_bank.StartBank or None: skill episodes start from its played scenes
  with probability played_start_fraction, else from placed ones), apart_start_fraction
  (this share of placed skill starts draws home apart from the hand, in the same jitter
  box, and closes the fingers in half of them, as a chain hands over).
  """

  def __init__(
      self,
      subtasks: Optional[Sequence[int]] = None,
      noise_cm: float = 0.5,
      backend: str = "mjx",
      case: Optional[int] = None,
      cases: Optional[Sequence[int]] = None,
      timing: LabTiming = LabTiming(),
      control: LabControl = LabControl(),
      thresholds: LabThresholds = LabThresholds(),
      nthread: Optional[int] = None,
      robot: str = "hand",
      start_bank=None,
      played_start_fraction: float = 0.5,
      apart_start_fraction: float = 0.0,
  ):
    if robot not in ROBOTS:
      raise ValueError(f"unknown robot {robot!r}; valid robots: {', '.join(ROBOTS)}")
    if backend not in BACKENDS:
      raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")
    if not isinstance(noise_cm, (int, float)) or not np.isfinite(noise_cm) or noise_cm < 0:
      raise ValueError(f"noise_cm must be a finite number >= 0 (centimetres), got {noise_cm!r}")
    if case is not None and cases is not None:
      raise ValueError("give either case= (one case) or cases= (a case drawn per episode), not both")
    if case is not None:
      if isinstance(case, bool) or case not in cases_mod.CASES:
        raise ValueError(f"case must be one of {cases_mod.CASES}, got {case!r}")
      cases = (int(case),)
    elif cases is not None:
      cases = tuple(cases)
      if not cases:
        raise ValueError("cases is empty; give one or more of 1..7")
      bad = [c for c in cases if isinstance(c, bool) or c not in cases_mod.CASES]
      if bad:
        raise ValueError(f"cases {bad} invalid; case must be one of {cases_mod.CASES}")
      cases = tuple(int(c) for c in cases)
    if cases is not None:
      if subtasks is not None:
        raise ValueError("give either subtasks= (skill episodes) or case=/cases= (long horizon), not both")
    else:
      subtasks = DEFAULT_SUBTASKS if subtasks is None else tuple(subtasks)
      if not subtasks:
        raise ValueError("subtasks is empty; give one or more of 1..7")
      bad = [s for s in subtasks if s not in tasks.SUBTASKS]
      if bad:
        raise ValueError(f"subtasks {bad} invalid; valid subtasks are 1..7 {tasks.SUBTASKS}")
      if len(set(subtasks)) != len(subtasks):
        raise ValueError(f"subtasks {subtasks} has duplicates; give each of 1..7 at most once")
    if start_bank is not None:
      if cases is not None:
        raise ValueError("start_bank is for skill episodes (subtasks=); long-horizon episodes play their starts")
      if not 0.0 <= played_start_fraction <= 1.0:
        raise ValueError(f"played_start_fraction must lie in [0, 1], got {played_start_fraction!r}")
    if not (isinstance(apart_start_fraction, (int, float)) and 0.0 <= apart_start_fraction <= 1.0):
      raise ValueError(f"apart_start_fraction must lie in [0, 1], got {apart_start_fraction!r}")
    if apart_start_fraction > 0 and cases is not None:
      raise ValueError("apart_start_fraction is for skill episodes (subtasks=), not cases")
    self.apart_start_fraction = float(apart_start_fraction)
    self.start_bank = start_bank  # start_bank.StartBank of played starts, or None
    self.played_start_fraction = float(played_start_fraction)
    self.subtasks = subtasks
    self.cases = cases
    self.case = cases[0] if cases is not None and len(cases) == 1 else None
    self.noise_cm = float(noise_cm)
    self.timing, self.control, self.thresholds = timing, control, thresholds
    self.robot = robot
    self.scene = load_scene(timing, control, robot)
    if start_bank is not None and start_bank.qpos.shape[1:] != self.scene.qpos0.shape:
      raise ValueError(f"the start bank's qpos has {start_bank.qpos.shape[1]} entries, robot {robot!r}'s "
                       f"scene {self.scene.qpos0.shape[0]}: record it with this robot")
    self.physics = make_physics(self.scene, backend, nthread=nthread)
    self._backend = backend
    self.long_horizon = cases is not None
    self.max_steps = timing.long_steps if self.long_horizon else timing.skill_steps
    self.control_dt = timing.control_dt
    self.obs_layout = dict(observation.OBS_LAYOUT)
    self.targets = observation.TARGETS

  # ------------------------------------------------------------------ Brax interface
  @property
  def observation_size(self) -> int:
    return observation.OBS_SIZE

  @property
  def action_size(self) -> int:
    return 4

  @property
  def backend(self) -> str:
    return self._backend

  @property
  def dt(self) -> float:
    return self.control_dt

  def reset(self, rng: jax.Array) -> State:
    return self.reset_to(rng)

  def reset_to(self, rng: jax.Array, case=None, noise_cm=None) -> State:
    """reset(rng) with a given case and/or noise level (see the module docstring).

    case: long horizon only; None draws it from `cases` (as reset does), else a case
    1..7 (an int, checked, or a traced int32 scalar; any of 1..7, not only `cases`; a
    traced value outside 1..7 is clamped into it). noise_cm: None (the constructor's
    level), a number >= 0, a traced () level in cm, or a noise.NoiseLevel."""
    k_sub, k_scene, k_noise, k_next = jax.random.split(rng, 4)
    if case is not None and not self.long_horizon:
      raise ValueError("reset_to(case=...) needs a long-horizon LabEnv (case= or cases=)")
    lvl = noise_mod.level(self.noise_cm if noise_cm is None else noise_cm)
    if self.long_horizon:
      if case is None:
        if len(self.cases) == 1:
          case = self.cases[0]
        else:
          case = jax.random.choice(k_sub, jnp.asarray(self.cases, jnp.int32))
      elif isinstance(case, (int, np.integer)) and not isinstance(case, bool):
        if case not in cases_mod.CASES:
          raise ValueError(f"case must be one of {cases_mod.CASES}, got {case!r}")
        case = int(case)
      else:
        case = jnp.asarray(case)
        if case.shape != () or not jnp.issubdtype(case.dtype, jnp.integer):
          raise ValueError(f"case must be an integer scalar 1..7, got {case!r}")
        case = jnp.clip(case.astype(jnp.int32), 1, 7)
      if isinstance(case, int):
        spec = jnp.asarray(cases_mod.CASE_STARTS[case - 1])
        subtask = jnp.int32(8 - case)
      else:
        spec = jnp.asarray(cases_mod.CASE_STARTS)[case - 1]
        subtask = (8 - case).astype(jnp.int32)
      case = jnp.asarray(case, jnp.int32)
    else:
      subtask = jax.random.choice(k_sub, jnp.asarray(self.subtasks, jnp.int32))
      spec = jnp.asarray(cases_mod.SUBTASK_STARTS)[subtask - 1]
    qpos, hand_offset = build_qpos(self.scene, self.thresholds, spec, k_scene)
    home_shift, closed0 = jnp.zeros(3), jnp.float32(0.0)
    if self.apart_start_fraction > 0:  # (skill episodes only: the constructor checks)
      k_apart, k_home, k_fingers = jax.random.split(jax.random.fold_in(k_scene, 2), 3)
      apart = jax.random.uniform(k_apart) < self.apart_start_fraction
      home_shift = jnp.where(apart, draw_hand_offset(k_home) - hand_offset, 0.0)
      closed0 = (apart & (jax.random.uniform(k_fingers) < 0.5)).astype(jnp.float32)
      fingers = self.scene.finger_travel * (1.0 - closed0)
      qpos = qpos.at[self.scene.q_fingers : self.scene.q_fingers + 2].set(fingers)
    if self.start_bank is not None:  # (skill episodes only: the constructor checks)
      # a share of the episodes starts from a scene the chain played (start_bank.py)
      k_pick, k_use = jax.random.split(jax.random.fold_in(k_scene, 1))
      bank_qpos, bank_home, available = self.start_bank.sample(subtask, k_pick)
      played = available & (jax.random.uniform(k_use) < self.played_start_fraction)
      qpos = jnp.where(played, bank_qpos, qpos)
      closed0 = jnp.where(played, 0.0, closed0)
    phys = self.physics.init(qpos)
    f = tasks.facts(self.scene, self.thresholds, phys.view)
    # "home" of S: where the hand starts, or for a played start the chain's own start
    placed_home = f.grip + home_shift  # the hand's start, or for an apart start its own draw
    start = placed_home if self.start_bank is None else jnp.where(played, bank_home, placed_home)
    target = tasks.approach_target(self.scene, f, subtask)
    obj, goal, _ = tasks.object_and_goal(self.scene, f, subtask)
    ep = EpisodeState(
        subtask=subtask,
        steps=jnp.int32(0),
        closed=closed0,
        start=start,
        approach_d0=jnp.linalg.norm(target - f.grip),
        object_d0=jnp.linalg.norm(goal - obj),
        home_d_at_goal=jnp.float32(1.0),
        reached=jnp.float32(0.0),
        activated=jnp.float32(0.0),
        penalized=jnp.float32(0.0),
    )
    if self.long_horizon:
      ep = ep.replace(subtask=self._advance(ep.subtask, tasks.predicates(self.scene, self.thresholds, f), ep.activated))
    obs = observation.observe(self.scene, f, ep.closed, ep.activated, ep.start, k_noise, lvl)
    zero = jnp.float32(0.0)
    info = {"subtask": ep.subtask, "truncation": zero, "rng": k_next}
    if self.long_horizon:
      info["case"] = case
    info["noise_cm"] = jnp.asarray(lvl.cm, jnp.float32)
    info["noise_scale"] = jnp.stack([jnp.asarray(lvl.bound, jnp.float32), jnp.asarray(lvl.sigma, jnp.float32)])
    return State(
        pipeline_state=LabPipelineState(phys, ep),
        obs=obs,
        reward=zero,
        done=zero,
        metrics={"success": zero},
        info=info,
    )

  def step(self, state: State, action: jax.Array) -> State:
    action = jnp.asarray(action)
    if action.shape != (4,):
      raise ValueError(
          f"action must have shape (4,) (3 accelerations in [-1, 1] + gripper command), got "
          f"{action.shape}; for a batch wrap step in jax.vmap")
    s, th, c = self.scene, self.thresholds, self.control
    ps: LabPipelineState = state.pipeline_state
    ep = ps.episode
    grip_cmd = action[3]
    closed = jnp.where(grip_cmd < c.close_below, 1.0, jnp.where(grip_cmd > c.open_above, 0.0, ep.closed))
    finger = 1.0 - 2.0 * closed
    ctrl = jnp.concatenate([jnp.clip(action[:3], -1.0, 1.0), jnp.stack([finger, finger])])
    phys = self.physics.step(ps.physics, ctrl)

    f = tasks.facts(s, th, phys.view)
    p = tasks.predicates(s, th, f)
    activated = jnp.maximum(ep.activated, p["button_pressed"].astype(jnp.float32))
    d_home = jnp.linalg.norm(f.grip - ep.start)
    steps = ep.steps + 1

    if self.long_horizon:
      subtask = self._advance(ep.subtask, p, activated)
      success = p["vial_in_rack"] & p["rack_near_conveyor"] & (activated > 0) & (d_home <= th.long_return_radius)
      reward = W_PLANNER * jnp.sum(tasks.progress_terms(p, f, activated))
      ep = ep.replace(subtask=subtask)
      left = jnp.bool_(False)
    else:
      subtask = ep.subtask
      obj_now = tasks.objectives(p, activated)[subtask - 1]
      first = obj_now & (ep.reached == 0)
      reached = jnp.maximum(ep.reached, obj_now.astype(jnp.float32))
      home_d_at_goal = jnp.where(first, jnp.maximum(d_home, th.return_radius), ep.home_d_at_goal)
      success = obj_now & (reached > 0) & (d_home <= th.return_radius)
      target = tasks.approach_target(s, f, subtask)
      obj, goal, has_obj = tasks.object_and_goal(s, f, subtask)
      progress = jnp.stack([f.drawer_frac, jnp.float32(0), f.door_frac])[jnp.minimum(subtask - 1, 2)]
      subgoal = jnp.where((subtask == 1) | (subtask == 3), jnp.clip(progress, 0, 1), obj_now.astype(jnp.float32))
      # Pick & Insert: releasing the vial above a hole from too high (one-off)
      released = (ep.closed > 0) & (closed == 0)
      over_hole = jnp.any(jnp.all(jnp.abs(f.vial_bottom[None, :2] - f.holes_xy) <= 0.02, axis=-1))
      too_high = (f.vial_bottom[2] - (f.rack[2] + s.rack_base_half_z)) > th.insert_too_high
      penalty = (subtask == 5) & released & over_hole & too_high & (ep.penalized == 0)
      reward = (
          W_APPROACH * (1.0 - reached) * tasks.normalised_closeness(jnp.linalg.norm(target - f.grip), ep.approach_d0)
          + W_GRIP * closed * jnp.sum(f.finger_force)
          + W_OBJECT * has_obj * tasks.normalised_closeness(jnp.linalg.norm(goal - obj), ep.object_d0)
          + W_SUBGOAL * subgoal
          + W_RETURN * reached * tasks.normalised_closeness(d_home, home_d_at_goal)
          - th.insert_penalty * penalty
      )
      ep = ep.replace(reached=reached, home_d_at_goal=home_d_at_goal,
                      penalized=jnp.maximum(ep.penalized, penalty.astype(jnp.float32)))
      left = d_home > th.leave_radius

    finite = jnp.all(jnp.isfinite(phys.view.qpos)) & jnp.all(jnp.isfinite(phys.view.qvel))
    capped = steps >= self.max_steps
    terminal = success | left | ~finite
    done = terminal | capped
    reward = jnp.where(finite, reward, 0.0) + SUCCESS_BONUS * success
    ep = ep.replace(steps=steps, closed=closed, activated=activated)

    k_noise, k_next = jax.random.split(state.info["rng"])
    obs = observation.observe(s, f, closed, activated, ep.start, k_noise, self._noise(state.info))
    obs = jnp.where(finite, obs, 0.0)
    info = dict(state.info)
    info.update(subtask=ep.subtask, truncation=(capped & ~terminal).astype(jnp.float32), rng=k_next)
    metrics = dict(state.metrics)
    metrics.update(success=success.astype(jnp.float32))
    return state.replace(
        pipeline_state=LabPipelineState(phys, ep), obs=obs, reward=reward.astype(jnp.float32),
        done=done.astype(jnp.float32), metrics=metrics, info=info,
    )

  # ------------------------------------------------------------------ helpers
  def _noise(self, info) -> noise_mod.NoiseLevel:
    """The episode's noise level from state.info (the constructor's if info lacks it)."""
    if "noise_scale" not in info:
      return noise_mod.level(self.noise_cm)
    scale = info["noise_scale"]
    return noise_mod.NoiseLevel(cm=info.get("noise_cm", jnp.float32(self.noise_cm)), bound=scale[0], sigma=scale[1])

  def _advance(self, pointer, p, activated):
    """Long horizon: move the pointer past every manipulation that is done, in order."""
    done = tasks.chain_done(p, activated)
    for k in range(1, 8):
      pointer = jnp.where((pointer == k) & done[k - 1] & (k < 7), k + 1, pointer)
    return pointer.astype(jnp.int32)

  def facts(self, state: State) -> tasks.Facts:
    """True (noise-free) scene quantities of an unbatched state, for experts and tests."""
    return tasks.facts(self.scene, self.thresholds, state.pipeline_state.physics.view)

  def predicates(self, state: State) -> dict:
    """Scene predicates of an unbatched state (see tasks.predicates)."""
    return tasks.predicates(self.scene, self.thresholds, self.facts(state))
