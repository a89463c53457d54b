"""Data for the figures of hiker_jax.plots, read from run logs, evaluation JSON and checkpoints.

- Run logs (Fig. 4): `find_runs` finds run directories (config.json + metrics.csv) under
  folders, `pack_runs` writes many runs' curves into one small bundle (`*.runs.json.gz`,
  what results/ keeps of a sweep; from a script: `python -m hiker_jax.analysis pack ...`,
  and `... paths BUNDLE` lists its runs), `load_runs` reads both, `group_runs` groups them by skill
  model, method and seed from their config, `curve_summary` tabulates them.
- Evaluation (Fig. 6): `load_evaluation` reads evaluate.py's --json, `load_skill_evals`
  hiker_jax.skill_eval's.
- Hidden states (Fig. 5): `load_networks` loads a skill's actor (exported policy or run
  directory) and, from a run directory's full training checkpoint, both critics;
  `collect_skill_states` rolls the skill out (its mean, as the planner runs it) and keeps
  the states S it met, per manipulation; `first_hidden` applies a network's first hidden
  layer; `tsne` maps them to 2-D (scikit-learn).
- Skill episodes' ends: `skill_episode_ends` rolls a skill out and sorts its episodes by how
  they ended (success; objective met but undone before the hand was back; met, never back;
  never met).
- DyKAN internals: `dykan_layers`, `dyt_ranges`, `edge_functions`, `low_rank`.
"""
from __future__ import annotations

import dataclasses
import gzip
import json
import os
import re
import sys
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from hiker_jax import plots

ROLES = ("actor", "critic_e", "critic_i")
ROLE_LABELS = {"actor": "actor", "critic_e": "critic r_e", "critic_i": "critic r_i"}
KAN_LABELS = {"kan_frozen": "KAN (1)", "kan_qr": "KAN (2)", "kan_qr_pivot": "KAN (3)",
              "kan_qr_trainbase": "KAN (4)"}


# ------------------------------------------------------------------------------ run logs
@dataclasses.dataclass(frozen=True)
class RunLog:
    """One run directory's config.json (a dict) and metrics.csv columns (plots.read_metrics)."""

    path: str
    config: dict
    columns: dict

    @property
    def seed(self) -> int:
        return int(self.config.get("seed", 0))


def find_runs(roots: Sequence[str]) -> list[str]:
    """Every directory under `roots` (or a root itself) holding config.json and metrics.csv
    (or metrics.csv.gz), sorted."""
    found = set()
    for root in roots:
        for d, _, files in os.walk(root):
            if "config.json" in files and ("metrics.csv" in files or "metrics.csv.gz" in files):
                found.add(os.path.normpath(d))
    return sorted(found)


def load_run(path: str) -> RunLog:
    with open(os.path.join(path, "config.json")) as f:
        config = json.load(f)
    return RunLog(path=path, config=config, columns=plots.read_metrics(os.path.join(path, "metrics.csv")))


RUN_BUNDLE_SUFFIX = ".runs.json.gz"
# What a bundle keeps of metrics.csv: the curves of Fig. 4 (the windowed columns where a run
# has them, else the per-interval ones) against env steps.
PACKED_COLUMNS = ("env_steps",)


def read_bundle(path: str) -> tuple[str, list[dict]]:
    """A pack_runs file's note and its runs as stored, each with its whole config."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such run bundle")
    with gzip.open(path, "rt") as f:
        data = json.load(f)
    return data.get("note", ""), [dict(r, config={**data["common"], **r["config"]}) for r in data["runs"]]


def bundle_run_paths(path: str) -> list[str]:
    """The run directories (as packed, e.g. runs/fig4/skill2_mlp_seed0) a bundle holds."""
    return [r["path"] for r in read_bundle(path)[1]]


def end_eval(path: str) -> Optional[dict]:
    """A run directory's skill_eval.json (experiments/fig4.sh EVAL_EPISODES: the deterministic
    success of its last checkpoint) as {episodes, step, backend, success: {noise: {subtask:
    rate}}}; None without one."""
    file = os.path.join(path, "skill_eval.json")
    if not os.path.isfile(file):
        return None
    with open(file) as f:
        e = json.load(f)
    return dict(episodes=e["episodes"], step=e.get("step"), backend=e.get("backend"),
                success={n: {s: c["success"] for s, c in cells.items() if not s.startswith("_")}
                         for n, cells in e["results"].items()})


def rewindow_run(path: str, episode_cap: Optional[int] = None) -> int:
    """Recompute run `path`'s `*_window/` columns in its metrics.csv from the per-interval
    ones (episodes/, reward/, success/) with today's EpisodeWindow, which keeps a short last
    interval's predecessor (runs logged before 2026-12-25 read high at a short last interval:
    2,048 worlds, 157 iterations). A never-resumed run's other rows come out as logged; rows
    a resume logged again (after a crash) count once, the later one, and only it is kept. The file as logged is
    kept as metrics_logged.csv. episode_cap: the env's cap in decisions (default the lab's,
    LabTiming: 2,400 for a planner, 800 for a skill). Returns the rows changed."""
    import csv
    import types

    from envs.lab.config import LabTiming
    from hiker_jax.rl.loop import EpisodeWindow, logged_intervals

    file = os.path.join(path, "metrics.csv")
    if not os.path.isfile(file):
        raise ValueError(f"{path}: no metrics.csv to recompute (a metrics.csv.gz: gunzip it first)")
    rows = plots.metrics_rows(file)
    if not rows or "iteration" not in rows[0]:
        raise ValueError(f"{path}: metrics.csv has no iteration column to recompute from")
    config = load_run(path).config
    timing = LabTiming()
    window = EpisodeWindow(episode_cap or (timing.long_steps if config.get("mixing") else timing.skill_steps))
    names = [k[len("episodes/"):] for k in rows[0] if k.startswith("episodes/")]
    subtasks = types.SimpleNamespace(subtasks=[int(n.split("_")[0]) for n in names])
    changed, kept_rows = 0, []
    for row, interval in logged_intervals(rows, names, config["unroll_length"], config["log_every_iterations"]):
        window.add(*interval)
        new = {k: v for k, v in window.scalars(subtasks).items() if k in row}
        logged = {k: float(row[k]) if row[k] not in ("", None) else np.nan for k in new}
        changed += any(not np.isclose(logged[k], v, rtol=1e-5, equal_nan=True) for k, v in new.items())
        row.update({k: "" if np.isnan(v) else repr(v) for k, v in new.items()})
        kept_rows.append(row)
    rows = kept_rows
    if not os.path.exists(kept := os.path.join(path, "metrics_logged.csv")):
        os.replace(file, kept)
    with open(file, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return changed


def pack_runs(paths: Sequence[str], out: str, note: str = "", merge: Sequence[str] = ()) -> dict:
    """Write run directories' config.json and curves (PACKED_COLUMNS and the reward /
    success columns plots.metric_prefix picks, 3 significant digits, NaN as null) into one
    gzipped JSON file `out` (named *.runs.json.gz so that `load_runs` finds it): the config
    entries all runs share once ("common"), each run's own ones beside its columns and the
    last lines of its train.log (its wall time; "done:" lines without their metrics) and its
    end_eval where there are (28 runs of 469 iterations, logged every 10: 22 KB). `merge`:
    earlier bundles whose runs join these (a sweep finished over several sessions; their
    notes, the commands, are kept after `note`, one a line), a run directory in `paths`
    replacing the bundled run of the same path. Runs are kept sorted by path. Returns the
    bundle. Raises ValueError for a path that is not a run directory, FileNotFoundError for a
    missing bundle."""
    if not out.endswith(RUN_BUNDLE_SUFFIX):
        raise ValueError(f"{out}: a run bundle's name ends with {RUN_BUNDLE_SUFFIX}")
    runs = []
    for path in paths:
        if not (os.path.isfile(os.path.join(path, "config.json")) and plots.has_metrics(path)):
            raise ValueError(f"{path}: not a run directory (config.json and metrics.csv)")
        run = load_run(path)
        curves = tuple(plots.metric_prefix(run.columns, m) for m in ("reward", "success"))
        keep = [k for k in run.columns if k in PACKED_COLUMNS or k.startswith(curves)]
        columns = {k: [None if not np.isfinite(v) else int(v) if k == "env_steps" else float(f"{v:.3g}")
                       for v in run.columns[k]] for k in keep}
        entry = dict(path=os.path.normpath(path), config=run.config, columns=columns)
        log = os.path.join(path, "train.log")
        if os.path.isfile(log):
            with open(log) as f:
                entry["log_tail"] = [line.strip() for line in f if line.strip()][-3:]
        if (evaluation := end_eval(path)) is not None:
            entry["end_eval"] = evaluation
        runs.append(entry)
    fresh, notes = {r["path"] for r in runs}, [note] if note else []
    for bundle in merge:
        old_note, old_runs = read_bundle(bundle)
        runs.extend(r for r in old_runs if r["path"] not in fresh)
        notes += [n for n in old_note.split("\n") if n and n not in notes]
    runs.sort(key=lambda r: r["path"])
    for r in (r for r in runs if "log_tail" in r):  # a "done:" line's metrics: the columns' last row
        r["log_tail"] = [re.sub(r"^(done: .*\(env steps \d+\)) \{.*\}$", r"\1", line) for line in r["log_tail"]]
    shared = {k: v for k, v in runs[0]["config"].items() if all(r["config"].get(k, ()) == v for r in runs)} if runs else {}
    for r in runs:
        r["config"] = {k: v for k, v in r["config"].items() if k not in shared}
    bundle = dict(note="\n".join(notes), common=shared, runs=runs)
    text = json.dumps(bundle, separators=(",", ":"))
    with open(out, "wb") as f, gzip.GzipFile(fileobj=f, mode="wb", mtime=0) as z:  # mtime 0: same bytes each time
        z.write(text.encode())
    return bundle


def load_bundle(path: str) -> list[RunLog]:
    """The runs of a pack_runs file, each RunLog's path "BUNDLE:RUN_PATH" and its config
    the shared entries with its own."""
    return [RunLog(path=f"{path}:{r['path']}", config=r["config"],
                   columns={k: np.array([np.nan if v is None else v for v in col], float)
                            for k, col in r["columns"].items()})
            for r in read_bundle(path)[1]]


def load_runs(roots: Sequence[str]) -> list[RunLog]:
    """Every run under `roots`: run directories (find_runs) and the runs of every
    *.runs.json.gz bundle (pack_runs), sorted by path."""
    runs = [load_run(d) for d in find_runs(roots)]
    for root in roots:
        bundles = [root] if root.endswith(RUN_BUNDLE_SUFFIX) else [
            os.path.join(d, f) for d, _, files in os.walk(root) for f in files if f.endswith(RUN_BUNDLE_SUFFIX)]
        for b in sorted(bundles):
            runs.extend(load_bundle(b))
    return sorted(runs, key=lambda r: r.path)


def curve_summary(groups: Mapping[str, Mapping[str, Sequence[RunLog]]], metric: str = "success",
                  key: str = "mean", last: int = 5, area_from_decision: int = 0) -> list[dict]:
    """Per (model, method): the mean over its last `last` logged points of `metric`'s `key`
    curve (windowed where logged) for each seed, and their mean, min and max over seeds, and
    the mean over the whole curve (the area under it per env step, which counts how early a
    method learns). area_from_decision > 0: the area leaves out the points before every
    world has played that many decisions (num_envs x it env steps; the episode cap is where
    the logger's windowed columns start, hiker_jax.rl.loop.EpisodeWindow). One dict per
    (model, method), in the groups' order."""
    rows = []
    for model, methods in groups.items():
        for method, runs in methods.items():
            finals, areas, steps = [], [], []
            for run in runs:
                x, y = plots.series(run.columns, plots.metric_prefix(run.columns, metric) + key)
                if not len(x):
                    continue
                finals.append(float(np.mean(y[-last:])))
                areas.append(float(np.mean(y[x >= area_from_decision * run.config.get("num_envs", 0)])))
                steps.append(float(x[-1]))
            if finals:
                rows.append(dict(model=model, method=method, seeds=[r.seed for r in runs], env_steps=min(steps),
                                 final=float(np.mean(finals)), final_min=min(finals), final_max=max(finals),
                                 area=float(np.mean(areas)), area_min=min(areas), area_max=max(areas)))
    return rows


def method_label(config: Mapping) -> str:
    """The method of Fig. 4's legend, from a run's networks (not its name, so that
    "skill1" and "skill1_dykan_0.1" are the same method). Hidden widths other than the
    paper's for that network (16 for DyKAN and the KANs, 256 for the MLPs) are named:
    "DyKAN λ=0.1, hidden 64x3"."""
    label = _network_label(config)
    hidden = tuple(config.get("hidden") or ())
    if hidden and not config.get("mixing"):
        from hiker_jax import configs

        mlp_actor = config.get("actor_network", "") in ("mlp", "mlp_dyt")
        if hidden != (configs.ROMAN_HIDDEN if mlp_actor else configs.HIKER_HIDDEN):
            same = len(set(hidden)) == 1
            label += f", hidden {hidden[0]}x{len(hidden)}" if same else f", hidden {'-'.join(map(str, hidden))}"
    return label


def _network_label(config: Mapping) -> str:
    if config.get("mixing"):
        return f"planner ({config['mixing']})"
    actor, critic = config.get("actor_network", ""), config.get("critic_network", "")
    if actor == "dykan":
        return f"DyKAN λ={config.get('grid_step')}"
    if actor == "dykan_no_dyt":
        return "DyKAN w/o DyT"
    if actor in KAN_LABELS:
        return KAN_LABELS[actor]
    if critic == "multi_critic":
        return "multi-critic MLP"
    return {"mlp": "MLP", "mlp_dyt": "MLP + DyT"}.get(actor, actor or config.get("name", "?"))


def chain_label(config: Mapping) -> str:
    """Which model a run trains: "skill model 1" / "skill model 2" (HIKER's chains), a
    planner, or the run's manipulations."""
    from hiker_jax import configs

    subtasks = tuple(config.get("subtasks", ()))
    if config.get("mixing"):
        return "planner"
    for k, (name, chain) in enumerate(configs.CHAINS.items(), start=1):
        if subtasks == tuple(chain):
            return f"skill model {k}"
    return "manipulations " + ",".join(map(str, subtasks))


def split_finetunes(runs: Sequence[RunLog]) -> tuple[list[RunLog], list[RunLog]]:
    """(runs trained from scratch, fine-tunes): a fine-tune (config init_from) continues
    another run's policy, so it is not a seed of its method's curve in Fig. 4."""
    finetunes = [r for r in runs if r.config.get("init_from")]
    return [r for r in runs if not r.config.get("init_from")], finetunes


def setting_label(config: Mapping) -> str:
    """What must agree for runs to be seeds of one curve besides their method: the backend,
    the number of worlds, the env-step budget (a schedule such as BC's decay or the
    learning rate's is laid over it) and whether the recipe holds the normaliser (the
    shipped recipe) or not (the default one). "mjx, 2048 worlds, 3.2 M env steps",
    "mujoco, 128 worlds, 0.6 M env steps, held normaliser"."""
    label = f"{config.get('backend', '?')}, {config.get('num_envs', '?')} worlds"
    if config.get("total_env_steps"):
        label += f", {config['total_env_steps'] / 1e6:.3g} M env steps"
    return label + (", held normaliser" if config.get("freeze_obs_stats") else "")


# The paper's order of Fig. 4's methods (method_label's names).
FIG4_METHODS = ("DyKAN λ=0.2", "DyKAN λ=0.1", "DyKAN λ=0.05", "DyKAN w/o DyT", "KAN (1)", "KAN (2)",
                "KAN (3)", "KAN (4)", "MLP", "multi-critic MLP", "MLP + DyT")


def group_runs(runs: Sequence[RunLog]) -> dict[str, dict[str, list[RunLog]]]:
    """{model: {method (method_label): [runs, by seed]}}, models in order of first
    appearance, methods in the paper's Fig. 4 order (FIG4_METHODS; others after, in order of
    first appearance); a model is chain_label and setting_label ("skill model 2 · mujoco,
    128 worlds, 0.6 M env steps, held normaliser"), so that runs of other worlds, budgets or
    recipes are not taken for seeds of one curve. Two runs of one method with the same seed
    are both kept."""
    groups: dict[str, dict[str, list[RunLog]]] = {}
    for run in runs:
        model = f"{chain_label(run.config)} · {setting_label(run.config)}"
        groups.setdefault(model, {}).setdefault(method_label(run.config), []).append(run)
    rank = {m: i for i, m in enumerate(FIG4_METHODS)}
    for model, methods in groups.items():
        for seeds in methods.values():
            seeds.sort(key=lambda r: (r.seed, r.path))
        order = sorted(enumerate(methods), key=lambda im: (rank.get(im[1], len(rank)), im[0]))
        groups[model] = {m: methods[m] for _, m in order}
    return groups


def describe_groups(groups: Mapping[str, Mapping[str, Sequence[RunLog]]]) -> str:
    """One line per (model, method): its seeds and run directories (a sweep's RUN_seed0,
    RUN_seed1 as RUN_seed{0,1})."""
    lines = []
    for model, methods in groups.items():
        for method, runs in methods.items():
            seeds = ", ".join(str(r.seed) for r in runs)
            paths = [os.path.basename(r.path) if RUN_BUNDLE_SUFFIX in r.path else r.path for r in runs]
            named = [re.fullmatch(r"(.*_seed)(\d+)", p) for p in paths]
            if len(paths) > 1 and all(named) and len({m[1] for m in named}) == 1:  # fig4.sh's names: said once
                paths = [f"{named[0][1]}{{{','.join(m[2] for m in named)}}}"]
            lines.append(f"{model}: {method}: {len(runs)} run(s), seed(s) {seeds}: {', '.join(paths)}")
    return "\n".join(lines)


def curve_groups(groups: Mapping[str, Mapping[str, Sequence[RunLog]]]) -> dict:
    """groups with each run replaced by its columns: what plots.plot_training_curves takes."""
    return {model: {m: [r.columns for r in runs] for m, runs in methods.items()} for model, methods in groups.items()}


# ------------------------------------------------------------------------------ evaluations
def load_evaluation(path: str):
    """evaluate.py's --json (or that file gzipped, PATH ending .gz: results/ keeps some so):
    (meta without the cells, [evaluation.CellResult])."""
    from hiker_jax.evaluation import CellResult

    with (gzip.open(path, "rt") if path.endswith(".gz") else open(path)) as f:
        data = json.load(f)
    fields = {f.name for f in dataclasses.fields(CellResult)}
    cells = [CellResult(**{k: v for k, v in c.items() if k in fields}) for c in data["cells"]]
    return {k: v for k, v in data.items() if k != "cells"}, cells


MERGE_SAME = ("episodes", "seed", "backend", "robot", "seeds")  # every part of one table agrees on these


def merge_evaluations(paths: Sequence[str]) -> tuple[dict, list]:
    """Several evaluate.py --json files that are parts of one table (its cells run apart, as
    the episodes of a cell depend only on (seed, case, noise)) -> (meta, [CellResult]) of the
    whole: the cells in (method, noise, case) order, meta's methods / noises / cases their
    union, and each part's command, wall time and device kept in meta["parts"] (a merged
    file's parts are taken over; meta["not_run"]: the cells a part's deadline left out that
    no other part played; meta["complete"]: none such and no cell with unfinished episodes).
    Raises ValueError, naming the file, for parts that disagree on MERGE_SAME or on a
    method's checkpoint, or that hold the same cell twice."""
    if not paths:
        raise ValueError("merge_evaluations needs one or more evaluate.py --json files")
    meta, cells, seen, parts, not_run = {}, [], {}, [], []
    for path in paths:
        try:
            part, part_cells = load_evaluation(path)
        except (ValueError, KeyError, TypeError, AttributeError, EOFError, gzip.BadGzipFile) as e:  # not its JSON
            detail = f"no {e} entry" if isinstance(e, KeyError) else str(e)
            raise ValueError(f"{path}: not an evaluate.py --json file ({detail})") from e
        not_run.extend(part.get("not_run") or [])
        for key in MERGE_SAME:
            if key in meta and part.get(key) != meta[key]:
                raise ValueError(f"{path}: {key} {part.get(key)!r} differs from the other parts' {meta[key]!r}")
            meta.setdefault(key, part.get(key))
        checkpoints = meta.setdefault("checkpoints", {})
        for m, ckpt in part.get("checkpoints", {}).items():
            if checkpoints.setdefault(m, ckpt) != ckpt:
                raise ValueError(f"{path}: method {m}'s checkpoint {ckpt} differs from the other parts' {checkpoints[m]}")
        parts.extend(part.get("parts") or [dict(file=os.path.basename(path), command=part.get("command"),
                                                 wall_s=part.get("wall_s"), device=part.get("device"),
                                                 deadline_s=part.get("deadline_s"), worlds=part.get("worlds"),
                                                 tail_worlds=part.get("tail_worlds"))])
        for c in part_cells:
            key = (c.method, c.noise_cm, c.case)
            if key in seen:
                raise ValueError(f"{path}: cell {key} (method, noise, case) is also in {seen[key]}")
            seen[key] = path
            cells.append(c)
    methods = list(dict.fromkeys(c.method for c in cells))
    cells.sort(key=lambda c: (methods.index(c.method), c.noise_cm, c.case))
    head = dict(methods=methods, noises=sorted({c.noise_cm for c in cells}), cases=sorted({c.case for c in cells}))
    device = ", ".join(dict.fromkeys(str(p["device"]) for p in parts))
    # a cell one part's deadline left out may have been played by another (a later call)
    not_run = [x for x in not_run if (x["method"], x["noise_cm"], x["case"]) not in seen]
    complete = not not_run and not any(c.unfinished for c in cells)
    return dict(head, **meta, device=device, wall_s=sum(p["wall_s"] or 0.0 for p in parts), parts=parts,
                complete=complete, not_run=not_run), cells


def failures_by_position(cells, method: Optional[str] = None) -> dict[int, dict[str, tuple[int, int]]]:
    """How often each manipulation fails when it starts its case (a placed scene) and when
    it follows other manipulations (the scene they left), from the cells' stopped_at:
    {manipulation: {"first": (failed, reached), "after": (failed, reached)}}, summed over
    the cells (of `method` if given). Case c plays manipulations 8-c..7; an episode reaches
    m unless it stopped before m."""
    out = {m: {"first": (0, 0), "after": (0, 0)} for m in range(1, 8)}
    for c in cells:
        if method is not None and c.method != method:
            continue
        stopped = {int(k): v for k, v in (c.stopped_at or {}).items()}
        first, reached = 8 - c.case, c.episodes
        for m in range(first, 8):
            where = "first" if m == first else "after"
            failed, seen = out[m][where]
            out[m][where] = (failed + stopped.get(m, 0), seen + reached)
            reached -= stopped.get(m, 0)
    return out


def start_shift(placed: np.ndarray, played: np.ndarray, names: Sequence[str], top: int = 8) -> list[dict]:
    """How far the first states of played-start episodes lie from those of placed-start
    ones, in the units the policy sees (both (N, D), already normalised by the policy's
    own statistics): per entry of S, the mean of each set, the placed set's spread, and
    shift = played mean - placed mean. The `top` entries of largest |shift|, largest first:
    [{"name", "placed_mean", "placed_std", "played_mean", "played_std", "shift"}]."""
    placed, played = np.asarray(placed, np.float64), np.asarray(played, np.float64)
    if placed.ndim != 2 or played.ndim != 2 or placed.shape[1] != played.shape[1] or placed.shape[1] != len(names):
        raise ValueError(f"start_shift needs two (N, D) arrays and D names, got {placed.shape}, "
                         f"{played.shape} and {len(names)} names")
    shift = played.mean(0) - placed.mean(0)
    order = np.argsort(-np.abs(shift), kind="stable")[:top]
    return [dict(name=names[j], placed_mean=float(placed[:, j].mean()), placed_std=float(placed[:, j].std()),
                 played_mean=float(played[:, j].mean()), played_std=float(played[:, j].std()),
                 shift=float(shift[j])) for j in order]


def first_states(policy, subtask: int, episodes: int, start_bank=None, noise_cm: float = 0.5,
                 backend: str = "mujoco", seed: int = 0) -> np.ndarray:
    """The state S at the start of `episodes` skill episodes of `subtask`, normalised as
    `policy` normalises its input: (episodes, D). start_bank: every episode starts from
    one of its played scenes (None: placed starts, envs/lab/starts.py)."""
    import jax

    from envs.lab import LabEnv
    from hiker_jax.rl import normalize

    played = dict(start_bank=start_bank, played_start_fraction=1.0) if start_bank is not None else {}
    env = LabEnv(subtasks=(int(subtask),), noise_cm=noise_cm, backend=backend, **played)
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(seed), episodes))
    return np.asarray(normalize.normalize(policy.obs_stats, state.obs, policy.config.normalize_observations))


ENDINGS = ("success", "met, undone before back", "met, never back", "never met")


def skill_episode_ends(policy, subtask: int, episodes: int, noise_cm: float = 0.5, seed: int = 0,
                       backend: str = "mujoco", apart_starts: bool = False) -> dict:
    """Deterministic skill episodes of one manipulation (the policy's mean), sorted by how
    they ended. A skill episode succeeds when its objective holds while the hand is within
    the return radius of its start; this tells a failure that met the objective and lost it
    before the hand was back ("undone": e.g. a rack set on its pad and dragged off it) from
    one that met it and never got back, and from one that never met it.
    Returns {"counts": {ending: n} over ENDINGS, "ending": (episodes,) str,
    "object_to_goal_end_m": (episodes,) true object-to-goal distance at the episode's end
    (manipulations with an object: 2, 4, 5, 6; NaN otherwise), "length": (episodes,)}."""
    import jax
    import jax.numpy as jnp

    from envs.lab import LabEnv, tasks

    env = LabEnv(subtasks=(int(subtask),), noise_cm=noise_cm, backend=backend,
                 apart_start_fraction=1.0 if apart_starts else 0.0)
    th, scene = env.thresholds, env.scene
    keys = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(seed), int(noise_cm * 100)), episodes)

    def truth(state):
        f = tasks.facts(scene, th, state.pipeline_state.physics.view)
        met = tasks.objectives(tasks.predicates(scene, th, f), state.pipeline_state.episode.activated)[subtask - 1]
        home = jnp.linalg.norm(f.grip - state.pipeline_state.episode.start) <= th.return_radius
        obj, goal, _ = tasks.object_and_goal(scene, f, jnp.int32(subtask))
        return met, home, jnp.linalg.norm(goal - obj)

    def run(key):
        state = env.reset(key)

        def body(carry, _):
            state, done, met_once, back_after, success, length, gap = carry
            nxt = env.step(state, jnp.clip(policy.mean(state.obs), -1.0, 1.0))
            met, home, d = truth(nxt)
            live = ~done
            met_once_n = met_once | (live & met)
            back_after = back_after | (live & met_once_n & home)
            success = success | (live & (nxt.metrics["success"] > 0))
            gap = jnp.where(live, d, gap)
            length = length + live.astype(jnp.int32)
            state = jax.tree.map(lambda a, b: jnp.where(done, a, b), state, nxt)
            return (state, done | (nxt.done > 0), met_once_n, back_after, success, length, gap), None

        f = jnp.bool_(False)
        carry = (state, f, f, f, f, jnp.int32(0), jnp.float32(0.0))
        (_, _, met_once, back_after, success, length, gap), _ = jax.lax.scan(body, carry, None, env.max_steps)
        code = jnp.where(success, 0, jnp.where(met_once & back_after, 1, jnp.where(met_once, 2, 3)))
        return code, gap, length

    code, gap, length = jax.device_get(jax.jit(jax.vmap(run))(keys))
    ending = np.asarray(ENDINGS)[code]
    gap = np.where(np.isin(int(subtask), (2, 4, 5, 6)), gap, np.nan).astype(np.float32)
    return dict(counts={e: int(np.sum(ending == e)) for e in ENDINGS}, ending=ending,
                object_to_goal_end_m=gap, length=np.asarray(length))


def _skill_eval(data: dict) -> tuple[dict, dict[str, dict[int, float]]]:
    results = {f"{noise} cm": {int(k): v["success"] for k, v in cells.items() if not k.startswith("_")}
               for noise, cells in data["results"].items()}
    return {k: v for k, v in data.items() if k != "results"}, results


def load_skill_evals(path: str) -> dict[str, tuple[dict, dict[str, dict[int, float]]]]:
    """hiker_jax.skill_eval's --json, or several of them kept in one file under names (as
    results/ keeps ROMAN's seven): {name: (meta, {"<noise> cm": {manipulation: success}})},
    the name "" for a single evaluation."""
    with open(path) as f:
        data = json.load(f)
    if "results" in data:
        return {"": _skill_eval(data)}
    if data and all(isinstance(v, dict) and "results" in v for v in data.values()):
        return {name: _skill_eval(v) for name, v in data.items()}
    raise ValueError(f"{path}: neither a skill_eval --json (no 'results') nor a map of names to them")


# ------------------------------------------------------------------------------ networks
@dataclasses.dataclass(frozen=True, eq=False)
class NetworkSet:
    """A skill's trained networks. policy: its hiker_jax.policy_io.Policy (actor, obs
    normaliser, config); networks: {role: (registry Network, flax variables)}, the actor
    always, the critics only from a run directory's training checkpoint."""

    policy: Any
    networks: dict

    @property
    def config(self):
        return self.policy.config

    def normalize(self, obs):
        """S as the networks saw it in training (the run's observation normaliser)."""
        from hiker_jax.rl import normalize

        return normalize.normalize(self.policy.obs_stats, obs, self.policy.config.normalize_observations)


def _latest_train_state(path: str) -> Optional[str]:
    root = os.path.join(path, "checkpoints")
    steps = sorted(int(d) for d in os.listdir(root) if d.isdigit()) if os.path.isdir(root) else []
    if not steps:
        return None
    directory = os.path.join(root, str(steps[-1]))
    item = os.path.join(directory, "default")  # CheckpointManager's single item
    return item if os.path.isdir(item) else directory


def load_networks(path: str) -> NetworkSet:
    """The actor of an exported policy or run directory (policy_io.load_policy) and, when
    `path` is a run directory with a training checkpoint (RUN/checkpoints/<iteration>/),
    the extrinsic and intrinsic critics of the same iteration."""
    import orbax.checkpoint as ocp

    from hiker_jax import policy_io

    policy = policy_io.load_policy(path)
    networks = {"actor": (policy.agent.actor, {"params": policy.actor_params, **policy.actor_state})}
    if not policy_io.is_exported(path):
        state_dir = _latest_train_state(path)
        if state_dir is not None:
            with ocp.StandardCheckpointer() as ckptr:
                raw = ckptr.restore(os.path.abspath(state_dir))
            for role in ("critic_e", "critic_i"):
                if role in raw.get("params", {}):
                    networks[role] = (policy.agent.network(role),
                                      {"params": raw["params"][role], **raw["net_state"][role]})
    return NetworkSet(policy=policy, networks=networks)


def first_hidden(network, variables, x):
    """The first hidden layer's output of a registry network for inputs x (N, D): a
    DyKAN / KAN layer's output (layer_0), or an MLP's first dense layer after its activation."""
    from hiker_jax.nn import mlp

    module = network.module
    name = "dense_0" if isinstance(module, (mlp.MLP, mlp.MultiHeadCritic)) else "layer_0"
    _, state = module.apply(variables, x, capture_intermediates=lambda m, method: m.name == name and method == "__call__",
                            mutable=["intermediates"])
    h = state["intermediates"][name]["__call__"][0]
    if name == "dense_0":
        h = mlp.ACTIVATIONS[module.activation](h)
    return h


def collect_skill_states(policy, samples: int, worlds: int, noise_cm: float = 0.5, backend: str = "mujoco",
                         seed: int = 0, steps: Optional[int] = None, max_rounds: int = 20):
    """States S met while `policy` (its mean, clipped, as the planner runs it) plays skill
    episodes of each of its manipulations: `worlds` episodes per manipulation and round,
    each up to `steps` decisions (default the episode cap), rounds until every
    manipulation has `samples` states (or max_rounds), then `samples` drawn uniformly
    without replacement. Returns (obs (N, D) float32, manipulation (N,) int32)."""
    import jax
    import jax.numpy as jnp

    from envs.lab import LabEnv
    from envs.lab.experts_rollout import make_rollout, mixed_reset
    from hiker_jax.skill_eval import MeanActor

    subtasks = tuple(policy.config.subtasks)
    envs = [LabEnv(subtasks=(s,), noise_cm=noise_cm, backend=backend) for s in subtasks]
    n = worlds * len(envs)
    which = jnp.arange(n, dtype=jnp.int32) % len(envs)
    reset = mixed_reset(envs)
    run = make_rollout(envs[0], MeanActor(policy), steps=steps, record=True, reset=lambda k: reset(k, which))
    kept = {s: [] for s in subtasks}
    key = jax.random.PRNGKey(seed)
    for _ in range(max_rounds):
        key, sub = jax.random.split(key)
        out = jax.device_get(run(jax.random.split(sub, n)))
        valid, obs, label = out["valid"], out["obs"], out["pointer"]
        for s in subtasks:
            kept[s].append(obs[valid & (label == s)])
        if all(sum(len(o) for o in kept[s]) >= samples for s in subtasks):
            break
    rng = np.random.default_rng(seed)
    xs, ys = [], []
    for s in subtasks:
        o = np.concatenate(kept[s])
        o = o[np.sort(rng.choice(len(o), size=min(samples, len(o)), replace=False))]
        xs.append(o.astype(np.float32))
        ys.append(np.full(len(o), s, np.int32))
    return np.concatenate(xs), np.concatenate(ys)


def tsne(h: np.ndarray, seed: int = 0, perplexity: float = 30.0, threads: Optional[int] = None) -> np.ndarray:
    """2-D t-SNE of the rows of h (scikit-learn, PCA initialisation); the perplexity is
    lowered for few points (it must stay below their number).

    threads: OpenMP threads of scikit-learn's Barnes-Hut gradient, default all cores but
    one. With every core busy (XLA's threads in the same process, other processes) its
    spinning threads slow it down by an order of magnitude or more (measured on a 2-core
    machine: 0.6 s with one thread, 30 s with two, for 240 points)."""
    from sklearn.manifold import TSNE
    from threadpoolctl import threadpool_limits

    h = np.asarray(h, np.float64)
    perplexity = min(perplexity, max(2.0, (len(h) - 1) / 3.0))
    threads = max(1, (os.cpu_count() or 2) - 1) if threads is None else threads
    with threadpool_limits(limits=threads, user_api="openmp"):
        return TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed).fit_transform(h)


# ------------------------------------------------------------------------------ DyKAN
def dykan_layers(variables) -> list[tuple[str, dict, dict]]:
    """[(name, params, grid)] of a DyKAN network's layers, in order (layer_0 .. layer_L)."""
    params, grid = variables["params"], variables["grid"]
    names = sorted((k for k in grid if k.startswith("layer_")), key=lambda k: int(k.split("_")[1]))
    return [(k, params[k], grid[k]) for k in names]


def dyt_ranges(layer_params) -> tuple[np.ndarray, np.ndarray]:
    """Per input channel, the range of the layer's DyT output: (-|gamma| + beta, |gamma| + beta)."""
    gamma, beta = np.asarray(layer_params["dyt"]["gamma"]), np.asarray(layer_params["dyt"]["beta"])
    return -np.abs(gamma) + beta, np.abs(gamma) + beta


def window(layer_grid) -> tuple[float, float]:
    """The input range of a layer's active grid window."""
    from hiker_jax.nn.dykan import window_range

    lo, hi = window_range(layer_grid)
    return float(lo), float(hi)


def _coefficients(layer_params, layer_grid):
    b = np.asarray(layer_params["B"])
    columns = np.arange(b.shape[-1])
    active = (columns >= int(layer_grid["lo"])) & (columns < int(layer_grid["hi"]))
    return np.asarray(layer_params["A"]), b * active


def _basis(layer_grid, y, num_basis):
    from hiker_jax.nn.bspline import bspline_basis

    lo, hi = window(layer_grid)
    return np.asarray(bspline_basis(np.clip(y, lo, hi), layer_grid["grid_start"], layer_grid["grid_step"],
                                    num_basis, int(layer_grid["order"])))


def edge_functions(layer_params, layer_grid, y: np.ndarray, base_activation: str = "silu"):
    """Every edge (q, p) of one DyKAN layer as functions of its input y = DyT(x) (X,):
    (spline (q, p, X), base (q, p, X)) with spline = sum_j C[q, p, j] B_j(y) (inputs
    clamped to the active window, as the layer does) and base = W[q, p] b(y)."""
    a_tensor, b_active = _coefficients(layer_params, layer_grid)
    basis = _basis(layer_grid, y, b_active.shape[-1])  # (X, J)
    spline = np.einsum("qpr,rj,xj->qpx", a_tensor, b_active, basis)
    act = (lambda v: v / (1.0 + np.exp(-v))) if base_activation == "silu" else (lambda v: v)
    base = np.asarray(layer_params["base_kernel"])[:, :, None] * act(np.asarray(y))[None, None, :]
    return spline, base


def low_rank(layer_params, layer_grid, y: np.ndarray):
    """The low-rank factors of one layer: (components (r, X) = sum_j B[r, j] B_j(y),
    A (q, p, r), singular values of C reshaped (q p, J))."""
    a_tensor, b_active = _coefficients(layer_params, layer_grid)
    components = b_active @ _basis(layer_grid, y, b_active.shape[-1]).T
    c = np.einsum("qpr,rj->qpj", a_tensor, b_active).reshape(-1, b_active.shape[-1])
    return components, a_tensor, np.linalg.svd(c, compute_uv=False)


def obs_names(layout: Mapping[str, slice], size: int) -> list[str]:
    """A name per entry of S from its layout: "vial.d", "vial.ux", ..., "grip_vel.0"."""
    names = [str(i) for i in range(size)]
    for name, sl in layout.items():
        idx = range(size)[sl]
        parts = ("d", "ux", "uy", "uz") if len(idx) == 4 else tuple(str(i) for i in range(len(idx)))
        for i, part in zip(idx, parts):
            names[i] = f"{name}.{part}" if len(idx) > 1 else name
    return names


def spherical_to_relative(obs: np.ndarray, sl: slice) -> np.ndarray:
    """A target's position relative to the gripper (..., 3) from its (distance, unit
    direction) entries of S."""
    m = np.asarray(obs)[..., sl]
    return m[..., :1] * m[..., 1:4]


def main(argv: Optional[Sequence[str]] = None) -> None:
    """For scripts (experiments/fig4.sh): `paths BUNDLE` prints the run paths a bundle holds on
    one line; `pack OUT NOTE MERGE [RUN...]` is pack_runs (MERGE: bundles, space-separated)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["paths"] and len(args) == 2:
        print(" ".join(bundle_run_paths(args[1])))
    elif args[:1] == ["pack"] and len(args) >= 4:
        pack_runs(args[4:], args[1], note=args[2], merge=args[3].split())
    else:
        raise SystemExit("usage: python -m hiker_jax.analysis paths BUNDLE | pack OUT NOTE MERGE [RUN...]")


if __name__ == "__main__":
    main()
