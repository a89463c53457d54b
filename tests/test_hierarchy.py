"""The hierarchy: mixing weights (HIKER and ROMAN forms), the dual-chain partition, the
planner's BC targets, MixedSkillEnv's step, per-episode cases, loading the frozen skills
with clear errors, the oracle's handover timeout. CPU; the lab only resets (C MuJoCo)."""
import dataclasses
import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hiker_jax import configs, hierarchy, policy_io
from hiker_jax.rl import normalize
from toy_env import ToyReachEnv

OBS = 52  # the lab's state S (envs.lab.OBS_SIZE)


def _softmax(z):
    e = np.exp(z - z.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def test_hiker_weights_sum_to_one_and_the_mix_is_the_weighted_sum():
    rng = np.random.default_rng(0)
    beta = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
    actions = rng.uniform(-1, 1, (6, 2, 4)).astype(np.float32)
    w = np.asarray(hierarchy.mixing_weights(jnp.asarray(beta)))
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(w, _softmax(hierarchy.HIKER_LOGIT_SCALE * beta), rtol=1e-5)
    mixed = np.asarray(hierarchy.mix_actions(jnp.asarray(w), jnp.asarray(actions)))
    np.testing.assert_allclose(mixed, w[:, :1] * actions[:, 0] + w[:, 1:] * actions[:, 1], atol=1e-6)
    # the extremes of the clipped action range select one skill
    assert float(hierarchy.mixing_weights(jnp.array([1.0, -1.0]))[0]) > 0.9999


def test_roman_weights_clamp_times_ten_softmax_and_mix():
    rng = np.random.default_rng(1)
    out = rng.uniform(-0.5, 1.5, (5, 7)).astype(np.float32)
    actions = rng.uniform(-1, 1, (5, 7, 4)).astype(np.float32)
    w = np.asarray(hierarchy.roman_weights(jnp.asarray(out)))
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(w, _softmax(10.0 * np.clip(out, 0.0, 1.0)), rtol=1e-5)
    mixed = np.asarray(hierarchy.mix_actions(jnp.asarray(w), jnp.asarray(actions)))
    np.testing.assert_allclose(mixed, np.einsum("nk,nka->na", w, actions), atol=1e-6)
    # outputs below 0 weigh as 0 and above 1 as 1 (the clamp)
    np.testing.assert_allclose(hierarchy.roman_weights(jnp.array([-3.0] + [0.0] * 6)),
                               np.full(7, 1 / 7), rtol=1e-6)
    with pytest.raises(ValueError, match="2 weights for 7 skill actions"):
        hierarchy.mix_actions(jnp.ones(2), jnp.ones((7, 4)))


def test_dual_chain_partition():
    assert [hierarchy.chain_of(s) for s in range(1, 8)] == [1, 2, 1, 2, 1, 2, 1]
    np.testing.assert_array_equal(hierarchy.chain_of(jnp.arange(1, 8)), [1, 2, 1, 2, 1, 2, 1])
    assert hierarchy.skill_subtasks("hiker") == {1: (1, 3, 5, 7), 2: (2, 4, 6)}
    assert hierarchy.skill_subtasks("roman") == {k: (k,) for k in range(1, 8)}
    with pytest.raises(ValueError, match="valid: 1..7"):
        hierarchy.chain_of(8)
    with pytest.raises(ValueError, match="valid: hiker, roman"):
        hierarchy.weights("gthsl", jnp.zeros(2))


def test_planner_targets_select_the_labelled_skill():
    subtask = np.array([1, 2, 3, 4, 5, 6, 7, 7, 2])
    hiker = hierarchy.planner_targets(subtask, "hiker")
    assert hiker.shape == (9, 2) and set(np.unique(hiker)) == {-1.0, 1.0}
    w = np.asarray(hierarchy.mixing_weights(jnp.asarray(hiker)))
    np.testing.assert_array_equal(w.argmax(-1) + 1, [1, 2, 1, 2, 1, 2, 1, 1, 2])
    assert w.max(-1).min() > 0.9999
    roman = hierarchy.planner_targets(subtask, "roman")
    w = np.asarray(hierarchy.roman_weights(jnp.asarray(roman)))
    np.testing.assert_array_equal(w.argmax(-1) + 1, subtask)
    assert w.max(-1).min() > 0.999
    with pytest.raises(ValueError, match=r"labels \[0\] invalid"):
        hierarchy.planner_targets(np.array([0, 1]), "hiker")


@dataclasses.dataclass(frozen=True, eq=False)
class _AffineSkill:
    """A deterministic stand-in skill: mean(obs) = scale * obs[..., :4] + offset."""

    scale: float
    offset: float

    def mean(self, obs):
        return self.scale * obs[..., :4] + self.offset


@pytest.mark.parametrize("mixing", ["hiker", "roman"])
def test_mixed_skill_env_steps_with_the_weighted_skill_actions(mixing):
    toy = ToyReachEnv(subtasks=(1, 3))
    k = hierarchy.NUM_SKILLS[mixing]
    # the last skill's offset 3 is outside the action range: it is clipped to 1 before mixing
    skills = [_AffineSkill(0.5 * (i + 1), 0.1 * i) for i in range(k - 1)] + [_AffineSkill(0.0, 3.0)]
    env = hierarchy.MixedSkillEnv(toy, skills, mixing)
    assert env.action_size == k and env.observation_size == toy.observation_size
    state = env.reset(jax.random.PRNGKey(0))
    planner_action = jnp.asarray(np.random.default_rng(2).uniform(-1, 1, k), jnp.float32)
    got = jax.jit(env.step)(state, planner_action)
    w = np.asarray(hierarchy.weights(mixing, planner_action))
    a = np.stack([np.clip(np.asarray(s.mean(state.obs)), -1, 1) for s in skills])
    want = toy.step(state, jnp.asarray(w @ a))
    for x, y in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match=f"needs {k} skills, got 1"):
        hierarchy.MixedSkillEnv(toy, skills[:1], mixing)


def test_a_memory_planner_sees_the_weights_its_previous_step_executed():
    toy = ToyReachEnv(subtasks=(1, 3))
    skills = [_AffineSkill(0.5, 0.0), _AffineSkill(-0.5, 0.2)]
    plain, env = hierarchy.MixedSkillEnv(toy, skills, "hiker"), hierarchy.MixedSkillEnv(toy, skills, "hiker", memory=True)
    d = toy.observation_size
    assert env.observation_size == d + 2
    state = env.reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(state.obs[d:], [0.5, 0.5])  # uniform after a reset
    np.testing.assert_array_equal(state.obs[:d], plain.reset(jax.random.PRNGKey(0)).obs)
    expected = plain.reset(jax.random.PRNGKey(0))
    for action in ([0.3, -0.8], [-1.0, 1.0]):
        action = jnp.asarray(action)
        state, expected = jax.jit(env.step)(state, action), plain.step(expected, action)
        np.testing.assert_allclose(state.obs[:d], expected.obs, atol=1e-6)  # the skills act on S alone
        np.testing.assert_allclose(state.obs[d:], hierarchy.mixing_weights(action), atol=1e-6)
        assert float(state.reward) == pytest.approx(float(expected.reward))


def test_long_horizon_env_draws_a_case_per_episode():
    from envs.lab import LabEnv

    env = hierarchy.make_long_horizon_env((1, 4, 7), 0.5, "mujoco")
    assert isinstance(env, LabEnv) and env.cases == (1, 4, 7) and env.long_horizon
    keys = jax.random.split(jax.random.PRNGKey(0), 12)
    state = jax.jit(jax.vmap(env.reset))(keys)
    drawn = np.asarray(state.info["case"])
    pointer = np.asarray(state.info["subtask"])
    # the long-horizon pointer starts at the case's first manipulation (or past it)
    assert set(drawn.tolist()) == {1, 4, 7}
    assert np.all(pointer >= 8 - drawn)
    np.testing.assert_array_equal(pointer[drawn == 1], 7)
    one = hierarchy.make_long_horizon_env((3,), 0.5, "mujoco")
    assert one.case == 3 and one.cases == (3,)
    with pytest.raises(ValueError, match="give one or more of 1..7"):
        hierarchy.make_long_horizon_env((0, 3), 0.5, "mujoco")


# ------------------------------------------------------------------------------ loading skills
def _skill_config(name, hidden=(8,)):
    return dataclasses.replace(configs.get(name), hidden=hidden)


def _export(config, directory, seed=0):
    stats = normalize.update(normalize.init(OBS), jax.random.normal(jax.random.PRNGKey(seed), (16, OBS)))
    policy = policy_io.init_policy(config, OBS, 4, jax.random.PRNGKey(seed), obs_stats=stats)
    policy_io.export_policy(policy, str(directory))
    return policy


@pytest.fixture(scope="module")
def skill_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("skills")
    made = {}
    for name in ("skill1", "skill2"):
        made[name] = _export(_skill_config(name), root / name, seed=len(made))
    return root, made


def _planner(root, runs):
    return configs.with_overrides(configs.get("planner"), dict(
        skill_runs=tuple(str(root / r) for r in runs), backend="mujoco", hidden=(16, 16)))


def test_frozen_skills_load_with_their_normalisers(skill_dirs):
    root, made = skill_dirs
    skills = hierarchy.load_skills(_planner(root, ("skill1", "skill2")), OBS)
    obs = jax.random.normal(jax.random.PRNGKey(5), (3, OBS)) * 2.0
    both = jax.jit(lambda x: [p.mean(x) for p in (*skills, made["skill1"], made["skill2"])])
    loaded1, loaded2, original1, original2 = both(obs)
    np.testing.assert_allclose(loaded1, original1, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(loaded2, original2, rtol=1e-6, atol=1e-6)
    assert all(s.config.actor_network == "dykan" and s.action_size == 4 for s in skills)
    # the normaliser matters: the same actor without it acts differently
    bare = dataclasses.replace(skills[0], obs_stats=normalize.init(OBS))
    assert not np.allclose(jax.jit(bare.mean)(obs), loaded1)


def test_swapped_missing_or_incompatible_skills_are_clear_errors(skill_dirs, tmp_path):
    root, _ = skill_dirs
    with pytest.raises(policy_io.PolicyLoadError, match=r"skill2: trained on manipulations \(2, 4, 6\)"):
        hierarchy.load_skills(_planner(root, ("skill2", "skill1")), OBS)
    with pytest.raises(policy_io.PolicyLoadError) as err:
        hierarchy.load_skills(_planner(root, ("skill1", "absent")), OBS)
    assert str(root / "absent") in str(err.value) and "python train.py --config skill2" in str(err.value)
    with pytest.raises(policy_io.PolicyLoadError, match="observation size 52, expected 40"):
        hierarchy.load_skills(_planner(root, ("skill1", "skill2")), 40)
    # a checkpoint whose parameters do not fit the network its config.json names
    bad = tmp_path / "bad"
    shutil.copytree(root / "skill1", bad)
    cfg = json.load(open(bad / "config.json"))
    cfg["hidden"] = [16, 16]
    json.dump(cfg, open(bad / "config.json", "w"))
    with pytest.raises(policy_io.PolicyLoadError, match="does not fit network 'dykan' with hidden"):
        policy_io.load_policy(str(bad))
    # a ROMAN planner expects MLP skills
    roman = configs.with_overrides(configs.get("roman_planner"), dict(
        skill_runs=(str(root / "skill1"),) * 7, backend="mujoco"))
    with pytest.raises(policy_io.PolicyLoadError, match=r"trained on manipulations \(1, 3, 5, 7\).*expected \(1,\)"):
        hierarchy.load_skills(roman, OBS)


def test_planner_configs_are_valid_and_checked():
    for name in ("planner", "roman_planner"):
        c = configs.get(name)
        assert c.is_planner and c.actor_network == "mlp" and c.hidden == (256, 256, 256)
        assert len(c.skill_runs) == hierarchy.NUM_SKILLS[c.mixing] and c.cases == (1, 2, 3, 4, 5, 6, 7)
    for k in range(1, 8):
        c = configs.get(f"roman_skill{k}")
        assert c.subtasks == (k,) and c.actor_network == "mlp" and not c.is_planner
    with pytest.raises(configs.ConfigError, match="needs 2 skill_runs"):
        configs.with_overrides(configs.get("planner"), dict(skill_runs=("a",)))
    with pytest.raises(configs.ConfigError, match="valid: hiker, roman"):
        configs.with_overrides(configs.get("planner"), dict(mixing="gthsl"))
    with pytest.raises(configs.ConfigError, match="give one or more of 1..7"):
        configs.with_overrides(configs.get("planner"), dict(cases=(0,)))


def _demo_file(path, kind, manip):
    """A file in envs.lab.demos' format: two episodes whose steps act on `manip`."""
    from envs.lab import demos as lab_demos

    n = len(manip)
    start = np.zeros(n, bool)
    start[[0, n // 2]] = True
    lab_demos.save(str(path), dict(
        obs=np.random.default_rng(0).normal(size=(n, OBS)).astype(np.float16),
        actions=np.zeros((n, 4), np.float32), subtask=np.asarray(manip, np.int8),
        manip=np.asarray(manip, np.int8), chain=np.asarray([2 - m % 2 for m in manip], np.int8),
        episode_start=start, episode_group=np.array([7, 3], np.int8),
        meta_json=np.array(json.dumps(dict(kind=kind, obs_size=OBS, scene_sha256_16=lab_demos._scene_hash())))))


def test_planner_demos_are_labelled_with_the_skill_of_each_manipulation(tmp_path):
    manip = [1, 2, 3, 4, 5, 6, 7, 5, 6, 7]
    _demo_file(tmp_path / "planner.npz", "cases", manip)
    for name, mixing in (("planner", "hiker"), ("roman_planner", "roman")):
        config = dataclasses.replace(configs.get(name), demos=str(tmp_path / "planner.npz"))
        demos = hierarchy.load_planner_demos(config)
        assert demos.obs.dtype == np.float32 and demos.obs.shape == (10, OBS)
        np.testing.assert_array_equal(demos.actions, hierarchy.planner_targets(np.array(manip), mixing))
        demos.check_compatible(OBS, hierarchy.NUM_SKILLS[mixing], config.subtasks)
    _demo_file(tmp_path / "chain1.npz", "subtasks", manip)
    config = dataclasses.replace(configs.get("planner"), demos=str(tmp_path / "chain1.npz"))
    with pytest.raises(ValueError, match="the planner needs long-horizon ones"):
        hierarchy.load_planner_demos(config)
    # a memory planner's input: S and the weights of the previous step's target (teacher
    # forcing), uniform at each episode's first step (rows 0 and 5)
    config = dataclasses.replace(configs.get("planner"), demos=str(tmp_path / "planner.npz"), planner_memory=True)
    demos = hierarchy.load_planner_demos(config)
    assert demos.obs.shape == (10, OBS + 2)
    want = np.asarray(hierarchy.mixing_weights(jnp.asarray(demos.actions)))  # each row's target
    want = np.concatenate([[[0.5, 0.5]], want[:-1]])
    want[5] = 0.5
    np.testing.assert_allclose(demos.obs[:, OBS:], want, atol=1e-7)
    assert demos.obs[1, OBS] > 0.99 and demos.obs[2, OBS + 1] > 0.99  # after manipulation 1, then 2
    demos.check_compatible(OBS + 2, 2, config.subtasks)
    with pytest.raises(configs.ConfigError, match="planner_memory=true is for planner configs"):
        configs.with_overrides(configs.get("skill1"), dict(planner_memory=True))
    config = dataclasses.replace(configs.get("planner"), demos=str(tmp_path / "absent.npz"))
    with pytest.raises(FileNotFoundError, match="python -m envs.lab.demos --cases 1 2 3 4 5 6 7"):
        hierarchy.load_planner_demos(config)


def test_a_handover_timeout_ends_a_return_that_never_gets_home():
    from envs.lab import LabEnv
    from hiker_jax import oracle

    lab = LabEnv(case=2, backend="mujoco")
    home = jax.vmap(lab.reset)(jax.random.PRNGKey(0)[None])
    ps = home.pipeline_state
    away = home.replace(pipeline_state=ps.replace(episode=ps.episode.replace(start=ps.episode.start + 1.0)))
    at = lambda s, k: s.replace(info=dict(s.info, subtask=np.full((1,), k, np.int32)))
    for timeout, want in ((0, [6] * 6), (3, [6, 6, 6, 6, 7, 7])):
        labeller = oracle.return_aware_labeller(lab, timeout_steps=timeout)
        memory, labels = labeller.init(at(away, 6)), []
        for k in [6, 7, 7, 7, 7, 7]:  # Push done at step 1, the grip 1 m from its start
            owner, memory = labeller.label(at(away, k), memory)
            labels.append(int(owner[0]))
        assert labels == want
        assert int(labeller.label(at(home, 7), memory)[0][0]) == 7  # home ends it either way
