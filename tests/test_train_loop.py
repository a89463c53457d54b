"""A few jitted training iterations of `skill1` on the real lab (C MuJoCo backend, a
handful of worlds) run and change every trained part; plus the pieces around them."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.wrappers.training import VmapWrapper

from envs.lab import LabEnv
from hiker_jax import configs
from hiker_jax.rl import actor_critic, parallel, rollout
from hiker_jax.rl.bc import Demonstrations
from hiker_jax.rl.loop import load_lab_demos
from hiker_jax.rl.trainer import make_trainer
from toy_env import ToyReachEnv, small_config

NUM_ENVS, UNROLL, ITERATIONS = 4, 8, 3


def _synthetic_demos(env, rng, steps=64):
    """Start states of the real env with random actions: enough to exercise GAIL and BC
    (the real demonstrations come from envs.lab.demos)."""
    state = jax.jit(VmapWrapper(env).reset)(jax.random.split(rng, steps))
    subtask = np.asarray(state.info["subtask"]).copy()
    subtask[:4] = (1, 3, 5, 7)  # every chain member present
    actions = np.asarray(jax.random.uniform(rng, (steps, 4), minval=-1, maxval=1))
    return Demonstrations(np.asarray(state.obs, np.float32), actions.astype(np.float32),
                          subtask.astype(np.int32), np.zeros(steps, bool))


@pytest.fixture(scope="module")
def lab_run():
    env = LabEnv(subtasks=(1, 3, 5, 7), noise_cm=0.5, backend="mujoco")
    # skill1 as configured, but one hidden DyKAN layer instead of three: compiling the
    # 4-layer actor and critics costs ~70 s on a loaded 2-core CPU.
    config = configs.with_overrides(configs.get("skill1"), dict(
        hidden=(16,), num_envs=NUM_ENVS, unroll_length=UNROLL, num_minibatches=2, num_epochs=2, backend="mujoco",
        total_env_steps=NUM_ENVS * UNROLL * ITERATIONS))
    demos = _synthetic_demos(env, jax.random.PRNGKey(3))
    agent = actor_critic.build(config, env.observation_size, env.action_size, ITERATIONS)
    trainer = make_trainer(config, env, agent, NUM_ENVS, use_demos=True)
    mesh = parallel.make_mesh()
    init, iteration, _ = parallel.compile_trainer(trainer, mesh)
    first = init(jax.random.PRNGKey(0))
    before = jax.device_get(first)
    state, history = first, []
    demos_device = parallel.put_replicated(demos.as_jax(), mesh)
    for _ in range(ITERATIONS):
        state, metrics = iteration(state, demos_device)
        history.append(jax.device_get(metrics))
    return before, jax.device_get(state), history


def test_skill1_iterations_change_every_trained_part(lab_run):
    before, after, _ = lab_run
    assert int(after.iteration) == ITERATIONS and int(after.env_steps) == NUM_ENVS * UNROLL * ITERATIONS
    for role in ("actor", "critic_e", "critic_i", "log_std"):
        moved = [not np.array_equal(a, b) for a, b in
                 zip(jax.tree.leaves(before.params[role]), jax.tree.leaves(after.params[role]))]
        assert any(moved), role
    assert any(not np.array_equal(a, b) for a, b in
               zip(jax.tree.leaves(before.disc_params), jax.tree.leaves(after.disc_params)))
    assert float(after.obs_stats.count) == NUM_ENVS * UNROLL * ITERATIONS
    assert all(np.isfinite(x).all() for x in jax.tree.leaves(after.params))


def test_metrics_are_finite_and_carry_dykan_stats(lab_run):
    _, _, history = lab_run
    for metrics in history:
        for key in ("loss", "policy_loss", "value_loss_e", "value_loss_i", "bc_loss", "disc_bce",
                    "reward_extrinsic", "reward_intrinsic", "entropy", "approx_kl"):
            assert np.isfinite(metrics[key]), key
        assert metrics["episodes"].shape == (4,)
    grid_keys = [k for k in history[-1] if k.startswith("actor/") and k.endswith("active_basis")]
    assert len(grid_keys) == 2  # 1 hidden DyKAN layer + the output layer
    assert history[0]["reward_intrinsic"] > 0 and history[0]["bc_decay"] == 1.0


def test_fresh_reset_draws_new_episodes():
    env = ToyReachEnv(subtasks=(1, 3, 5, 7), max_steps=2)
    venv = VmapWrapper(env)
    step = jax.jit(lambda s, key: rollout.step_with_fresh_reset(venv, s, jnp.zeros((64, 4)), key))
    state = jax.jit(venv.reset)(jax.random.split(jax.random.PRNGKey(0), 64))
    first_subtasks = np.asarray(state.info["subtask"])
    state = step(step(state, jax.random.PRNGKey(1)), jax.random.PRNGKey(2))
    # every world hit its 2-step cap: the transition says so, the state is a new episode
    assert np.all(state.done == 1) and np.all(state.info["truncation"] == 1)
    assert np.all(state.info["steps"] == 0)
    assert np.mean(np.asarray(state.info["subtask"]) != first_subtasks) > 0.5


def test_multi_critic_uses_the_head_of_each_subtask():
    config = small_config("skill1_multi_critic", hidden=(8,))
    agent = actor_critic.build(config, 6, 4, total_iterations=4)
    params, net_state = agent.init(jax.random.PRNGKey(0), 6)
    x = jax.random.normal(jax.random.PRNGKey(1), (4, 6))
    heads = agent.critic_e.module.apply({"params": params["critic_e"], **net_state["critic_e"]}, x)
    v_e, _ = agent.values(params, net_state, x, jnp.array([1, 3, 5, 7]))
    np.testing.assert_allclose(v_e, heads[jnp.arange(4), jnp.arange(4), 0], rtol=1e-6)


def test_missing_demo_file_names_the_path_and_the_command(tmp_path):
    config = dataclasses.replace(configs.get("skill2"), demos=str(tmp_path / "chain2.npz"))
    with pytest.raises(FileNotFoundError) as e:
        load_lab_demos(config)
    assert str(tmp_path / "chain2.npz") in str(e.value)
    assert "python -m envs.lab.demos --subtasks 2 4 6" in str(e.value)


def test_behaviour_cloning_start_fits_the_demonstrations(tmp_path):
    from toy_env import toy_setup
    from hiker_jax.rl.loop import train

    env, demos = toy_setup()
    config = small_config("skill1", hidden=(8, 8), bc_pretrain_steps=200, bc_pretrain_learning_rate=3e-3)
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    # the BC start runs before the first iteration: stop there (no iteration is compiled)
    train(config, str(tmp_path / "run"), env=env, demos=demos, agent=agent, stop_after_iterations=0,
          progress=False, say=lambda m: None)
    losses = np.loadtxt(tmp_path / "run" / "bc_pretrain_loss.csv", skiprows=1)
    assert losses.shape == (200,) and np.all(np.isfinite(losses))
    assert losses[-20:].mean() < 0.5 * losses[:20].mean()


def test_a_saturated_dykan_window_is_warned_of_once_a_layer(tmp_path, caplog):
    """max_basis at the initial window: the first update saturates every DyKAN layer; the loop
    warns once a layer (on the host: the compiled iteration has no callback to cache around)."""
    import logging

    from toy_env import toy_setup
    from hiker_jax.nn import dykan
    from hiker_jax.rl.loop import train

    env, demos = toy_setup()
    fields = dykan.DyKAN.__dataclass_fields__
    lo, hi, _ = dykan.initial_window(fields["grid_range"].default, 0.1, fields["order"].default, 1000)
    config = small_config("skill1", hidden=(8,), grid_step=0.1, max_basis=int(hi - lo), bc_pretrain_steps=0)
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    with caplog.at_level(logging.WARNING, logger="hiker_jax.nn.dykan"):
        result = train(config, str(tmp_path / "run"), env=env, demos=demos, agent=agent, progress=False, say=lambda m: None)
    layers = [f"{role}/layer_{i}" for role in ("actor", "critic_e", "critic_i") for i in (0, 1)]
    warned = [r.getMessage().split(":")[0] for r in caplog.records if r.name == "hiker_jax.nn.dykan"]  # not orbax's
    assert sorted(warned) == sorted(f"DyKAN layer {layer}" for layer in layers)  # once each, 4 iterations
    assert all(result.history[-1][f"{layer}/saturated"] == 1 for layer in layers)


def _warmup_setup(env):
    """The tiny DyKAN set-up (config, agent) the next two tests share (one xdist worker,
    one trainer: compile_trainer's cache compiles its iteration once)."""
    config = small_config("skill1", hidden=(8,), critic_warmup_iterations=1)
    return config, actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)


@pytest.mark.xdist_group("toy_skill1_warmup")
def test_init_from_copies_the_learned_parts_only(tmp_path):
    """init_from (fine-tuning, e.g. a hand run on the arm): a new run starts from the
    source run's networks, optimiser and normaliser, with its own worlds and counters
    (here a different num_envs, so the env state could not have been restored)."""
    from toy_env import toy_setup
    from hiker_jax.rl.loop import LEARNED, check_init_source, init_learned_from, train

    env, demos = toy_setup()
    config, agent = _warmup_setup(env)
    src = train(config, str(tmp_path / "src"), env=env, demos=demos, agent=agent, stop_after_iterations=1,
                progress=False, say=lambda m: None).state
    other = dataclasses.replace(config, num_envs=2 * config.num_envs, seed=config.seed + 1)
    fresh = jax.jit(make_trainer(other, env, agent, other.num_envs, use_demos=True).init)(jax.random.PRNGKey(1))
    check_init_source(str(tmp_path / "src"))  # what train() checks first: a run directory passes
    state = init_learned_from(str(tmp_path / "src"), fresh, make_env=lambda c: env)
    for name in LEARNED:
        for a, b in zip(jax.tree.leaves(getattr(state, name)), jax.tree.leaves(getattr(src, name))):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert any(not np.array_equal(np.asarray(a), np.asarray(b))  # the fresh init differed
               for a, b in zip(jax.tree.leaves(fresh.params), jax.tree.leaves(src.params)))
    assert int(state.env_steps) == 0 and int(state.iteration) == 0
    assert jax.tree.leaves(state.env_state)[0].shape[0] == other.num_envs

    # an exported policy (what ships under hiker_jax/checkpoints) gives the actor only
    from hiker_jax import policy_io
    policy_io.export_policy(policy_io.load_policy(str(tmp_path / "src")), str(tmp_path / "export"))
    check_init_source(str(tmp_path / "export"))  # an export passes too
    state = init_learned_from(str(tmp_path / "export"), fresh, make_env=lambda c: env)
    for part in (lambda s: s.params["actor"], lambda s: s.params["log_std"], lambda s: s.net_state["actor"],
                 lambda s: s.obs_stats):
        for a, b in zip(jax.tree.leaves(part(state)), jax.tree.leaves(part(src))):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for part in (lambda s: s.params["critic_e"], lambda s: s.disc_params, lambda s: s.opt_state):
        for a, b in zip(jax.tree.leaves(part(state)), jax.tree.leaves(part(fresh))):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.xdist_group("toy_skill1_warmup")
def test_critic_warmup_keeps_the_actor_and_trains_the_critics():
    """critic_warmup_iterations=1: the first iteration moves the critics (and the
    discriminator) but not the actor's weights or log std; the second moves the actor."""
    from toy_env import toy_setup

    env, demos = toy_setup()
    config, agent = _warmup_setup(env)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
    mesh = parallel.make_mesh()
    init, iteration, _ = parallel.compile_trainer(trainer, mesh)
    demos_device = parallel.put_replicated(demos.as_jax(), mesh)
    state = init(jax.random.PRNGKey(0))
    host = [jax.device_get(state)]  # the iteration donates its input state
    for _ in range(2):
        state = iteration(state, demos_device)[0]
        host.append(jax.device_get(state))
    s0, s1, s2 = host

    def same(a, b):
        return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))

    x = jnp.asarray(np.asarray(demos.obs[:16]))
    mean = lambda s: np.asarray(agent.policy_mean({"actor": s.params["actor"]}, {"actor": s.net_state["actor"]}, x))  # noqa: E731
    np.testing.assert_allclose(mean(s1), mean(s0), atol=1e-6)  # the grid may grow; the function may not change
    assert same(s1.params["log_std"], s0.params["log_std"]) and same(s1.obs_stats, s0.obs_stats)
    # the actor's optimisers are held too (their step counts start at the first real step)
    assert same(s1.opt_state.inner_states["actor"], s0.opt_state.inner_states["actor"])
    assert same(s1.bc_opt_state, s0.bc_opt_state)
    assert not same(s1.opt_state.inner_states["critic_e"], s0.opt_state.inner_states["critic_e"])
    assert not same(s1.params["critic_e"], s0.params["critic_e"]) and not same(s1.disc_params, s0.disc_params)
    assert not np.allclose(mean(s2), mean(s1), atol=1e-6) and not same(s2.obs_stats, s1.obs_stats)


def test_freeze_obs_stats_keeps_the_normaliser_and_needs_a_bc_start():
    from toy_env import toy_setup

    env, demos = toy_setup()
    with pytest.raises(configs.ConfigError, match="bc_pretrain_steps"):
        configs.validate(small_config("skill1", freeze_obs_stats=True))
    # the normaliser is the trainer's, not the network's: the MLP variant compiles faster
    config = small_config("skill1_mlp", hidden=(8,), freeze_obs_stats=True, bc_pretrain_steps=2)
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    state, _ = jax.jit(trainer.pretrain)(state, demos.as_jax())
    before = jax.device_get(state.obs_stats)
    state, _ = jax.jit(trainer.iteration)(state, demos.as_jax())
    for a, b in zip(jax.tree.leaves(before), jax.tree.leaves(jax.device_get(state.obs_stats))):
        np.testing.assert_array_equal(a, b)
    assert float(before.count) == demos.obs.shape[0]  # the demonstrations' statistics


def test_actor_learning_rate_sets_the_actors_step_only():
    """actor_learning_rate: the actor's Adam rate (critics keep learning_rate). Adam's
    first step moves each parameter by about its rate, so 1e-9 leaves the actor within
    1e-8 while the critics move."""
    from toy_env import toy_setup

    env, demos = toy_setup()
    with pytest.raises(configs.ConfigError, match="actor_learning_rate"):
        configs.validate(small_config("skill1", actor_learning_rate=0.0))
    config = small_config("skill1_mlp", hidden=(8,), actor_learning_rate=1e-9, bc_strength=0.0)
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    before = jax.device_get(state.params)
    after = jax.device_get(jax.jit(trainer.iteration)(state, demos.as_jax())[0].params)
    moved = lambda k: max(float(np.max(np.abs(a - b))) for a, b in zip(jax.tree.leaves(after[k]), jax.tree.leaves(before[k])))  # noqa: E731
    assert moved("actor") < 1e-7 and moved("log_std") < 1e-7
    assert moved("critic_e") > 1e-5


def test_annealed_rates_reach_zero_at_total_env_steps():
  """anneal_learning_rate: the PPO rates fall linearly to 0 over total_env_steps (here one
  iteration), so the first iteration moves the actor and critics and the next moves
  neither (a rate of exactly 0 past the horizon)."""
  from toy_env import toy_setup

  env, demos = toy_setup()
  config = small_config("skill1_mlp", hidden=(8,), bc_strength=0.0, anneal_learning_rate=True)
  config = dataclasses.replace(config, total_env_steps=config.num_envs * config.unroll_length)
  agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=1)
  trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
  step = jax.jit(trainer.iteration)
  states = [jax.jit(trainer.init)(jax.random.PRNGKey(0))]
  for _ in range(2):
    states.append(step(states[-1], demos.as_jax())[0])
  params = [jax.device_get(s.params) for s in states]

  def moved(k, i):
    return max(float(np.max(np.abs(a - b))) for a, b in zip(jax.tree.leaves(params[i + 1][k]), jax.tree.leaves(params[i][k])))

  for k in ("actor", "log_std", "critic_e"):
    assert moved(k, 0) > 1e-6, k
    assert moved(k, 1) == 0.0, k


@pytest.mark.parametrize("iterations", [100, 469])
def test_kan_agents_refit_their_grids_ten_times_in_the_first_half(iterations):
    """A KAN (2)-(4) agent built for a run of `iterations` refits its grids
    KAN_GRID_UPDATES times, all at ends of iterations of the first half, whatever the
    run's length (refitting after every optimiser step diverged; the paper: first half)."""
    config = configs.with_overrides(configs.get("skill2_kan_qr"), dict(hidden=(4,)))
    per_iteration = config.num_epochs * config.num_minibatches
    actor = actor_critic.build(config, 6, 4, iterations).actor
    x = jax.random.normal(jax.random.PRNGKey(0), (64, 6))
    variables = actor.module.init(jax.random.PRNGKey(1), x)

    def step(v, i):  # what training does after optimiser step i (counted from 1)
        new = actor.update(v, i, x)
        return new, new["grid"]["layer_0"]["num_updates"]

    _, counts = jax.jit(lambda v: jax.lax.scan(step, v, jnp.arange(1, iterations * per_iteration + 1)))(variables)
    counts = np.asarray(counts)
    refit_steps = np.flatnonzero(np.diff(np.concatenate([[0], counts]))) + 1
    assert len(refit_steps) == actor_critic.KAN_GRID_UPDATES
    assert np.all(refit_steps % per_iteration == 0)  # after an iteration's last step
    assert refit_steps[-1] <= iterations * per_iteration // 2


def test_kan_grid_stats_are_read_per_seed_in_train_seeds(tmp_path):
    """KAN stats reduce over channels: read per seed."""
    from hiker_jax.rl.loop import load_config, train_seeds
    from toy_env import toy_setup

    env, demos = toy_setup()
    config = small_config("skill1_kan_frozen", hidden=(8,), bc_pretrain_steps=0)
    agent = actor_critic.build(config, env.observation_size, env.action_size, 4)
    out = train_seeds(config, [str(tmp_path / "k0"), str(tmp_path / "k1")], [0, 1], env=env, demos=demos, agent=agent,
                      stop_after_iterations=0, progress=False, say=print)
    assert [int(r.state.iteration) for r in out] == [0, 0] and load_config(str(tmp_path / "k1")).seed == 1


def test_episode_window_reads_nan_until_the_worlds_have_played_one_episode_cap():
  """The windowed success is NaN until the worlds have played `episode_cap` decisions
  (before that only short episodes have ended), then the ratio of the window's sums over
  the last intervals that span one cap; a short last interval keeps the one before."""
  from hiker_jax.rl.loop import EpisodeWindow

  config = dataclasses.replace(configs.get("skill2"), subtasks=(2, 6))
  window = EpisodeWindow(episode_cap=30)
  rows = [([4, 0], [40.0, 0.0], [4, 0]), ([2, 1], [10.0, 5.0], [1, 1]), ([2, 3], [6.0, 3.0], [0, 1]),
          ([1, 1], [1.0, 1.0], [1, 0])]
  window.add(*rows[0], world_decisions=10)
  window.add(*rows[1], world_decisions=20)
  assert all(np.isnan(v) for v in window.scalars(config).values())
  window.add(*rows[2], world_decisions=30)
  out = window.scalars(config)
  assert out["success_window/2_pick_drop"] == pytest.approx(5 / 8)
  assert out["success_window/6_push"] == pytest.approx(2 / 4) and out["success_window/mean"] == pytest.approx(7 / 12)
  window.add(*rows[3], world_decisions=40)  # the first interval leaves the window
  out = window.scalars(config)
  assert out["success_window/2_pick_drop"] == pytest.approx(2 / 5) and out["reward_window/6_push"] == pytest.approx(9 / 5)
  window.add(*rows[0], world_decisions=47)  # 7 decisions: rows 1-3 stay (a cap of 30 with it)
  assert window.scalars(config)["success_window/2_pick_drop"] == pytest.approx(6 / 9)
  resumed = EpisodeWindow(episode_cap=30)  # a resumed run: old worlds, an empty window
  resumed.add(*rows[3], world_decisions=40, decisions=10)
  assert np.isnan(resumed.scalars(config)["success_window/2_pick_drop"])
  for row, age in ((rows[0], 50), (rows[1], 60)):
    resumed.add(*row, world_decisions=age, decisions=10)
  assert resumed.scalars(config)["success_window/2_pick_drop"] == pytest.approx(6 / 7)


def test_bc_demos_is_what_behaviour_cloning_reads():
    """With bc_obs / bc_actions (config.bc_demos) behaviour cloning fits that set: targets
    of +1 pull the actor's mean up, -1 down (PPO's own actor step held at ~0), while GAIL's
    discriminator still reads the demonstrations, the same in both runs."""
    from toy_env import toy_setup

    env, demos = toy_setup()
    config = small_config("skill1_mlp", hidden=(8,), actor_learning_rate=1e-9, bc_strength=1.0, bc_steps=10**6)
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=4)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(0))
    x = trainer._normalize(state.obs_stats, jnp.asarray(demos.obs))
    mean = lambda s: float(jnp.mean(agent.policy_mean(s.params, s.net_state, x)))  # noqa: E731
    after = {}
    for target in (1.0, -1.0):
        arrays = dict(demos.as_jax(), bc_obs=jnp.asarray(demos.obs[::2]),
                      bc_actions=jnp.full((demos.obs[::2].shape[0], 4), target))
        after[target] = jax.jit(trainer.iteration)(state, arrays)[0]
    assert mean(after[1.0]) > mean(state) + 1e-3 > mean(after[-1.0]) + 2e-3
    for a, b in zip(jax.tree.leaves(after[1.0].disc_params), jax.tree.leaves(after[-1.0].disc_params)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(configs.ConfigError, match="bc_demos"):
        configs.validate(configs.with_overrides(configs.get("planner"), dict(bc_demos="x.npz")))


def test_rewindow_recomputes_a_short_last_interval_from_the_logged_intervals(tmp_path):
  """analysis.rewindow_run replays metrics.csv's per-interval columns through EpisodeWindow:
  rows logged as today's window logs them are unchanged, a short last interval that pushed
  out its predecessor (logged before the fix) is recomputed, an interval a resume logged again
  counts once, a subtask without episodes (empty cells) adds nothing, and the log is kept."""
  from hiker_jax import analysis, plots
  from hiker_jax.rl import loop

  config = dataclasses.replace(configs.get("skill2"), subtasks=(2, 6), unroll_length=1)
  loop.save_config(config, str(tmp_path))
  rows = [(10, [4, 0], [4, 0]), (20, [2, 1], [1, 1]), (30, [2, 3], [0, 1]), (30, [2, 3], [0, 1]),
          (40, [1, 1], [1, 0]), (47, [4, 0], [4, 0])]
  rate = lambda s, e: "" if e == 0 else s / e
  header = "iteration,episodes/2_pick_drop,reward/2_pick_drop,success/2_pick_drop,episodes/6_push,reward/6_push,success/6_push,success_window/2_pick_drop"
  lines = [header] + [f"{it},{e[0]},{rate(s[0], e[0])},{rate(s[0], e[0])},{e[1]},{rate(s[1], e[1])},{rate(s[1], e[1])},{w}"
                      for (it, e, s), w in zip(rows, ["", "", 5 / 8, 5 / 8, 2 / 5, 5 / 7])]
  (tmp_path / "metrics.csv").write_text("\n".join(lines) + "\n")
  assert analysis.rewindow_run(str(tmp_path), episode_cap=30) == 1
  out = plots.metrics_rows(str(tmp_path / "metrics.csv"))
  assert [int(r["iteration"]) for r in out] == [10, 20, 30, 40, 47]
  window = [r["success_window/2_pick_drop"] for r in out]
  assert window[:2] == ["", ""] and [float(w) for w in window[2:]] == pytest.approx([5 / 8, 2 / 5, 6 / 9])
  assert (tmp_path / "metrics_logged.csv").read_text() == "\n".join(lines) + "\n"


def test_a_resumed_run_refills_its_window_from_the_log_up_to_its_checkpoint(tmp_path):
  """After a crash at iteration 45 with the last checkpoint at 30, the resumed run's window
  holds the logged intervals up to 30 (not the rows 40 logged after it), as the uninterrupted
  run's window did at 30."""
  from hiker_jax.rl import loop

  config = dataclasses.replace(configs.get("skill2"), subtasks=(2, 6), unroll_length=1, log_every_iterations=10)
  rows = [(10, [4, 0], [4, 0]), (20, [2, 1], [1, 1]), (30, [2, 3], [0, 1]), (40, [1, 1], [1, 0])]
  lines = ["iteration,episodes/2_pick_drop,reward/2_pick_drop,success/2_pick_drop,episodes/6_push,reward/6_push,success/6_push"]
  lines += [f"{it},{e[0]},{s[0] / e[0] if e[0] else ''},{s[0] / e[0] if e[0] else ''},{e[1]},{s[1] / e[1] if e[1] else ''},"
            f"{s[1] / e[1] if e[1] else ''}" for it, e, s in rows]
  (tmp_path / "metrics.csv").write_text("\n".join(lines) + "\n")
  refilled = loop._refilled_window(loop.EpisodeWindow(30), str(tmp_path), config, start=30)
  whole = loop.EpisodeWindow(30)
  for it, e, s in rows[:3]:
    whole.add(e, s, s, world_decisions=it, decisions=10)
  assert refilled.scalars(config) == whole.scalars(config)
  assert refilled.scalars(config)["success_window/2_pick_drop"] == pytest.approx(5 / 8)
