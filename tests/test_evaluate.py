"""The planner trains for one iteration on the real lab (C MuJoCo, 2 worlds, frozen tiny
skills), its checkpoint round-trips, and evaluate.py turns it (and the scripted expert)
into the table, the JSON and the heat map; bad arguments and missing checkpoints error."""
import dataclasses
import gzip
import importlib.util
import json
import os
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hiker_jax import configs, hierarchy, policy_io
from hiker_jax.rl import normalize
from hiker_jax.rl.bc import Demonstrations

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OBS = 52
NUM_ENVS, UNROLL = 2, 2


def _evaluate_module():
    spec = importlib.util.spec_from_file_location("evaluate_cli", os.path.join(ROOT, "evaluate.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def planner_run(tmp_path_factory):
    """A planner trained for one iteration (PPO + GAIL + BC on labelled states) over two
    freshly initialised DyKAN skills; the run directory and the final TrainState."""
    from hiker_jax.rl.loop import train

    root = tmp_path_factory.mktemp("hierarchy")
    for k, name in enumerate(("skill1", "skill2")):
        stats = normalize.update(normalize.init(OBS), jax.random.normal(jax.random.PRNGKey(k), (16, OBS)))
        config = dataclasses.replace(configs.get(name), hidden=(8,))
        policy_io.export_policy(policy_io.init_policy(config, OBS, 4, jax.random.PRNGKey(k), stats), str(root / name))
    config = configs.with_overrides(configs.get("planner"), dict(
        skill_runs=(str(root / "skill1"), str(root / "skill2")), cases=(1, 7), backend="mujoco",
        num_envs=NUM_ENVS, unroll_length=UNROLL, num_minibatches=1, num_epochs=1,
        total_env_steps=NUM_ENVS * UNROLL, hidden=(16, 16)))
    # labelled states standing in for the long-horizon expert's: every pointer 1..7 present
    rng = np.random.default_rng(0)
    subtask = np.arange(14) % 7 + 1
    demos = Demonstrations(rng.normal(size=(14, OBS)).astype(np.float32),
                           hierarchy.planner_targets(subtask, "hiker"), subtask.astype(np.int32),
                           np.zeros(14, bool))
    env = hierarchy.make_planner_env(config)  # what train.py builds for a planner config
    result = train(config, str(root / "planner"), env=env, demos=demos, progress=False, say=lambda m: None)
    return root, jax.device_get(result.state)


def test_planner_trains_on_mixed_frozen_skills(planner_run):
    root, state = planner_run
    assert int(state.iteration) == 1 and int(state.env_steps) == NUM_ENVS * UNROLL
    # the planner's policy has 2 outputs (beta); no skill parameter is in what Adam trains
    assert state.params["log_std"].shape == (2,)
    assert set(state.params) == {"actor", "log_std", "critic_e", "critic_i"}
    out_kernels = [x for x in jax.tree.leaves(state.params["actor"]) if x.ndim == 2 and x.shape[-1] == 2]
    assert out_kernels, "the planner's output layer has 2 units"
    # and the iteration trained it: every parameter group moved from its initialisation
    config = policy_io.load_policy(str(root / "planner"), observation_size=OBS, action_size=2).config
    env = hierarchy.make_planner_env(config)
    from hiker_jax.rl.actor_critic import build
    from hiker_jax.rl.trainer import make_trainer

    agent = build(config, env.observation_size, env.action_size, 1)
    initial = make_trainer(config, env, agent, config.num_envs, use_demos=True).init(jax.random.PRNGKey(config.seed))
    for group in ("actor", "log_std", "critic_e", "critic_i"):
        moved = [float(np.abs(np.asarray(a) - np.asarray(b)).max())
                 for a, b in zip(jax.tree.leaves(initial.params[group]), jax.tree.leaves(state.params[group]))]
        assert 0 < max(moved) < 0.1, (group, max(moved))  # moved by training, not a new draw


def test_planner_checkpoint_round_trips(planner_run, tmp_path):
    root, state = planner_run
    from hiker_jax.rl.actor_critic import build

    loaded = policy_io.load_policy(str(root / "planner"), observation_size=OBS, action_size=2)
    assert loaded.step == 1 and loaded.config.mixing == "hiker"
    agent = build(loaded.config, OBS, 2, 1)
    obs = jnp.asarray(np.random.default_rng(1).normal(size=(5, OBS)), jnp.float32)
    x = normalize.normalize(state.obs_stats, obs)
    direct = jax.jit(lambda x: agent.policy_mean(state.params, state.net_state, x))(x)
    np.testing.assert_allclose(jax.jit(loaded.mean)(obs), direct, rtol=1e-6, atol=1e-6)
    # the shipped form: planner/ + skill1/ + skill2/, small, and acting the same
    out = tmp_path / "hiker"
    policy_io.export_hierarchy(str(root / "planner"), str(out))
    h = policy_io.load_hierarchy(str(out))
    assert h.mixing == "hiker" and len(h.skills) == 2
    np.testing.assert_allclose(jax.jit(h.planner.mean)(obs), direct, rtol=1e-6, atol=1e-6)
    size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(out) for f in fs)
    assert size < 2_000_000, size


def test_evaluate_writes_table_json_and_heatmap(planner_run, tmp_path, capsys):
    root, _ = planner_run
    evaluate = _evaluate_module()
    js, png = tmp_path / "table.json", tmp_path / "fig6.png"
    rc = evaluate.main(["--noise", "0.5", "--cases", "1", "--episodes", "2", "--method", "hiker", "expert",
                        "--checkpoint", str(root / "planner"), "--backend", "mujoco", "--json", str(js),
                        "--png", str(png), "--no-progress"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "Case 1" in printed and "HIKER" in printed and "Expert" in printed
    data = json.load(open(js))
    assert data["episodes"] == 2 and data["backend"] == "mujoco" and "evaluate.py" in data["command"]
    # the pool's width, on which a learned method's episodes depend (float rounding); no tail on C MuJoCo
    assert data["worlds"] == 64 and data["tail_worlds"] is None
    cells = {c["method"]: c for c in data["cells"]}
    assert set(cells) == {"hiker", "expert"}
    for c in cells.values():
        assert c["episodes"] == 2 and c["case"] == 1 and c["noise_cm"] == 0.5 and 0 <= c["successes"] <= 2
        assert c["success_rate"] == 50.0 * c["successes"]
        # case 1 needs manipulation 7 only: failures stopped at it, successes did it
        assert c["stopped_at"] == {"7": 2 - c["successes"]} and c["manipulations_done"] == c["successes"] / 2
    assert "Manipulations done per episode" in printed
    # the scripted expert presses the button of case 1 (an untrained planner does not)
    assert cells["expert"]["successes"] >= 1
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_a_memory_planner_is_fed_its_previous_weights_in_evaluation(planner_run, tmp_path):
    """A hierarchy whose planner reads [S, previous weights] (planner_memory) loads; its
    evaluation actor starts from uniform weights and carries the executed ones."""
    from envs.lab import LabEnv
    from hiker_jax import evaluation

    root, _ = planner_run
    out = tmp_path / "memory"
    config = dataclasses.replace(configs.get("planner"), planner_memory=True, hidden=(16,), skill_runs=("a", "b"))
    policy_io.export_policy(policy_io.init_policy(config, OBS + 2, 2, jax.random.PRNGKey(3)), str(out / "planner"))
    for k in (1, 2):
        shutil.copytree(root / f"skill{k}", out / f"skill{k}")
    h = policy_io.load_hierarchy(str(out), observation_size=OBS)
    assert h.memory and h.planner.observation_size == OBS + 2 and h.skills[0].observation_size == OBS
    lab = LabEnv(case=1, noise_cm=0.5, backend="mujoco")
    _, actor = evaluation.method_actor("hiker", lab, h)
    state = jax.vmap(lambda k: lab.reset_to(k, case=1))(jax.random.split(jax.random.PRNGKey(0), 2))
    memory = actor.init(state)
    np.testing.assert_array_equal(memory, np.full((2, 2), 0.5))
    out1, memory1 = actor.act(state, memory, jax.random.PRNGKey(1))
    np.testing.assert_allclose(out1, h.planner.mean(jnp.concatenate([state.obs, memory], -1)), atol=1e-6)
    np.testing.assert_allclose(memory1, hierarchy.mixing_weights(jnp.clip(out1, -1, 1)), atol=1e-6)


@pytest.mark.parametrize("argv, message", [
    (["--noise", "-1"], "must be a finite number >= 0"),
    (["--noise", "0.5", "--cases", "8"], "valid cases are 1..7"),
    (["--noise", "0.5", "--cases", "2-9"], "valid cases are 1..7"),
    (["--noise", "0.5", "--method", "gthsl"], "choose from 'hiker', 'roman', 'expert'"),
    (["--noise", "0.5", "--episodes", "0"], "must be >= 1"),
    (["--noise", "0.5", "--method", "hiker", "roman", "--checkpoint", "x"], "names one hierarchy"),
    (["--noise", "0.5", "--deadline-s", "0"], "must be a finite number of seconds > 0"),
    (["--noise", "0.5", "--cases", "3-1"], "case range '3-1' is empty"),
    (["--noise", "0.5", "--worlds", "0"], "argument --worlds: worlds 0 must be >= 1"),
    (["--noise", "0.5", "--chunk", "0"], "argument --chunk: chunk (decisions per call) 0 must be >= 1"),
])
def test_bad_arguments_are_one_line_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        _evaluate_module().main(argv)
    assert e.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()  # the error alone, no usage block
    assert len(lines) == 1 and lines[0].startswith("evaluate.py: error: ") and message in lines[0], lines


def test_a_missing_checkpoint_is_the_whole_output_in_one_line(tmp_path):
    """As a user sees it (a fresh process): no import-time chatter before the error
    (mujoco-mjx prints a line per absent optional Warp module when brax imports it)."""
    missing = tmp_path / "none"
    run = subprocess.run([sys.executable, "evaluate.py", "--noise", "0.5", "--checkpoint", str(missing)],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    lines = (run.stdout + run.stderr).strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"evaluate.py: error: {missing}: no such directory"), lines


def test_a_deadline_passed_before_any_cell_writes_nothing_and_says_so(tmp_path, capsys):
    js = tmp_path / "table.json"
    rc = _evaluate_module().main(["--noise", "0.5", "1.0", "--cases", "1", "--episodes", "1", "--method", "expert",
                                  "--backend", "mujoco", "--deadline-s", "1e-9", "--json", str(js), "--no-progress"])
    captured = capsys.readouterr()
    assert rc == 1 and not js.exists()
    assert "not run (the --deadline-s 1e-09 had passed): Expert 0.5 cm case 1, Expert 1.0 cm case 1" in captured.out
    assert "nothing to write" in captured.err


def test_missing_checkpoint_names_the_path_and_the_command(tmp_path, capsys):
    missing = tmp_path / "no_such_hierarchy"
    assert _evaluate_module().main(["--noise", "0.5", "--checkpoint", str(missing), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "python train.py --config skill1" in err and "policy_io" in err


def test_pool_results_do_not_depend_on_the_pool_size():
    """A world that finishes takes the next episode; a scripted expert's episode depends
    only on its key, so 1 world playing 3 episodes in turn (in any order) equals 3 worlds at
    once, and moving the last episodes to a narrower pool changes nothing. (A learned
    method's episodes also depend on the batch width through float rounding.)"""
    from envs.lab import LabEnv
    from hiker_jax import evaluation

    lab = LabEnv(case=1, noise_cm=2.0, backend="mujoco")
    env, actor = evaluation.method_actor("expert", lab)
    keys, case_index = evaluation.episode_keys(0, [1], 2.0, 3)  # 14, 24, 47 decisions
    wide = evaluation.make_pool_runner(env, actor, [lab.reset], keys, case_index, 3)
    # 3 worlds at once; 1 world playing the episodes in turn, in reverse order
    out = [evaluation.run_pool(wide, jax.random.PRNGKey(0), 3),
           evaluation.run_pool(evaluation.make_pool_runner(env, actor, [lab.reset], keys, case_index, 1,
                                                           order=np.array([2, 1, 0])), jax.random.PRNGKey(0), 3)]
    # 3 worlds (the same compiled programs), the last 2 playing episodes moved to a 2-world
    # tail pool, then the last one to a 1-world pool (chunks of 10 decisions, so the moves
    # happen while episodes still play); a single width moves once
    tail = evaluation.play_pool(wide, jax.random.PRNGKey(0), 3, chunk=10, tail_worlds=(1, 2, 5))
    assert tail.tail_moves == ((2, 1), (1, 2)) and tail.tail_from == 1
    out.append((tail.success, tail.length, tail.pointer))
    once = evaluation.play_pool(wide, jax.random.PRNGKey(0), 3, chunk=10, tail_worlds=2)
    assert once.tail_moves == ((2, 1),)
    out.append((once.success, once.length, once.pointer))
    # with two ended in the first 30 decisions, the move goes straight to the narrowest width
    narrowest = evaluation.play_pool(wide, jax.random.PRNGKey(0), 3, chunk=30, tail_worlds=(2, 1))
    assert narrowest.tail_moves == ((1, 2),)
    out.append((narrowest.success, narrowest.length, narrowest.pointer))
    for other in out[1:]:
        for a, b in zip(out[0], other):
            np.testing.assert_array_equal(a, b)
    assert out[0][0].all() and (out[0][1] > 1).all() and len(set(out[0][1].tolist())) > 1
    # a deadline already past: play stops after the first call, when the shortest episode
    # has just ended; it keeps its result, the others come back unended with their age
    first = int(out[0][1].min())
    cut = evaluation.play_pool(wide, jax.random.PRNGKey(0), 3, chunk=first, deadline=0.0)
    done = out[0][1] == first
    assert not cut.complete and cut.ended.tolist() == done.tolist()
    for a, b in zip(out[0], (cut.success, cut.length, cut.pointer)):
        np.testing.assert_array_equal(a[done], b[done])
    assert (cut.length[~done] == 0).all() and cut.playing_age.tolist() == np.where(done, 0, first).tolist()
    assert tail.complete and tail.playing_age is None
    # evaluate's cells of the cut run: the unended episodes count as failures, and the table
    # marks the cell as a lower bound with its upper one
    (cell,) = evaluation.group_cells("expert", [2.0], [1], 3, cut, 1.0, 0).values()
    assert (cell.successes, cell.unfinished) == (int(done.sum()), int((~done).sum()))
    assert cell.success_rate_at_most == 100.0 and cell.mean_success_steps == first
    assert cell.stopped_at == {"7": 0} and cell.manipulations_done == 1.0  # over the ended episodes
    table = evaluation.format_table([cell])
    assert f">={cell.success_rate:5.1f}" in table and f"{int((~done).sum())} of 3 episodes still playing" in table
    # with how far the youngest of them had come (a bound on when they could still succeed)
    assert cell.unfinished_age == first and f"(each {first}+ decisions in)" in table
    # the manipulations-done table marks the cut cell too
    assert "1.0/1*" in evaluation.format_progress([cell])
    assert "*" not in evaluation.format_progress([dataclasses.replace(cell, unfinished=0)])
    (whole,) = evaluation.group_cells("expert", [2.0], [1], 3, tail, 1.0, 0).values()
    assert (whole.successes, whole.unfinished, whole.unfinished_age) == (3, 0, None)
    assert ">=" not in evaluation.format_table([whole])


def test_longest_first_plays_the_longest_labels_first():
    from hiker_jax import evaluation

    labels = np.array([0, 1, 2, 0, 1, 2])
    order = evaluation.longest_first(labels, lambda j: [1, 7, 3][j])
    assert order.tolist() == [1, 4, 2, 5, 0, 3]  # label 1 (7), then 2 (3), then 0; stable


def test_progress_of_counts_where_failed_episodes_stopped():
    """Case 3 needs manipulations 5, 6, 7: a failure with the pointer at 6 did one of them,
    a success all three; stopped_at counts failures by the manipulation they stopped at."""
    from hiker_jax import evaluation

    success = np.array([True, False, False, False])
    pointer = np.array([8, 6, 6, 5])
    stopped, done = evaluation.progress_of(3, success, pointer)
    assert stopped == {"5": 1, "6": 2, "7": 0}
    assert done == (3 + 1 + 1 + 0) / 4
    cell = evaluation.CellResult("hiker", 0.5, 3, 4, 1, 100.0, 1.0, 0, stopped, done)
    assert cell.needs == (5, 6, 7)
    text = evaluation.format_progress([cell])
    assert "1.2/3" in text and "Case 3" in text


def test_one_program_per_method_over_noises_and_cases(planner_run, monkeypatch):
    """Case and noise level are data of the reset: "hiker" runs every (noise, case) cell in
    one pool program; the expert (noise-aware tolerances fixed in its policy) one per noise."""
    from hiker_jax import evaluation

    root, _ = planner_run
    made = []
    original = evaluation.make_pool_runner
    monkeypatch.setattr(evaluation, "make_pool_runner",
                        lambda *a, **k: made.append(len(a[3])) or original(*a, **k))
    h = evaluation.load_method("hiker", str(root / "planner"))
    cells = evaluation.evaluate(["hiker"], noises=[0.5, 1.0], cases=[1, 2], episodes=1, backend="mujoco",
                                hierarchies={"hiker": h}, progress=False)
    cells += evaluation.evaluate(["expert"], noises=[0.5, 1.0], cases=[1], episodes=1, backend="mujoco",
                                 progress=False)
    assert made == [4, 1, 1]  # episodes per program: hiker all 4 cells, the expert 1 per noise
    assert [(c.method, c.noise_cm, c.case) for c in cells] == [
        ("hiker", 0.5, 1), ("hiker", 0.5, 2), ("hiker", 1.0, 1), ("hiker", 1.0, 2),
        ("expert", 0.5, 1), ("expert", 1.0, 1)]
    assert len({c.group_wall_s for c in cells[:4]}) == 1
    assert all(c.successes == 1 for c in cells[4:])  # the scripted expert presses case 1's button


@pytest.mark.parametrize("method, skills, network", [("hiker", 2, "dykan"), ("roman", 7, "mlp")])
def test_shipped_hierarchies_load_and_act(method, skills, network):
    """`python evaluate.py --method hiker|roman` right after install: the shipped
    checkpoints load with their skills checked; mixing weights sum to one, skills act."""
    from hiker_jax.evaluation import DEFAULT_CHECKPOINTS, load_method
    from hiker_jax.hierarchy import weights

    h = load_method(method, DEFAULT_CHECKPOINTS[method])
    assert h.mixing == method and len(h.skills) == skills
    assert all(s.config.actor_network == network for s in h.skills)
    obs = jax.random.normal(jax.random.PRNGKey(0), (8, h.planner.observation_size))
    w = np.asarray(weights(method, h.planner.mean(obs)))
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-5)
    for skill in h.skills:
        a = np.asarray(skill.mean(obs))
        assert a.shape == (8, 4) and np.all(np.isfinite(a))


def test_failures_by_position_counts_who_reached_each_manipulation():
    from hiker_jax import analysis
    from hiker_jax.evaluation import CellResult

    fields = dict(method="hiker", noise_cm=0.5, successes=7, mean_success_steps=None, group_wall_s=0.0, seed=0)
    cells = [CellResult(case=3, episodes=10, stopped_at={"5": 2, "6": 1}, **fields),
             CellResult(case=1, episodes=10, stopped_at={}, **fields),
             CellResult(case=3, episodes=10, stopped_at={"5": 9}, **{**fields, "method": "roman"})]
    table = analysis.failures_by_position(cells, method="hiker")
    assert table[5] == {"first": (2, 10), "after": (0, 0)}
    assert table[6] == {"first": (0, 0), "after": (1, 8)}
    assert table[7] == {"first": (0, 10), "after": (0, 7)}  # case 1 starts at 7, case 3 reaches it


def test_merge_joins_parts_of_one_table_and_refuses_clashes(tmp_path, capsys):
    """evaluate.py --merge: cells run in parts become one table (the union of the cells, in
    order; each part's command and wall time kept); parts that disagree or overlap, and
    --merge without an output, are one-line errors that name the problem."""
    from hiker_jax import analysis, evaluation
    from hiker_jax.evaluation import CellResult

    def part(name, cells, **meta):
        path = str(tmp_path / name)
        meta = dict(command=f"python evaluate.py {name}", episodes=10, seed=0, backend="mujoco", robot="hand",
                    seeds="s", wall_s=5.0, device="cpu", checkpoints={"hiker": "/h"}, **meta)
        evaluation.write_json([CellResult(method="hiker", noise_cm=n, case=c, episodes=10, successes=s,
                                          mean_success_steps=None, group_wall_s=5.0, seed=0) for n, c, s in cells],
                              path, meta)
        return path

    a = part("a.json", [(1.0, 7, 3), (1.0, 1, 10)])
    b = part("b.json", [(0.5, 2, 9)])
    out = str(tmp_path / "all.json")
    assert _evaluate_module().main(["--merge", a, b, "--json", out]) == 0
    meta, cells = analysis.load_evaluation(out)
    assert [(c.noise_cm, c.case, c.successes) for c in cells] == [(0.5, 2, 9), (1.0, 1, 10), (1.0, 7, 3)]
    assert meta["noises"] == [0.5, 1.0] and meta["cases"] == [1, 2, 7] and meta["wall_s"] == 10.0
    assert meta["device"] == "cpu"
    assert [p["command"] for p in meta["parts"]] == ["python evaluate.py a.json", "python evaluate.py b.json"]
    again = str(tmp_path / "again.json")  # a merged file merges on, keeping its parts
    assert _evaluate_module().main(["--merge", out, part("c.json", [(2.0, 7, 1)]), "--json", again]) == 0
    assert len(analysis.load_evaluation(again)[0]["parts"]) == 3
    packed = str(tmp_path / "again.json.gz")  # results/ keeps some tables gzipped
    with open(again, "rb") as f, gzip.open(packed, "wb") as g:
        g.write(f.read())
    assert analysis.load_evaluation(packed) == analysis.load_evaluation(again)
    assert analysis.load_evaluation(again)[0]["complete"] is True
    cut_cell = CellResult(method="hiker", noise_cm=1.5, case=7, episodes=10, successes=2, mean_success_steps=None,
                          group_wall_s=5.0, seed=0, unfinished=6)  # a part cut by --deadline-s
    cut = str(tmp_path / "cut.json")
    evaluation.write_json([cut_cell], cut, dict(command="python evaluate.py cut", episodes=10, seed=0,
                                                backend="mujoco", robot="hand", seeds="s", wall_s=5.0, device="cpu",
                                                checkpoints={"hiker": "/h"}, complete=False, deadline_s=5.0,
                                                not_run=[dict(method="hiker", noise_cm=1.5, case=6)]))
    joined = str(tmp_path / "joined.json")
    assert _evaluate_module().main(["--merge", a, cut, "--json", joined]) == 0
    meta, cells = analysis.load_evaluation(joined)
    assert meta["complete"] is False and meta["not_run"] == [dict(method="hiker", noise_cm=1.5, case=6)]
    assert [c.unfinished for c in cells if c.noise_cm == 1.5] == [6] and meta["parts"][-1]["deadline_s"] == 5.0
    rerun = str(tmp_path / "rerun.json")  # the cell the deadline left out, played by a later call
    assert _evaluate_module().main(["--merge", joined, part("g.json", [(1.5, 6, 4)]), "--json", rerun]) == 0
    assert analysis.load_evaluation(rerun)[0]["not_run"] == []
    not_json = tmp_path / "notes.json"
    not_json.write_text("{not json")
    for argv, message in [
        (["--merge", a, a, "--json", out], "is also in"),
        (["--merge", a, part("d.json", [(2.0, 1, 1)]), "--noise", "0.5", "--json", out], "no --noise"),
        (["--merge", a, part("e.json", [(2.0, 1, 1)]).replace("e.json", "f.json"), "--json", out], "no such file"),
        (["--merge", a, b], "needs --json"),
        (["--merge", a, str(not_json), "--json", out], f"{not_json}: not an evaluate.py --json file"),
    ]:
        with pytest.raises(SystemExit):
            _evaluate_module().main(argv)
        assert message in capsys.readouterr().err.strip().splitlines()[-1]
    with open(b) as f:
        other_seed = json.load(f)
    other_seed["seed"] = 1
    with open(b, "w") as f:
        json.dump(other_seed, f)
    with pytest.raises(SystemExit):
        _evaluate_module().main(["--merge", a, b, "--json", out])
    assert "seed 1 differs" in capsys.readouterr().err
