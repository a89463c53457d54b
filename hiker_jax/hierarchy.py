"""The hierarchy: dual-chain partition, skill mixing, and the planner's environment.

HIKER (paper III-A, IV-B): skill model 1 learns manipulations 1, 3, 5, 7 and skill model 2
learns 2, 4, 6; an MLP planner on the same state S outputs beta (2,) and the robot
executes w1 a_skill1 + w2 a_skill2 with (w1, w2) = softmax(beta). ROMAN (facts file): seven
skills, one per manipulation, and a planner whose 7 outputs are clamped to [0, 1], times 10,
softmaxed into the mixing weights.

The planner is trained by the SAME PPO + GAIL + BC trainer as the skills: `MixedSkillEnv`
is a Brax environment whose action is the planner's output. Its step computes the frozen
skills' deterministic actions (policy means, each with its own observation normaliser) on
the current state S, mixes them and steps the lab. The skills' parameters are constants of
the environment, so they never reach the planner's optimiser.

    env = make_planner_env(configs.get("planner"))     # skills from config.skill_runs
    w = mixing_weights(beta)                           # (..., 2)
    a = mix_actions(w, skill_actions)                  # (..., K) x (..., K, 4) -> (..., 4)

Scale of HIKER's logits (our choice, documented): the trainer hands the environment the
planner's action clipped to [-1, 1], as ML-Agents does. softmax(beta) of clipped logits
could not put more than 0.88 on one skill, and 12 % of the other skill's gripper command
(open vs close) already keeps the mixed command inside the (-0.9, 0.9) dead band. We use
softmax(HIKER_LOGIT_SCALE * beta) with scale 5: logits in [-5, 5], the same spread of 10
that ROMAN's clamp-to-[0, 1]-times-10 gives, so either planner can select one skill
(weight 1 - 5e-5 for HIKER, 1 - 2.7e-4 for ROMAN at the extremes).
"""
from __future__ import annotations

import os
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from hiker_jax import _quiet_mjx  # noqa: F401  (before brax, which imports mujoco.mjx)
from brax.envs.base import Env, State, Wrapper

from hiker_jax import configs

HIKER_LOGIT_SCALE = 5.0
ROMAN_LOGIT_SCALE = 10.0  # facts file: ROMAN's planner outputs, clamped to [0, 1], times 10

# Dual chain (paper IV-A): which HIKER skill model (1 or 2) owns each manipulation.
HIKER_CHAINS: dict[int, tuple[int, ...]] = {1: configs.CHAINS["skill1"], 2: configs.CHAINS["skill2"]}
SUBTASK_TO_CHAIN: dict[int, int] = {s: k for k, chain in HIKER_CHAINS.items() for s in chain}
# ROMAN: skill k learns manipulation k alone.
ROMAN_SKILLS: dict[int, tuple[int, ...]] = {k: (k,) for k in range(1, 8)}

MIXINGS = tuple(configs.MIXINGS)  # ("hiker", "roman")
NUM_SKILLS = dict(configs.MIXINGS)  # mixing -> number of skills (planner outputs)

PLANNER_DEMOS = configs.PLANNER_DEMOS
PLANNER_DEMOS_COMMAND = (
    "python -m envs.lab.demos --cases 1 2 3 4 5 6 7 --episodes 20 --noise 0.5 --out {path}"
)


# ------------------------------------------------------------------------------ partition
def chain_of(subtask):
    """Manipulation 1..7 -> HIKER skill model 1 (odd) or 2 (even); works on ints and arrays."""
    if isinstance(subtask, (int, np.integer)):
        if subtask not in SUBTASK_TO_CHAIN:
            raise ValueError(f"subtask {subtask!r} is not a manipulation; valid: 1..7")
        return SUBTASK_TO_CHAIN[int(subtask)]
    return 2 - (jnp.asarray(subtask) % 2)


def skill_subtasks(mixing: str) -> dict[int, tuple[int, ...]]:
    """Skill number (1-based, the planner's output order) -> the manipulations it learned."""
    _check_mixing(mixing)
    return dict(HIKER_CHAINS) if mixing == "hiker" else dict(ROMAN_SKILLS)


def skill_of(subtask, mixing: str):
    """The skill (1-based) the planner should select for a manipulation (int or array)."""
    _check_mixing(mixing)
    return chain_of(subtask) if mixing == "hiker" else subtask


def _check_mixing(mixing: str) -> None:
    if mixing not in MIXINGS:
        raise ValueError(f"unknown mixing {mixing!r}; valid: {', '.join(MIXINGS)}")


# ------------------------------------------------------------------------------ mixing
def mixing_weights(logits: jax.Array, scale: float = HIKER_LOGIT_SCALE) -> jax.Array:
    """HIKER: (..., 2) planner outputs beta -> softmax(scale * beta), (..., 2), rows sum to 1."""
    return jax.nn.softmax(scale * logits, axis=-1)


def roman_weights(outputs: jax.Array) -> jax.Array:
    """ROMAN: (..., 7) planner outputs -> softmax(10 * clamp(outputs, 0, 1)), (..., 7)."""
    return jax.nn.softmax(ROMAN_LOGIT_SCALE * jnp.clip(outputs, 0.0, 1.0), axis=-1)


def weights(mixing: str, planner_action: jax.Array) -> jax.Array:
    """The mixing weights of `mixing` ("hiker" | "roman") for planner outputs (..., K)."""
    _check_mixing(mixing)
    return mixing_weights(planner_action) if mixing == "hiker" else roman_weights(planner_action)


def mix_actions(weights_: jax.Array, actions: jax.Array) -> jax.Array:
    """sum_k w_k a_k: weights (..., K), skill actions (..., K, A) -> (..., A)."""
    if weights_.shape[-1] != actions.shape[-2]:
        raise ValueError(f"{weights_.shape[-1]} weights for {actions.shape[-2]} skill actions")
    return jnp.einsum("...k,...ka->...a", weights_, actions)


def executed_weights(mixing: str, planner_action: jax.Array) -> jax.Array:
    """The weights a planner output (..., K) executes: the environment clips it to [-1, 1]."""
    return weights(mixing, jnp.clip(planner_action, -1.0, 1.0))


def initial_weights(batch_shape: tuple, k: int) -> jax.Array:
    """A memory planner's previous weights at a reset: uniform, (*batch_shape, k)."""
    return jnp.full(tuple(batch_shape) + (k,), 1.0 / k, jnp.float32)


def planner_input(obs: jax.Array, previous_weights: jax.Array) -> jax.Array:
    """A memory planner's input: S (..., D) and its previous step's weights (..., K)."""
    return jnp.concatenate([obs, previous_weights.astype(obs.dtype)], axis=-1)


def planner_targets(subtask: np.ndarray, mixing: str) -> np.ndarray:
    """Behaviour-cloning targets of the planner for labelled states, (N,) -> (N, K) float32.

    The target selects the skill owning the step's manipulation with the largest output the
    environment accepts (actions reach it clipped to [-1, 1]): HIKER +1 for the labelled
    chain and -1 for the other (weight 1 - 5e-5); ROMAN 1 for the labelled skill, 0 for the
    six others (outputs are clamped to [0, 1]; weight 1 - 2.7e-4)."""
    subtask = np.asarray(subtask, np.int64)
    bad = sorted(set(subtask.tolist()) - set(range(1, 8)))
    if bad:
        raise ValueError(f"planner demonstrations: subtask labels {bad} invalid; valid: 1..7")
    k = NUM_SKILLS[mixing]
    index = np.asarray(skill_of(subtask, mixing)) - 1
    onehot = np.eye(k, dtype=np.float32)[index]
    return (2.0 * onehot - 1.0) if mixing == "hiker" else onehot


# ------------------------------------------------------------------------------ environments
class MixedSkillEnv(Wrapper):
    """The planner's environment: action = planner output (K,), step = mix the frozen skills.

    skills: K objects with `mean(obs (..., D)) -> (..., 4)` (policy_io.Policy), in the
    planner's output order. Each skill's action is clipped to the action range [-1, 1]
    (what it was trained to act with) before mixing, so the mix stays in range.
    observation = the lab's state S; state, reward, done, info and metrics are the lab's.
    memory=True (config.planner_memory): observation = [S, the weights the previous step
    executed] (D + K,), uniform after a reset, so the planner can tell "still finishing the
    last manipulation" from "starting the next" where S alone looks the same. The memory
    lives in the observation, so resets (rollout.step_with_fresh_reset) restore it.
    """

    def __init__(self, env: Env, skills: Sequence, mixing: str, memory: bool = False):
        super().__init__(env)
        _check_mixing(mixing)
        if len(skills) != NUM_SKILLS[mixing]:
            raise ValueError(f"mixing {mixing!r} needs {NUM_SKILLS[mixing]} skills, got {len(skills)}")
        self.skills = tuple(skills)
        self.mixing = mixing
        self.memory = bool(memory)

    @property
    def action_size(self) -> int:
        return len(self.skills)

    @property
    def observation_size(self) -> int:
        return self.env.observation_size + (len(self.skills) if self.memory else 0)

    def skill_actions(self, obs: jax.Array) -> jax.Array:
        """(..., D) -> (..., K, 4): every skill's deterministic action, clipped to [-1, 1]."""
        return jnp.stack([jnp.clip(s.mean(obs), -1.0, 1.0) for s in self.skills], axis=-2)

    def mixed_action(self, obs: jax.Array, planner_action: jax.Array) -> jax.Array:
        """S (..., D) and the planner's outputs (..., K) -> the executed action (..., 4)."""
        return mix_actions(executed_weights(self.mixing, planner_action), self.skill_actions(obs))

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        if not self.memory:
            return state
        return state.replace(obs=planner_input(state.obs, initial_weights(state.obs.shape[:-1], len(self.skills))))

    def step(self, state: State, action: jax.Array) -> State:
        if not self.memory:
            return self.env.step(state, self.mixed_action(state.obs, action))
        lab_state = state.replace(obs=state.obs[..., :self.env.observation_size])
        nxt = self.env.step(lab_state, self.mixed_action(lab_state.obs, action))
        return nxt.replace(obs=planner_input(nxt.obs, executed_weights(self.mixing, action)))


def check_cases(cases: Sequence[int]) -> tuple[int, ...]:
    cases = tuple(int(c) for c in cases)
    bad = [c for c in cases if c not in range(1, 8)]
    if not cases or bad:
        raise ValueError(f"cases {list(cases)} invalid; give one or more of 1..7")
    return cases


def make_long_horizon_env(cases: Sequence[int], noise_cm: float, backend: str, robot: str = "hand") -> Env:
    """A LabEnv of long-horizon episodes whose case is drawn uniformly from `cases` at
    every reset (LabEnv(cases=...); one case: LabEnv(case=c), the same episodes).
    robot: "hand" or "panda" (LabEnv's)."""
    from envs.lab import LabEnv

    cases = check_cases(cases)
    if len(cases) == 1:
        return LabEnv(case=cases[0], noise_cm=noise_cm, backend=backend, robot=robot)
    return LabEnv(cases=cases, noise_cm=noise_cm, backend=backend, robot=robot)


# ------------------------------------------------------------------------------ planner set-up
def load_skills(config: configs.TrainConfig, observation_size: int):
    """The frozen skills of a planner config, from config.skill_runs, checked for fit."""
    from hiker_jax import policy_io

    expected = skill_subtasks(config.mixing)
    if len(config.skill_runs) != len(expected):
        raise configs.ConfigError(
            f"{config.name}: mixing {config.mixing!r} needs {len(expected)} skill_runs, got "
            f"{len(config.skill_runs)}")
    skills = []
    for k, path in enumerate(config.skill_runs, start=1):
        skills.append(policy_io.load_policy(
            path, observation_size=observation_size, action_size=4, subtasks=expected[k],
            network=config.skill_network or None,
            train_hint=skill_train_command(config.mixing, k, path)))
    return skills


def skill_train_command(mixing: str, k: int, path: str) -> str:
    name = f"skill{k}" if mixing == "hiker" else f"roman_skill{k}"
    return f"python train.py --config {name} --out {path}"


def make_planner_env(config: configs.TrainConfig) -> MixedSkillEnv:
    """The planner's training environment: long-horizon episodes over config.cases, with the
    frozen skills of config.skill_runs mixed by config.mixing."""
    lab = make_long_horizon_env(config.cases, config.noise_cm, config.backend, config.robot)
    return MixedSkillEnv(lab, load_skills(config, lab.observation_size), config.mixing, config.planner_memory)


def load_planner_demos(config: configs.TrainConfig):
    """The long-horizon expert's demonstrations (envs.lab.demos, recorded with --cases)
    with the planner's BC targets as actions: each step is labelled with the skill that
    owns the manipulation the expert acted on (`manip`; HIKER: its chain)."""
    from hiker_jax.rl.bc import Demonstrations

    path = config.demos
    if not os.path.exists(path):
        raise FileNotFoundError(
            f"planner demonstration file {path} not found; make it with: {planner_demos_command(path)}")
    from envs.lab import demos as lab_demos

    try:
        data = lab_demos.load(path)
    except lab_demos.DemoFileError as e:  # malformed: as train.py reports a missing file
        raise FileNotFoundError(str(e)) from None
    if data.meta.get("kind") != "cases":
        raise configs.ConfigError(
            f"{path} holds {data.meta.get('kind')!r} demonstrations; the planner needs long-horizon ones "
            f"(kind 'cases'): {planner_demos_command(path)}")
    manip = np.asarray(data.manip, np.int32)
    obs, targets = np.asarray(data.obs, np.float32), planner_targets(manip, config.mixing)
    if config.planner_memory:
        obs = np.concatenate([obs, previous_target_weights(targets, data.episode_start, config.mixing)], axis=1)
    return Demonstrations(
        obs=obs,
        actions=targets,
        subtask=manip,
        episode_start=np.asarray(data.episode_start, bool),
    )


def previous_target_weights(targets: np.ndarray, episode_start: np.ndarray, mixing: str) -> np.ndarray:
    """A memory planner's previous weights along labelled episodes (teacher forcing): the
    weights of the previous row's BC target, uniform at each episode's first row.
    targets (N, K), episode_start (N,) bool -> (N, K) float32."""
    k = targets.shape[1]
    previous = np.asarray(weights(mixing, jnp.asarray(targets)), np.float32)
    previous = np.concatenate([np.full((1, k), 1.0 / k, np.float32), previous[:-1]])
    previous[np.asarray(episode_start, bool)] = 1.0 / k
    return previous


def planner_demos_command(path: str) -> str:
    from envs.lab import demos as lab_demos

    default = lab_demos.DEFAULT_SETS.get(os.path.basename(path))
    if default is not None:
        return default.replace("envs/lab/data/" + os.path.basename(path), path)
    return PLANNER_DEMOS_COMMAND.format(path=path)
