"""Every notebook runs top to bottom on CPU at its small sizes (HIKER_NB_SMALL=1) and writes
its figures (into a temporary HIKER_FIGURES, not docs/figures); the shipped .ipynb files are
built from the current scripts; the figures they ship exist. Fig. 5's critic columns are
exercised on a run directory holding a training state (tiny skill-1 networks), Fig. 4's
seed bands on two copies of a shipped log."""
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("sklearn")

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
sys.path.insert(0, str(NOTEBOOKS))
import make_notebooks  # noqa: E402

# notebook -> the figures it writes (docs/figures/<name> when built by make_notebooks.py)
FIGURES = {
    "01_lab_environment": ["lab_subtask_starts.png", "lab_case_starts.png", "lab_step_traces.png", "lab_state.png",
                           "lab_noise.png", "lab_expert_episode.png"],
    "02_dykan": ["dykan_basis.png", "dykan_dyt_bounds.png", "dykan_edges.png", "dykan_low_rank.png",
                 "dykan_growth.png"],
    "03_training_curves": ["fig4_reward_curves.png", "skill_success.png",
                           "planner_success_curve.png", "gpu_skill_curves.png"],
    "04_hidden_states": ["fig5_tsne.png"],
    "05_long_horizon": ["fig6_heatmap.png"],
}
RENDERS = {"01_lab_environment"}  # needs a headless GL backend (EGL or OSMesa)
SHIPPED_SKILL2 = ROOT / "hiker_jax" / "checkpoints" / "hiker" / "skill2"


def _gl_backend():
    """The first MUJOCO_GL under which the lab renders in a fresh process, or None."""
    probe = ("from envs.lab import LabEnv, render; import jax; env = LabEnv(subtasks=(1,), backend='mujoco'); "
             "render(env, env.reset(jax.random.PRNGKey(0)), width=32, height=24)")
    for backend in dict.fromkeys([os.environ.get("MUJOCO_GL"), "egl", "osmesa"]):
        if backend is None:
            continue
        env = {**os.environ, "MUJOCO_GL": backend}
        if subprocess.run([sys.executable, "-c", probe], cwd=ROOT, env=env, capture_output=True).returncode == 0:
            return backend
    return None


@pytest.fixture(scope="module")
def skill_run(tmp_path_factory):
    """A skill-1 run directory as train.py starts it: config.json and the TrainState it
    trains from (actor AND both critics, at their initialisation) saved by the training's
    own Checkpointer under checkpoints/0/. One hidden DyKAN layer of 8 and 2 worlds keep
    it cheap: no training iteration is compiled (that alone costs ~40 s on 2 loaded cores)."""
    import jax

    from hiker_jax import checkpoint, configs
    from hiker_jax.rl import actor_critic, loop
    from hiker_jax.rl.trainer import make_trainer

    config = configs.with_overrides(configs.get("skill1"), dict(hidden=(8,), backend="mujoco", num_envs=2))
    run = tmp_path_factory.mktemp("nb") / "skill1_run"
    run.mkdir()
    env = loop.make_lab_env(config)
    agent = actor_critic.build(config, env.observation_size, env.action_size, 1)
    state = jax.jit(make_trainer(config, env, agent, config.num_envs, use_demos=False).init)(jax.random.PRNGKey(0))
    loop.save_config(config, str(run))
    ckpt = checkpoint.Checkpointer(str(run))
    ckpt.save(0, state)
    ckpt.close()
    return run


def _execute(name, figures, extra_env, monkeypatch):
    monkeypatch.setenv("HIKER_NB_SMALL", "1")
    monkeypatch.setenv("HIKER_FIGURES", str(figures))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    # the python3 kernel spec may name "python": make that this interpreter (an unactivated venv)
    monkeypatch.setenv("PATH", os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    for key, value in extra_env.items():
        monkeypatch.setenv(key, value)
    nb = make_notebooks.to_notebook((NOTEBOOKS / f"{name}.py").read_text())
    # the kernel starts in notebooks/, where `jupyter lab notebooks/` starts it
    return make_notebooks.execute(nb, timeout=600, path=NOTEBOOKS)  # CellExecutionError (cell, traceback) on failure


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_notebook_runs_and_writes_its_figures(name, tmp_path, monkeypatch, request):
    extra = {}
    if name in RENDERS:
        backend = _gl_backend()
        if backend is None:
            pytest.skip("no headless GL backend (EGL or OSMesa) renders the lab here")
        extra["MUJOCO_GL"] = backend
    if name == "04_hidden_states":
        extra["HIKER_NB_RUNS"] = os.pathsep.join([str(request.getfixturevalue("skill_run")), str(SHIPPED_SKILL2)])
    nb = _execute(name, tmp_path, extra, monkeypatch)
    written = sorted(p.name for p in tmp_path.glob("*.png"))
    assert written == sorted(FIGURES[name])
    for fig in written:
        assert (tmp_path / fig).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    if name == "04_hidden_states":  # the run directory gave both critics, the export only the actor
        text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
        assert "critic r_e's first hidden layer" in text and "no critic r_e in" in text


def test_every_notebook_is_tested_shipped_and_current():
    """Each notebooks/*.py has its figures listed here, a shipped .ipynb built from the
    current script (same cells, executed: outputs present), and its figures in docs/figures."""
    scripts = sorted(p.stem for p in NOTEBOOKS.glob("[0-9]*.py"))
    assert scripts == sorted(FIGURES)
    assert sorted(p.stem for p in NOTEBOOKS.glob("*.ipynb")) == scripts
    for name in scripts:
        built = make_notebooks.to_notebook((NOTEBOOKS / f"{name}.py").read_text())
        shipped = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
        assert [(c.cell_type, c.source) for c in shipped.cells] == [(c.cell_type, c.source) for c in built.cells], \
            f"{name}.ipynb is out of date: python notebooks/make_notebooks.py notebooks/{name}.py"
        assert all(c.get("execution_count") for c in shipped.cells if c.cell_type == "code"), name
        for fig in FIGURES[name]:
            assert (ROOT / "docs" / "figures" / fig).exists(), fig


def test_runs_group_by_method_and_seed_with_a_band(tmp_path):
    """Fig. 4's grouping reads model, method and seed from config.json; two seeds of one
    method (seed 1's rewards a shifted copy of seed 0's) give a band that contains both
    curves, with mean halfway."""
    import csv
    import gzip

    import numpy as np

    from hiker_jax import analysis, plots

    shipped = ROOT / "results" / "h100-2026-12-12" / "skill1"
    with gzip.open(shipped / "metrics.csv.gz", "rt") as f:
        rows = list(csv.DictReader(f))
    for seed in (0, 1):
        run = tmp_path / f"skill1_seed{seed}"
        run.mkdir()
        with gzip.open(run / "metrics.csv.gz", "wt", newline="") as f:
            out = csv.DictWriter(f, fieldnames=list(rows[0]))
            out.writeheader()
            for row in rows:
                value = row["reward_window/mean"]
                shifted = str(float(value) - 2.0 * seed) if value not in ("", "nan") else value
                out.writerow({**row, "reward_window/mean": shifted})
        config = json.loads((shipped / "config.json").read_text())
        (run / "config.json").write_text(json.dumps({**config, "seed": seed}))
    finetune = tmp_path / "skill1_finetune"
    finetune.mkdir()
    shutil.copy(shipped / "metrics.csv.gz", finetune / "metrics.csv.gz")
    (finetune / "config.json").write_text(json.dumps({**config, "seed": 0, "init_from": "elsewhere"}))
    runs = [analysis.load_run(d) for d in analysis.find_runs([str(tmp_path)])]
    runs, finetunes = analysis.split_finetunes(runs)
    assert [r.path for r in finetunes] == [str(finetune)]
    groups = analysis.group_runs(runs)
    model = f"skill model 1 · {config['backend']}, {config['num_envs']} worlds, {config['total_env_steps'] / 1e6:.3g} M env steps"
    assert list(groups) == [model]
    (method, seeds), = groups[model].items()
    assert method == "DyKAN λ=0.1" and [r.seed for r in seeds] == [0, 1]
    curves = [plots.series(r.columns, "reward_window/mean") for r in seeds]
    x, mid, lo, hi = plots.seed_band(curves)
    on_x = [np.interp(x, cx, cy) for cx, cy in curves]
    assert len(x) > 10
    np.testing.assert_allclose(lo, on_x[1], atol=1e-5)  # seed 1 lies 2 below seed 0 everywhere
    np.testing.assert_allclose(hi, on_x[0], atol=1e-5)
    np.testing.assert_allclose(mid, on_x[0] - 1.0, atol=1e-5)
    fig = plots.plot_training_curves(analysis.curve_groups(groups))
    assert any(len(ax.collections) for ax in fig.axes)  # the band is drawn


def test_run_bundle_round_trips_and_keeps_settings_apart(tmp_path):
    """pack_runs keeps a sweep's curves in one gzipped JSON that load_runs reads back as the
    same runs (config, curve columns to 3 digits, NaN kept); runs of another number of worlds
    are another model row, not a seed; curve_summary's end value is the mean of the last
    points and lies inside its min-max over seeds."""
    import numpy as np

    from hiker_jax import analysis, plots

    shipped = ROOT / "results" / "h100-2026-12-12" / "skill1"
    config = json.loads((shipped / "config.json").read_text())
    paths = []
    for seed, worlds in ((0, 128), (1, 128), (0, 512)):
        run = tmp_path / "sweep" / f"skill1_mlp_seed{seed}_w{worlds}"
        run.mkdir(parents=True)
        shutil.copy(shipped / "metrics.csv.gz", run / "metrics.csv.gz")
        (run / "config.json").write_text(json.dumps({**config, "seed": seed, "num_envs": worlds,
                                                     "actor_network": "mlp", "critic_network": "mlp"}))
        (run / "train.log").write_text("...\ndone: it\nwall_s 12\n")
        paths.append(str(run))
    with pytest.raises(ValueError, match="runs.json.gz"):
        analysis.pack_runs(paths, str(tmp_path / "sweep.json"))
    with pytest.raises(ValueError, match="not a run directory"):
        analysis.pack_runs([str(tmp_path)], str(tmp_path / "x.runs.json.gz"))
    out = tmp_path / "kept" / "sweep.runs.json.gz"
    out.parent.mkdir()
    analysis.pack_runs(paths, str(out), note="test")
    first_bytes = out.read_bytes()
    analysis.pack_runs(paths, str(out), note="test")
    assert out.read_bytes() == first_bytes  # reproducible: no timestamp inside
    loaded = analysis.load_runs([str(out.parent)])
    assert [r.path for r in loaded] == sorted(f"{out}:{os.path.normpath(p)}" for p in paths)
    original, first = analysis.load_run(paths[0]), loaded[0]  # paths[0] sorts first
    assert first.config == original.config
    for key in ("env_steps", "success_window/mean", "reward_window/mean"):
        a, b = original.columns[key], first.columns[key]
        assert np.array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(b[~np.isnan(b)], a[~np.isnan(a)], rtol=5e-3)
    assert "reward_window/mean" in first.columns and "bc_loss" not in first.columns
    groups = analysis.group_runs(loaded)
    budget = f"{config['total_env_steps'] / 1e6:.3g} M env steps"
    assert sorted(groups) == [f"skill model 1 · {config['backend']}, 128 worlds, {budget}",
                              f"skill model 1 · {config['backend']}, 512 worlds, {budget}"]
    # a longer budget is another setting too (its schedules, e.g. BC's decay, are laid over it)
    assert analysis.setting_label({**config, "total_env_steps": 3_200_000}).endswith(", 3.2 M env steps")
    assert analysis.setting_label({**config, "total_env_steps": 600_000, "freeze_obs_stats": True}).endswith(
        "128 worlds, 0.6 M env steps, held normaliser".replace("128", str(config["num_envs"])))
    row, = [r for r in analysis.curve_summary(groups) if "128" in r["model"]]
    # an MLP on the DyKAN skill's config keeps its 3 x 16 width, which method_label names
    assert row["method"] == "MLP, hidden 16x3" and row["seeds"] == [0, 1]
    ends = [np.mean(plots.series(r.columns, "success_window/mean")[1][-5:]) for r in loaded
            if r.config["num_envs"] == 128]
    assert row["final"] == pytest.approx(float(np.mean(ends)))
    assert row["final_min"] <= row["final"] <= row["final_max"] and 0.0 <= row["area"] <= 1.0
    # the area from decision 4,000 on leaves out each run's points before 4,000 x 128 env steps
    late, = [r for r in analysis.curve_summary(groups, area_from_decision=4000) if "128" in r["model"]]
    areas = []
    for r in loaded:
        if r.config["num_envs"] == 128:
            x, y = plots.series(r.columns, "success_window/mean")
            areas.append(np.mean(y[x >= 4000 * 128]))
            assert (x < 4000 * 128).any() and (x >= 4000 * 128).any()
    assert late["area"] == pytest.approx(float(np.mean(areas))) and late["final"] == row["final"]

    # A sweep finished over two sessions: the second call's bundle merges the first's, its
    # own run replacing the bundled one of the same path, and keeps both commands.
    first_part = tmp_path / "first.runs.json.gz"
    analysis.pack_runs(paths[:2], str(first_part), note="call 1")
    assert analysis.bundle_run_paths(str(first_part)) == sorted(os.path.normpath(p) for p in paths[:2])
    merged = tmp_path / "merged.runs.json.gz"
    bundle = analysis.pack_runs(paths[1:], str(merged), note="call 2", merge=[str(first_part)])
    assert bundle["note"] == "call 2\ncall 1"
    assert analysis.bundle_run_paths(str(merged)) == sorted(os.path.normpath(p) for p in paths)
    assert {r.path.split(":")[-1]: r.config for r in analysis.load_runs([str(merged)])} == {
        r.path.split(":")[-1]: r.config for r in loaded}
    with pytest.raises(FileNotFoundError, match="no such run bundle"):
        analysis.pack_runs(paths, str(merged), merge=[str(tmp_path / "missing.runs.json.gz")])


def test_method_label_names_widths_other_than_the_papers():
    """Fig. 4's legend: a run at the paper's width for its network is the plain method; a
    width diagnostic (DyKAN at 64, an MLP at 16) is a method of its own, not a seed of it."""
    from hiker_jax import analysis

    dykan = dict(actor_network="dykan", critic_network="dykan", grid_step=0.1)
    assert analysis.method_label({**dykan, "hidden": [16, 16, 16]}) == "DyKAN λ=0.1"
    assert analysis.method_label({**dykan, "hidden": [64, 64, 64]}) == "DyKAN λ=0.1, hidden 64x3"
    assert analysis.method_label({**dykan, "hidden": [32, 16]}) == "DyKAN λ=0.1, hidden 32-16"
    mlp = dict(actor_network="mlp", critic_network="mlp", grid_step=None)
    assert analysis.method_label({**mlp, "hidden": [256, 256, 256]}) == "MLP"
    assert analysis.method_label({**mlp, "hidden": [16, 16, 16]}) == "MLP, hidden 16x3"
    assert analysis.method_label({"mixing": "hiker", "hidden": [256] * 3}) == "planner (hiker)"


def test_fig4_table_lists_every_method_of_a_bundle_in_the_papers_order():
    """experiments/fig4_table.py (RESULTS.md's Fig. 4 table) over the shipped chain-2 sweep:
    one row per method, the paper's order, success inside its seeds' range."""
    import re
    import subprocess
    import sys

    bundle = ROOT / "results" / "cpu-2026-12-18" / "fig4_skill2.runs.json.gz"
    done = subprocess.run([sys.executable, str(ROOT / "experiments" / "fig4_table.py"), str(bundle)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    rows = [l for l in done.stdout.splitlines() if l.startswith("| ") and not l.startswith("| method")]
    methods = [r.split(" | ")[0][2:] for r in rows]
    assert methods[:4] == ["DyKAN λ=0.2", "DyKAN λ=0.1", "DyKAN λ=0.05", "DyKAN w/o DyT"]
    assert methods[-3:] == ["MLP", "multi-critic MLP", "MLP + DyT"] and len(methods) == 11
    for row in rows:
        mean, lo, hi = map(int, re.search(r"\*\*(\d+)\*\* \[(\d+), (\d+)\]", row).groups())
        assert lo <= mean <= hi
    missing = subprocess.run([sys.executable, str(ROOT / "experiments" / "fig4_table.py"), "/no/such/dir"],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode != 0 and "no runs under /no/such/dir" in missing.stderr


def test_fig4_table_lists_the_runs_a_sweep_still_lacks():
    """--missing over the GPU sweep: a fig4.sh command a variant left, its seeds left."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(ROOT / "experiments" / "fig4_table.py"), "--missing", str(
        ROOT / "results" / "gpu-2026-12-25" / "fig4_gpu.runs.json.gz")], capture_output=True, text=True, timeout=120)
    lines = done.stdout.splitlines()
    assert len(lines) == 11 and 'bash experiments/fig4.sh skill2 "0 1 2" 9 mlp_dyt' in lines, done.stderr
    assert lines[-1] == "30 runs missing" and not [x for x in lines if "_0." in x or x.endswith((" mlp", "tic"))]


def test_fig4_table_adds_the_end_evaluation_a_run_kept(tmp_path):
    """fig4.sh EVAL_EPISODES: a run's skill_eval.json (made here by skill_eval itself) is
    packed with its curves, and fig4_table shows its deterministic success, from the bundle
    and from the run directory alike."""
    import subprocess
    import sys

    from hiker_jax import analysis, skill_eval

    shipped, run = ROOT / "results" / "h100-2026-12-12" / "skill2", tmp_path / "runs" / "skill2_mlp_seed0"
    run.mkdir(parents=True)
    for name in ("metrics.csv.gz", "config.json"):
        shutil.copy(shipped / name, run / name)
    assert skill_eval.main(["--policy", str(SHIPPED_SKILL2), "--episodes", "1", "--subtasks", "2", "--backend",
                            "mujoco", "--json", str(run / "skill_eval.json")]) == 0
    rate = json.loads((run / "skill_eval.json").read_text())["results"]["0.5"]["2"]["success"]
    assert analysis.end_eval(str(run))["success"] == {"0.5": {"2": rate}} and analysis.end_eval(str(tmp_path)) is None
    bundle = tmp_path / "b.runs.json.gz"
    analysis.pack_runs([str(run)], str(bundle))
    for root in (bundle, tmp_path / "runs"):
        done = subprocess.run([sys.executable, str(ROOT / "experiments" / "fig4_table.py"), str(root)],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        header, _, row = [line for line in done.stdout.splitlines() if line.startswith("|")]
        assert header.endswith("| deterministic at 0.5 cm, % of 1 |") and row.endswith(f"| {100 * rate:.0f} |")


def test_a_run_kept_with_its_metrics_gzipped_reads_as_the_csv(tmp_path):
    """results/ keeps long runs' metrics.csv gzipped (metrics.csv.gz): find_runs finds them
    and load_run / experiments/cost.py read the same numbers as from the CSV."""
    import gzip
    import subprocess
    import sys

    import numpy as np

    from hiker_jax import analysis

    shipped = ROOT / "results" / "h100-2026-12-12" / "skill1"  # kept gzipped
    assert not (shipped / "metrics.csv").exists()
    plain_run, kept = tmp_path / "plain", tmp_path / "kept"
    for run in (plain_run, kept):
        run.mkdir()
        for name in ("config.json", "train.log"):  # train.log: cost.py's wall time
            shutil.copy(shipped / name, run / name)
    (plain_run / "metrics.csv").write_bytes(gzip.decompress((shipped / "metrics.csv.gz").read_bytes()))
    shutil.copy(shipped / "metrics.csv.gz", kept / "metrics.csv.gz")
    assert analysis.find_runs([str(tmp_path)]) == [str(kept), str(plain_run)]
    plain, packed = analysis.load_run(str(plain_run)), analysis.load_run(str(kept))
    assert plain.columns.keys() == packed.columns.keys() and len(plain.columns["env_steps"]) > 10
    for key, column in plain.columns.items():
        np.testing.assert_array_equal(column, packed.columns[key])
    costs = [subprocess.run([sys.executable, str(ROOT / "experiments" / "cost.py"), str(r), "--card", "H100"],
                            capture_output=True, text=True, timeout=120) for r in (plain_run, kept)]
    assert all(c.returncode == 0 for c in costs), costs[1].stderr
    assert costs[0].stdout.replace(str(plain_run), "RUN") == costs[1].stdout.replace(str(kept), "RUN")


def test_cost_of_a_staged_run_sums_its_stages_and_timed_processes(tmp_path):
    """A run of bench/gpu_skill2_timed.sh (seconds.txt, stage1/, stage2/) is one cost row:
    env steps summed over the stages, wall time the sum of seconds.txt's processes."""
    import json
    import subprocess
    import sys

    from hiker_jax import plots

    kept = ROOT / "results" / "h100-2026-12-24" / "skill2_timed"
    run = tmp_path / "staged"
    for stage in ("stage1", "stage2"):
        (run / stage).mkdir(parents=True)
        for name in ("config.json", "metrics.csv.gz"):
            shutil.copy(kept / stage / name, run / stage / name)
    # seconds.txt's lines in another order than the stages, one process more for stage 2
    (run / "seconds.txt").write_text("stage2a 10.5\nstage1 100.0\nstage2b 20.25\n")
    (run / "stage10").mkdir()  # a directory without a stage's files is not a stage
    out = tmp_path / "cost.json"
    done = subprocess.run([sys.executable, str(ROOT / "experiments" / "cost.py"), str(run), "--card", "H100",
                           "--json", str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    row, = json.load(open(out))
    last = [plots.metrics_rows(str(run / s / "metrics.csv"))[-1] for s in ("stage1", "stage2")]
    assert row["env_steps"] == sum(int(float(r["env_steps"])) for r in last) > 0
    assert row["wall_s"] == 130.75
    assert row["steps_per_s"] == float(last[1]["steps_per_second"])
    assert row["config"] == "skill2"
    for stage in ("stage1", "stage2"):  # without its stages' configs the folder is no run
        (run / stage / "config.json").unlink()
    bad = subprocess.run([sys.executable, str(ROOT / "experiments" / "cost.py"), str(run)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "not a run directory" in bad.stderr and "Traceback" not in bad.stderr


def test_skill_evals_read_one_evaluation_or_several_kept_under_names(tmp_path):
    """Notebook 03 reads every skill_eval JSON under results/; ROMAN's seven are one file."""
    from hiker_jax import analysis

    one = {"policy": "p1", "results": {"0.5": {"1": {"success": 0.75}, "_wall_s": 1.0}}}
    single, merged, bad = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    single.write_text(json.dumps(one))
    merged.write_text(json.dumps({"skill1": one, "skill2": dict(one, policy="p2")}))
    bad.write_text(json.dumps({"skill1": {"policy": "p"}}))
    assert analysis.load_skill_evals(str(single)) == {"": ({"policy": "p1"}, {"0.5 cm": {1: 0.75}})}
    both = analysis.load_skill_evals(str(merged))
    assert list(both) == ["skill1", "skill2"] and both["skill2"][0] == {"policy": "p2"}
    with pytest.raises(ValueError, match="c.json"):
        analysis.load_skill_evals(str(bad))


def test_staged_runs_continue_where_the_stage_before_ended(tmp_path):
    """plot_staged_runs: a fine-tune's env steps (counted from 0 again) are drawn after the
    last logged step of the stage before, in every row, with one colour per manipulation."""
    import csv

    from hiker_jax import plots

    def log(path, steps, success):
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["env_steps", "reward/2_pick_drop", "success/2_pick_drop"])
            for step, rate in zip(steps, success):
                w.writerow([step, "" if rate is None else 1000 * rate, "" if rate is None else rate])
        return str(path)

    # the last row of each stage logs no episode (empty cells): stages still join at env steps
    first = log(tmp_path / "a.csv", [100, 200, 300, 400], [0.1, 0.2, 0.3, None])
    second = log(tmp_path / "b.csv", [50, 100, 150], [None, 0.5, 0.6])
    fig = plots.plot_staged_runs({"skill model 2": [("stage 1", first), ("stage 2", second)]})
    assert len(fig.axes) == 2  # reward and success rows
    for ax in fig.axes:
        curves = [line for line in ax.get_lines() if line.get_linestyle() != ":"]
        assert [list(line.get_xdata()) for line in curves] == [[100, 200, 300], [500, 550]]
        assert len({line.get_color() for line in curves}) == 1
        assert [list(line.get_xdata()) for line in ax.get_lines() if line.get_linestyle() == ":"] == [[400, 400]]
    plots._pyplot().close(fig)
