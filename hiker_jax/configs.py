"""Training configurations: one typed, frozen dataclass instance per `--config` name.

Names: `skill1` and `skill2` are HIKER's skill models (DyKAN actor and critics, grid step
0.1) on the two chains; `<chain>_<variant>` are the paper's Fig. 4 ablations and
baselines for each chain (`python train.py --list`). ROMAN's ML-Agents hyperparameters
(facts file, "Training set-up") are the defaults; the batch shape is ROMAN's too on an
accelerator: 1024 worlds x 10 steps = its buffer of 10240 decisions, split into 10
minibatches of its batch size 1024, 3 epochs.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Optional

# HIKER's dual chain (section IV-A).
CHAINS: dict[str, tuple[int, ...]] = {"skill1": (1, 3, 5, 7), "skill2": (2, 4, 6)}
DEFAULT_DEMOS = {"skill1": "envs/lab/data/chain1.npz", "skill2": "envs/lab/data/chain2.npz"}

HIKER_HIDDEN = (16, 16, 16)  # paper V-A: three 16-wide DyKAN hidden layers
ROMAN_HIDDEN = (256, 256, 256)  # paper V-A / ROMAN: three 256-wide hidden layers
BACKENDS = ("auto", "mjx", "mujoco")
ROBOTS = ("hand", "panda")  # envs.lab.config.ROBOTS (configs stays free of MuJoCo imports)


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    name: str
    # --- task -------------------------------------------------------------------------
    subtasks: tuple[int, ...] = (1, 3, 5, 7)
    noise_cm: float = 0.5
    backend: str = "auto"  # auto: "mjx" on an accelerator, "mujoco" (C MuJoCo) on CPU
    robot: str = "hand"  # "hand" (floating) or "panda" (the same hand on a Franka arm, envs/lab/panda.py)
    # Skill episodes: a start bank of scenes the long-horizon chain played
    # (python -m envs.lab.start_bank); this share of episodes starts from it. "" = placed only.
    start_bank: str = ""
    played_start_fraction: float = 0.5
    # Skill episodes: this share of placed starts draws home apart from the hand and closes
    # the fingers in half of them, as a chain's handover does (envs/lab/env.py, LabEnv).
    apart_start_fraction: float = 0.0
    init_from: str = ""  # fine-tuning: a run dir (its latest checkpoint's learned parts) or an export (its actor)
    demos: str = DEFAULT_DEMOS["skill1"]
    # Skills: behaviour cloning reads this set instead of `demos` (e.g. python -m
    # hiker_jax.dagger: the learner's states labelled by the expert); GAIL keeps `demos`.
    bc_demos: str = ""
    # --- hierarchy (planner configs only; see hiker_jax/hierarchy.py) -------------------
    mixing: str = ""  # "hiker" (2 softmax weights) or "roman" (7 weights); "" = a skill
    cases: tuple[int, ...] = ()  # long-horizon cases drawn per episode (planners)
    skill_runs: tuple[str, ...] = ()  # frozen skills' run dirs, in the planner's output order
    skill_network: str = ""  # actor network the skills must have ("" = any)
    # The planner also sees its previous step's mixing weights (K,), uniform at a reset:
    # a one-step memory (not in the paper; hiker_jax/hierarchy.py, MixedSkillEnv).
    planner_memory: bool = False
    # --- networks (names from hiker_jax.nn.registry.NAMES) -----------------------------
    actor_network: str = "dykan"
    critic_network: str = "dykan"
    hidden: tuple[int, ...] = HIKER_HIDDEN
    grid_step: Optional[float] = 0.1  # DyKAN / KAN grid spacing lambda
    max_basis: Optional[int] = None  # None: the registry's default
    rank: Optional[int] = None  # None: the registry's default
    # DyKAN: Algorithm 1's step_incre, optimiser steps between merges of the pending sets
    # into B (the first merge at this step); None: the network's default (10)
    merge_interval: Optional[int] = None
    init_log_std: float = -1.0986  # log(1/3): ML-Agents' std 1 on actions it divides by 3
    # --- PPO (ROMAN / ML-Agents) -------------------------------------------------------
    num_envs: Optional[int] = None  # None: 1024 on an accelerator, cpu_num_envs on CPU
    cpu_num_envs: int = 8
    unroll_length: int = 10
    num_minibatches: int = 10
    num_epochs: int = 3
    total_env_steps: int = 16_000_000  # ROMAN trained each skill for 16 M to 320 M steps
    learning_rate: float = 3e-4
    # The actor's (and log std's) Adam rate; None: learning_rate (the critics keep that).
    actor_learning_rate: Optional[float] = None
    # True: the PPO Adam rates (actor and critics) fall linearly to 0 over total_env_steps
    # and stay there (CleanRL's anneal_lr); behaviour cloning keeps its own decay (bc_steps).
    anneal_learning_rate: bool = False
    max_grad_norm: float = 0.5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    value_clip: bool = False  # True: clip value updates to +-clip_epsilon (PPO2 style)
    entropy_cost: float = 5e-3
    value_cost: float = 0.5
    normalize_advantage: bool = True
    normalize_observations: bool = True
    # --- reward: r = extrinsic_strength * r_e + gail_strength * r_i --------------------
    extrinsic_strength: float = 0.1
    gail_strength: float = 1.0
    gail_hidden: tuple[int, ...] = (128, 128)  # ML-Agents: encoding_size 128, 2 layers
    gail_learning_rate: float = 3e-4
    gail_gradient_penalty: float = 10.0  # ML-Agents' GAIL gradient-penalty weight
    # --- behaviour cloning -------------------------------------------------------------
    bc_strength: float = 0.5
    bc_steps: int = 800_000
    # BC's weight falls linearly to this share and stays (0: BC ends at bc_steps; skill
    # 2's GPU fine-tune collapsed within 10 iterations of that).
    bc_floor: float = 0.0
    # Optional supervised start (not in ROMAN/ML-Agents): this many BC steps on the demos,
    # minibatches of the PPO minibatch size, before the first rollout; the observation
    # normaliser starts from the demonstration states. 0 = off.
    bc_pretrain_steps: int = 0
    bc_pretrain_learning_rate: float = 1e-3
    # The first this-many iterations update the critics and the discriminator only (the
    # actor, its log std, its optimiser states and the normaliser stay as they start):
    # fresh critics give noise advantages, and full-size PPO steps on them undo a BC start
    # (approx_kl 0.17 in the first H100 interval, windowed success 0.76 -> 0.08). 0 = off.
    critic_warmup_iterations: int = 0
    # Keep the observation normaliser as the BC start set it (the demonstration states'
    # statistics) instead of updating it with every rollout: a BC-started DyKAN actor
    # loses most of its success when the rollouts shift its input statistics under it
    # (results/cpu-2026-12-12/bc_start_study.json.gz). Needs bc_pretrain_steps > 0.
    freeze_obs_stats: bool = False
    # --- run ---------------------------------------------------------------------------
    seed: int = 0
    log_every_iterations: int = 10
    checkpoint_every_iterations: int = 200
    keep_checkpoints: int = 3
    max_minutes: Optional[float] = None  # stop (with a checkpoint) after this wall time in train()

    @property
    def chain(self) -> str:
        return self.name.split("_", 1)[0]

    @property
    def is_planner(self) -> bool:
        return bool(self.mixing)

    @property
    def dual_chain(self) -> bool:
        return self.chain in CHAINS

    def resolved_num_envs(self, on_accelerator: bool) -> int:
        if self.num_envs is not None:
            return self.num_envs
        return 1024 if on_accelerator else self.cpu_num_envs

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class ConfigError(ValueError):
    """Bad config name, key or value; the message is one line that lists what is valid."""


# ------------------------------------------------------------------------------------
# The named configs.

# Fields only the host loop reads (rl/loop.py: when to log, checkpoint and stop; the seed
# becomes the init key, an argument): the compiled training programs never see them.
HOST_ONLY_FIELDS = ("seed", "log_every_iterations", "checkpoint_every_iterations", "keep_checkpoints",
                    "max_minutes")


def program_part(config: TrainConfig) -> TrainConfig:
    """The config with its host-only fields at their defaults: two configs that differ only
    there compile to the same training programs (rl.trainer.make_trainer keys its compile
    cache on this, so a resume with another max_minutes reuses the compiled iteration)."""
    defaults = TrainConfig(name=config.name)
    return dataclasses.replace(config, **{f: getattr(defaults, f) for f in HOST_ONLY_FIELDS})


def _variant(chain: str, **fields) -> TrainConfig:
    subtasks = CHAINS[chain]
    return TrainConfig(subtasks=subtasks, demos=DEFAULT_DEMOS[chain], **fields)


def _fig4_variants(chain: str) -> dict[str, TrainConfig]:
    mlp = dict(hidden=ROMAN_HIDDEN, grid_step=None)
    variants = {
        "dykan_0.2": dict(actor_network="dykan", critic_network="dykan", grid_step=0.2),
        "dykan_0.1": dict(actor_network="dykan", critic_network="dykan", grid_step=0.1),
        "dykan_0.05": dict(actor_network="dykan", critic_network="dykan", grid_step=0.05),
        "dykan_no_dyt": dict(actor_network="dykan_no_dyt", critic_network="dykan_no_dyt"),
        "kan_frozen": dict(actor_network="kan_frozen", critic_network="kan_frozen"),
        "kan_qr": dict(actor_network="kan_qr", critic_network="kan_qr"),
        "kan_qr_pivot": dict(actor_network="kan_qr_pivot", critic_network="kan_qr_pivot"),
        "kan_qr_trainbase": dict(actor_network="kan_qr_trainbase", critic_network="kan_qr_trainbase"),
        "mlp": dict(actor_network="mlp", critic_network="mlp", **mlp),
        # GTHSL-like: MLP actor without task id, one critic head per subtask.
        "multi_critic": dict(actor_network="mlp", critic_network="multi_critic", **mlp),
        "mlp_dyt": dict(actor_network="mlp_dyt", critic_network="mlp_dyt", **mlp),
    }
    return {f"{chain}_{v}": _variant(chain, name=f"{chain}_{v}", **f) for v, f in variants.items()}


# The hierarchy (paper IV-A, V-C): planners over frozen skills, and ROMAN's baseline.
MIXINGS: dict[str, int] = {"hiker": 2, "roman": 7}  # mixing -> number of skills
ALL_CASES = (1, 2, 3, 4, 5, 6, 7)
PLANNER_DEMOS = "envs/lab/data/planner.npz"  # python -m envs.lab.demos --cases 1 2 3 4 5 6 7 ...


def _hierarchy_configs() -> dict[str, TrainConfig]:
    mlp = dict(actor_network="mlp", critic_network="mlp", hidden=ROMAN_HIDDEN, grid_step=None)
    # Planners: MLP 3 x 256 (paper V-C: "the same hidden layers" as ROMAN's planner) on the
    # long-horizon task over all cases, with the planner's progress reward. ROMAN trained its
    # planner 240 M steps with behaviour cloning for the first 2.4 M (facts file).
    # subtasks: the manipulations its logs are grouped by (the long-horizon pointer)
    planner = dict(subtasks=(1, 2, 3, 4, 5, 6, 7), cases=ALL_CASES, demos=PLANNER_DEMOS,
                   total_env_steps=240_000_000, bc_steps=2_400_000, **mlp)
    out = {
        "planner": TrainConfig(name="planner", mixing="hiker", skill_network="dykan",
                               skill_runs=("runs/skill1_seed0", "runs/skill2_seed0"), **planner),
        "roman_planner": TrainConfig(name="roman_planner", mixing="roman", skill_network="mlp",
                                     skill_runs=tuple(f"runs/roman_skill{k}_seed0" for k in ALL_CASES),
                                     **planner),
    }
    # ROMAN's seven skills: one MLP per manipulation, HIKER's state and reward; each uses
    # the demonstrations of its chain's file, restricted to its manipulation.
    for k in ALL_CASES:
        chain = "skill1" if k % 2 else "skill2"
        out[f"roman_skill{k}"] = TrainConfig(name=f"roman_skill{k}", subtasks=(k,), demos=DEFAULT_DEMOS[chain], **mlp)
    return out


def _all_configs() -> dict[str, TrainConfig]:
    configs = {}
    for chain in CHAINS:
        configs[chain] = _variant(chain, name=chain, actor_network="dykan", critic_network="dykan")
        configs.update(_fig4_variants(chain))
    configs.update(_hierarchy_configs())
    return configs


CONFIGS: dict[str, TrainConfig] = _all_configs()


def names() -> tuple[str, ...]:
    return tuple(CONFIGS)


def get(name: str) -> TrainConfig:
    if name not in CONFIGS:
        raise ConfigError(f"unknown config {name!r}; valid: {', '.join(CONFIGS)}")
    return CONFIGS[name]


# ------------------------------------------------------------------------------------
# Overrides: --set key=value, parsed by the field's declared type.

def _field_types() -> dict[str, object]:
    return typing.get_type_hints(TrainConfig)


def _describe(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        return f"tuple of {typing.get_args(tp)[0].__name__} (e.g. 16,16,16)"
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)][0]
        return f"{_describe(inner)} or none"
    return tp.__name__


def _parse_scalar(text: str, tp):
    if tp is bool:
        lowered = text.strip().lower()
        if lowered in ("true", "1", "yes", "on"):
            return True
        if lowered in ("false", "0", "no", "off"):
            return False
        raise ValueError
    if tp is int:
        return int(text.replace("_", ""))
    if tp is float:
        return float(text)
    if tp is str:
        return text
    raise ValueError


def parse_value(key: str, text: str):
    types_ = _field_types()
    if key not in types_ or key == "name":
        valid = ", ".join(k for k in types_ if k != "name")
        raise ConfigError(f"unknown config key {key!r}; valid keys: {valid}")
    tp = types_[key]
    try:
        origin = typing.get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            if text.strip().lower() in ("none", "null", ""):
                return None
            tp = [a for a in typing.get_args(tp) if a is not type(None)][0]
            origin = typing.get_origin(tp)
        if origin is tuple:
            element = typing.get_args(tp)[0]
            parts = [p for p in text.strip().strip("()[]").split(",") if p.strip()]
            return tuple(_parse_scalar(p.strip(), element) for p in parts)
        return _parse_scalar(text, tp)
    except ValueError:
        raise ConfigError(
            f"malformed value {text!r} for {key}: expected {_describe(types_[key])}"
        ) from None


def parse_override(assignment: str) -> tuple[str, object]:
    if "=" not in assignment:
        raise ConfigError(f"malformed override {assignment!r}: expected key=value")
    key, text = assignment.split("=", 1)
    key = key.strip()
    return key, parse_value(key, text)


def with_overrides(config: TrainConfig, overrides: dict) -> TrainConfig:
    config = dataclasses.replace(config, **overrides)
    validate(config)
    return config


def validate(config: TrainConfig) -> None:
    """Raise ConfigError (one line, listing what is valid) for an inconsistent config."""
    from hiker_jax.nn import registry  # networks are optional for parsing, needed here

    if config.dual_chain and tuple(sorted(config.subtasks)) not in CHAINS.values():
        valid = " or ".join(str(set(c)) for c in CHAINS.values())
        raise ConfigError(
            f"subtasks={set(config.subtasks)} is not a chain of {config.name}; valid: {valid}"
        )
    if any(s not in range(1, 8) for s in config.subtasks) or not config.subtasks:
        raise ConfigError(f"subtasks={config.subtasks}: each must be in 1..7")
    for key in ("actor_network", "critic_network"):
        if getattr(config, key) not in registry.NAMES:
            raise ConfigError(
                f"{key}={getattr(config, key)!r} is unknown; valid: {', '.join(registry.NAMES)}"
            )
    if config.planner_memory and not config.mixing:
        raise ConfigError("planner_memory=true is for planner configs (mixing set); this is a skill config")
    if config.mixing or config.cases or config.skill_runs:
        if config.mixing not in MIXINGS:
            raise ConfigError(f"mixing={config.mixing!r} with cases/skill_runs set; valid: {', '.join(MIXINGS)}")
        need = MIXINGS[config.mixing]
        if len(config.skill_runs) != need:
            raise ConfigError(f"mixing={config.mixing} needs {need} skill_runs (comma separated), got {len(config.skill_runs)}")
        if not config.cases or any(c not in ALL_CASES for c in config.cases):
            raise ConfigError(f"cases={config.cases}: give one or more of 1..7")
        if config.skill_network and config.skill_network not in registry.NAMES:
            raise ConfigError(f"skill_network={config.skill_network!r} is unknown; valid: {', '.join(registry.NAMES)} or empty")
    if config.backend not in BACKENDS:
        raise ConfigError(f"backend={config.backend!r}; valid: {', '.join(BACKENDS)}")
    if config.robot not in ROBOTS:
        raise ConfigError(f"robot={config.robot!r}; valid: {', '.join(ROBOTS)}")
    if config.start_bank and config.is_planner:
        raise ConfigError("start_bank is for skill runs; a planner's long-horizon episodes play their own starts")
    if not 0.0 <= config.played_start_fraction <= 1.0:
        raise ConfigError(f"played_start_fraction={config.played_start_fraction} must lie in [0, 1]")
    if not 0.0 <= config.apart_start_fraction <= 1.0:
        raise ConfigError(f"apart_start_fraction={config.apart_start_fraction} must lie in [0, 1]")
    if config.apart_start_fraction > 0 and config.is_planner:
        raise ConfigError("apart_start_fraction is for skill runs; a planner's long-horizon episodes start at home")
    if config.bc_demos and config.is_planner:
        raise ConfigError("bc_demos is for skill runs; a planner clones the long-horizon expert's demos")
    positive = ("cpu_num_envs", "unroll_length", "num_minibatches", "num_epochs",
                "total_env_steps", "log_every_iterations", "checkpoint_every_iterations",
                "keep_checkpoints")
    if config.freeze_obs_stats and config.bc_pretrain_steps <= 0 and not config.init_from:
        raise ConfigError("freeze_obs_stats=true keeps the statistics of the BC start: it needs "
                          "bc_pretrain_steps > 0 (or init_from a trained run)")
    if config.critic_warmup_iterations < 0:
        raise ConfigError(f"critic_warmup_iterations={config.critic_warmup_iterations} must be >= 0")
    if config.bc_pretrain_steps < 0:
        raise ConfigError(f"bc_pretrain_steps={config.bc_pretrain_steps} must be >= 0")
    if config.max_minutes is not None and not config.max_minutes > 0:
        raise ConfigError(f"max_minutes must be > 0 or none, got {config.max_minutes}")
    for key in positive:
        if getattr(config, key) <= 0:
            raise ConfigError(f"{key}={getattr(config, key)} must be a positive integer")
    if config.num_envs is not None and config.num_envs <= 0:
        raise ConfigError(f"num_envs={config.num_envs} must be a positive integer or none")
    if not config.hidden or any(h <= 0 for h in config.hidden):
        raise ConfigError(f"hidden={config.hidden} must be positive widths, e.g. 16,16,16")
    if config.actor_learning_rate is not None and not config.actor_learning_rate > 0:
        raise ConfigError(f"actor_learning_rate={config.actor_learning_rate} must be > 0 (or none)")
    for key in ("learning_rate", "gail_learning_rate", "clip_epsilon"):
        if not getattr(config, key) > 0:
            raise ConfigError(f"{key}={getattr(config, key)} must be > 0")
    for key in ("gamma", "gae_lambda", "bc_floor"):
        if not 0.0 <= getattr(config, key) <= 1.0:
            raise ConfigError(f"{key}={getattr(config, key)} must be in [0, 1]")
    if not (math.isfinite(config.noise_cm) and config.noise_cm >= 0):
        raise ConfigError(f"noise_cm={config.noise_cm} must be a finite number of cm >= 0")
    if config.grid_step is not None and not (math.isfinite(config.grid_step) and config.grid_step > 0):
        raise ConfigError(f"grid_step={config.grid_step} must be > 0 (or none for networks without a grid)")
    for key in ("max_basis", "rank", "merge_interval"):
        if getattr(config, key) is not None and getattr(config, key) < 1:
            raise ConfigError(f"{key}={getattr(config, key)} must be a positive integer (or none: the network's default)")
    _check_initial_grid(config)
    if not config.max_grad_norm > 0:
        raise ConfigError(f"max_grad_norm={config.max_grad_norm} must be > 0")
    if not config.entropy_cost >= 0:
        raise ConfigError(f"entropy_cost={config.entropy_cost} must be >= 0")


def _check_initial_grid(config: TrainConfig) -> None:
    """A DyKAN's initial grid (its range / grid_step intervals + order) must fit in its
    max_basis columns; found here, not as a traceback from inside the first compile."""
    from hiker_jax.nn import dykan

    fields = dykan.DyKAN.__dataclass_fields__
    for key in ("actor_network", "critic_network"):
        if not getattr(config, key).startswith("dykan") or config.grid_step is None:
            continue
        max_basis = config.max_basis if config.max_basis is not None else fields["max_basis"].default
        try:
            dykan.initial_window(fields["grid_range"].default, config.grid_step, fields["order"].default, max_basis)
        except ValueError as e:
            raise ConfigError(f"{key}={getattr(config, key)}: {e}") from None


def total_iterations(config: TrainConfig, num_envs: Optional[int] = None) -> int:
    """Training iterations that cover total_env_steps: ceil(total_env_steps / (num_envs x
    unroll_length)), at least 1. num_envs: default config.num_envs (1 where unset)."""
    num_envs = num_envs or config.num_envs or 1
    return max(1, math.ceil(config.total_env_steps / (num_envs * config.unroll_length)))


def check_batch(config: TrainConfig, num_envs: int, num_devices: int) -> None:
    """The rollout batch must split into minibatches, and the worlds across devices."""
    batch = num_envs * config.unroll_length
    if batch % config.num_minibatches:
        raise ConfigError(
            f"num_envs x unroll_length = {num_envs} x {config.unroll_length} = {batch} does not "
            f"split into num_minibatches={config.num_minibatches}; choose a divisor of {batch}"
        )
    if num_envs % num_devices:
        raise ConfigError(
            f"num_envs={num_envs} does not split across {num_devices} devices; use a multiple of {num_devices}"
        )
