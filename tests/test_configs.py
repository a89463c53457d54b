"""Named configs, typed overrides, and the CLI's one-line errors (exit status 2)."""
import dataclasses
import json
import os
import subprocess
import sys

import pytest

from hiker_jax import configs
from hiker_jax.nn import registry

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIG4_VARIANTS = ("dykan_0.2", "dykan_0.1", "dykan_0.05", "dykan_no_dyt", "kan_frozen", "kan_qr",
                 "kan_qr_pivot", "kan_qr_trainbase", "mlp", "multi_critic", "mlp_dyt")


def test_every_fig4_config_exists_for_both_chains_and_validates():
    for chain, subtasks in (("skill1", (1, 3, 5, 7)), ("skill2", (2, 4, 6))):
        assert configs.get(chain).subtasks == subtasks
        for variant in FIG4_VARIANTS:
            c = configs.get(f"{chain}_{variant}")
            assert c.subtasks == subtasks and c.name == f"{chain}_{variant}"
            configs.validate(c)
            assert c.actor_network in registry.NAMES and c.critic_network in registry.NAMES
    chain_configs = [n for n in configs.names() if n.split("_")[0] in configs.CHAINS]
    assert len(chain_configs) == 2 * (1 + len(FIG4_VARIANTS))  # the hierarchy's: test_hierarchy.py


def test_fig4_script_runs_every_variant():
    """experiments/fig4.sh's `all` is the list of Fig. 4 variants (a new config is not left out)."""
    script = open(os.path.join(ROOT, "experiments", "fig4.sh")).read()
    line, = [l for l in script.splitlines() if l.startswith('[ "$variants" = all ]')]
    assert tuple(line.split('variants="')[1].rstrip('"').split()) == FIG4_VARIANTS


def test_paper_architectures_and_roman_hyperparameters():
    hiker = configs.get("skill1")
    assert (hiker.actor_network, hiker.critic_network, hiker.hidden) == ("dykan", "dykan", (16, 16, 16))
    assert [configs.get(f"skill2_dykan_{g}").grid_step for g in ("0.2", "0.1", "0.05")] == [0.2, 0.1, 0.05]
    assert configs.get("skill1_mlp").hidden == (256, 256, 256)
    mc = configs.get("skill2_multi_critic")
    assert (mc.actor_network, mc.critic_network) == ("mlp", "multi_critic")
    assert (hiker.learning_rate, hiker.entropy_cost, hiker.clip_epsilon, hiker.gae_lambda,
            hiker.gamma, hiker.num_epochs) == (3e-4, 5e-3, 0.2, 0.95, 0.99, 3)
    assert (hiker.extrinsic_strength, hiker.gail_strength, hiker.bc_strength, hiker.bc_steps) == (0.1, 1.0, 0.5, 800_000)
    # ROMAN's buffer 10240 and batch 1024 on an accelerator
    n = hiker.resolved_num_envs(on_accelerator=True)
    assert n * hiker.unroll_length == 10240 and n * hiker.unroll_length // hiker.num_minibatches == 1024


def test_typed_overrides():
    parsed = dict(configs.parse_override(a) for a in
                  ["hidden=8,8", "value_clip=true", "grid_step=none", "learning_rate=1e-3",
                   "total_env_steps=2_000_000", "backend=mjx", "num_envs=64"])
    assert parsed == {"hidden": (8, 8), "value_clip": True, "grid_step": None, "learning_rate": 1e-3,
                      "total_env_steps": 2_000_000, "backend": "mjx", "num_envs": 64}
    c = configs.with_overrides(configs.get("skill2"), parsed)
    assert c.hidden == (8, 8) and c.name == "skill2"
    assert configs.with_overrides(configs.get("skill1"), {"subtasks": (7, 5, 3, 1)}).subtasks == (7, 5, 3, 1)


def test_dykan_options_reach_every_dykan_of_the_agent():
    """grid_step, max_basis, rank and merge_interval (--set) build the actor's and both
    critics' DyKANs, and the merge interval lands in their grid state (Algorithm 1)."""
    import jax
    import jax.numpy as jnp

    from hiker_jax.rl import actor_critic

    config = configs.with_overrides(configs.get("skill1"), dict(
        configs.parse_override(a) for a in ["merge_interval=3", "max_basis=40", "rank=2", "grid_step=0.2"]))
    agent = actor_critic.build(config, observation_size=6, action_size=4, total_iterations=10)
    for net in (agent.actor, agent.critic_e, agent.critic_i):
        m = net.module
        assert (m.merge_interval, m.max_basis, m.rank, m.grid_step) == (3, 40, 2, 0.2)
        grid = net.module.init(jax.random.PRNGKey(0), jnp.zeros((1, 6)))["grid"]
        assert {int(v) for v in jax.tree.leaves({k: layer["merge_interval"] for k, layer in grid.items()})} == {3}
    default = actor_critic.build(configs.get("skill1"), observation_size=6, action_size=4, total_iterations=10)
    assert default.actor.module.merge_interval == 10


@pytest.mark.parametrize("fn, arg, expected", [
    (configs.get, "skill3", "valid: skill1, skill1_dykan_0.2"),
    (configs.parse_override, "nope=1", "valid keys: subtasks"),
    (configs.parse_override, "num_envs=lots", "expected int or none"),
    (configs.parse_override, "value_clip=maybe", "expected bool"),
    (configs.parse_override, "hidden=16,x", "expected tuple of int"),
    (configs.parse_override, "num_envs", "expected key=value"),
])
def test_bad_input_raises_one_line_config_error(fn, arg, expected):
    with pytest.raises(configs.ConfigError) as e:
        fn(arg)
    assert expected in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("overrides, expected", [
    ({"subtasks": (1, 3, 5)}, "valid: {1, 3, 5, 7} or {2, 4, 6}"),
    ({"actor_network": "transformer"}, "actor_network='transformer' is unknown; valid: dykan, dykan_no_dyt"),
    ({"backend": "gpu"}, "backend='gpu'; valid: auto, mjx, mujoco"),
    ({"unroll_length": 0}, "unroll_length=0 must be a positive integer"),
    ({"played_start_fraction": 1.5}, "played_start_fraction=1.5 must lie in [0, 1]"),
    ({"apart_start_fraction": -0.1}, "apart_start_fraction=-0.1 must lie in [0, 1]"),
    ({"bc_floor": 1.5}, "bc_floor=1.5 must be in [0, 1]"),
    ({"noise_cm": -1.0}, "noise_cm=-1.0 must be a finite number of cm >= 0"),
    ({"noise_cm": float("nan")}, "noise_cm=nan must be"),
    ({"grid_step": 0.0}, "grid_step=0.0 must be > 0"),
    ({"rank": 0}, "rank=0 must be a positive integer"),
    ({"max_basis": 0}, "max_basis=0 must be a positive integer"),
    ({"merge_interval": 0}, "merge_interval=0 must be a positive integer"),
    ({"max_basis": 2}, "more than max_basis=2; raise max_basis to at least 23"),
    ({"grid_step": 0.001}, "needs 2003 basis functions"),  # the default 64 columns
    ({"entropy_cost": -1.0}, "entropy_cost=-1.0 must be >= 0"),
    ({"max_grad_norm": 0.0}, "max_grad_norm=0.0 must be > 0"),
])
def test_bad_values_are_rejected(overrides, expected):
    with pytest.raises(configs.ConfigError, match=None) as e:
        configs.with_overrides(configs.get("skill1"), overrides)
    assert expected in str(e.value) and "\n" not in str(e.value)


def test_every_preset_is_valid_and_a_gridless_network_ignores_the_grid_check():
    for name in configs.names():
        configs.validate(configs.get(name))
    mlp = configs.with_overrides(configs.get("skill1"), {"actor_network": "mlp", "critic_network": "mlp",
                                                         "max_basis": 2})
    assert mlp.max_basis == 2  # only DyKAN has basis columns to fit


def test_start_bank_is_for_skill_runs_and_a_missing_one_names_the_command(tmp_path):
    from hiker_jax.rl.loop import make_lab_env

    with pytest.raises(configs.ConfigError, match="start_bank is for skill runs"):
        configs.with_overrides(configs.get("planner"), {"start_bank": "bank.npz"})
    with pytest.raises(configs.ConfigError, match="apart_start_fraction is for skill runs"):
        configs.with_overrides(configs.get("planner"), {"apart_start_fraction": 0.5})
    missing = str(tmp_path / "bank.npz")
    config = configs.with_overrides(configs.get("skill2"), {"start_bank": missing, "backend": "mujoco"})
    with pytest.raises(FileNotFoundError, match="python -m envs.lab.start_bank"):
        make_lab_env(config)


def test_batch_must_split():
    with pytest.raises(configs.ConfigError, match="does not split into num_minibatches"):
        configs.check_batch(dataclasses.replace(configs.get("skill1"), num_minibatches=4), num_envs=3, num_devices=1)
    with pytest.raises(configs.ConfigError, match="across 2 devices"):
        configs.check_batch(configs.get("skill1"), num_envs=5, num_devices=2)


def test_host_only_fields_do_not_change_the_compiled_programs():
    """Configs that differ only in when the host logs, checkpoints or stops (and the seed,
    an argument of init) give equal trainers, so compile_trainer's cache reuses one
    compile; any other field makes a different trainer."""
    from toy_env import ToyReachEnv

    from hiker_jax.rl import actor_critic
    from hiker_jax.rl.trainer import make_trainer

    base = configs.with_overrides(configs.get("skill1_mlp"), dict(hidden=(4,), num_envs=4))
    env = ToyReachEnv(subtasks=(1, 3, 5, 7))
    agent = actor_critic.build(base, env.observation_size, env.action_size, 4)
    host = dict(seed=7, log_every_iterations=1, checkpoint_every_iterations=1, keep_checkpoints=9, max_minutes=1e-6)
    assert set(host) == set(configs.HOST_ONLY_FIELDS)
    trainer = make_trainer(base, env, agent, 4, use_demos=True)
    assert make_trainer(dataclasses.replace(base, **host), env, agent, 4, use_demos=True) == trainer
    assert hash(make_trainer(dataclasses.replace(base, max_minutes=3.0), env, agent, 4, True)) == hash(trainer)
    for program_field in (dict(gamma=0.9), dict(bc_strength=0.0), dict(freeze_obs_stats=True)):
        assert make_trainer(dataclasses.replace(base, **program_field), env, agent, 4, True) != trainer


def _cli(*args):
    return subprocess.run([sys.executable, "train.py", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_cli_list_show_and_one_line_errors():
    listed = _cli("--list")
    assert listed.returncode == 0 and len(listed.stdout.strip().splitlines()) == len(configs.names())
    shown = _cli("--config", "skill2_mlp", "--set", "num_envs=32", "--seed", "4", "--show")
    cfg = json.loads(shown.stdout)
    assert (cfg["name"], cfg["num_envs"], cfg["seed"], cfg["subtasks"]) == ("skill2_mlp", 32, 4, [2, 4, 6])
    assert json.loads(_cli("--config", "skill1", "--seeds", "3", "4", "--show").stdout)["seed"] == 3
    for args, expected in [
        (("--config", "skill9"), "unknown config 'skill9'; valid: skill1"),
        (("--config", "skill1", "--set", "colour=red"), "unknown config key 'colour'"),
        (("--config", "skill1", "--set", "gamma=high"), "malformed value 'high' for gamma"),
        (("--config", "skill2", "--set", "subtasks=1,2"), "valid: {1, 3, 5, 7} or {2, 4, 6}"),
        (("--config", "skill1", "--seeds", "0", "1", "--out", "runs/x"), "--out runs/x: with several --seeds it must hold {seed}"),
        (("--config", "skill1", "--seeds", "0", "0"), "--seeds 0 0: each seed once"),
        (("--config", "skill1", "--seeds", "0", "1", "--seed", "2"), "--seeds trains fresh runs"),
    ]:
        r = _cli(*args)
        assert r.returncode == 2, r.stderr
        assert "Traceback" not in r.stderr
        lines = [line for line in r.stderr.splitlines() if "warp" not in line]
        assert len(lines) == 1 and lines[0].startswith("train.py: error: ") and expected in lines[0], r.stderr
