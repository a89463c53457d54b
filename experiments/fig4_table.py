"""Fig. 4's table (RESULTS.md) from run bundles or run directories, as Markdown.

    python experiments/fig4_table.py results/cpu-2026-12-18/fig4_skill2.runs.json.gz
    python experiments/fig4_table.py --missing results/gpu-2026-12-25/fig4_gpu.runs.json.gz

One table per setting (skill model, backend, worlds, env-step budget, normaliser:
analysis.setting_label):
per method the seeds, the windowed success at the end (each seed's mean over its last 5
logged points, then mean [min, max] over seeds), over the whole run (the curve's mean), per
manipulation at the end, the windowed return at the end, the wall seconds per run (from
train.log's last line, where kept) and, where a run has one (fig4.sh EVAL_EPISODES), the
deterministic success of its last checkpoint at 0.5 cm per manipulation (mean over seeds).
"""
from __future__ import annotations

import argparse
import os
import re
from typing import Sequence

import numpy as np

from hiker_jax import analysis, configs, plots


def _end(run: analysis.RunLog, key: str, last: int = 5) -> float:
    _, y = plots.series(run.columns, key)
    return float(np.mean(y[-last:])) if len(y) else float("nan")


def table(runs: Sequence[analysis.RunLog], walls: dict[str, float], area_from_decision: int = 0,
          evals: dict[str, dict] | None = None) -> str:
    """Markdown tables of `runs` grouped by setting and method; `walls` maps run path to wall s,
    `evals` to its analysis.end_eval; area_from_decision: analysis.curve_summary's ("over the
    run" from there)."""
    lines, evals = [], evals or {}
    groups = analysis.group_runs(runs)
    summary = {(r["model"], r["method"]): r for r in analysis.curve_summary(groups, area_from_decision=area_from_decision)}
    for model, methods in groups.items():
        first = next(iter(methods.values()))[0]
        subtasks = sorted(k.split("/", 1)[1] for k in first.columns
                          if k.startswith("success_window/") and k != "success_window/mean")
        if not any(m == model for m, _ in summary):  # no episode ended inside the window yet
            lines += [f"**{model}**: no windowed success logged (runs too short)", ""]
            continue
        steps = min(r["env_steps"] for (m, _), r in summary.items() if m == model)
        budget = first.config.get("total_env_steps") or steps
        short = f" (the shortest run stopped at {steps / 1e6:.2f} M)" if steps < 0.99 * budget else ""
        names = " / ".join(s.split("_", 1)[1].replace("_", " ") for s in subtasks)
        evaluated = [evals[r.path] for g in methods.values() for r in g if r.path in evals]
        episodes = "/".join(sorted({str(e["episodes"]) for e in evaluated}))
        lines += [f"**{model}**{short}", "",
                  f"| method | seeds | success at the end, % | over the run, % | {names} at the end, % "
                  "| return at the end | wall s per run |" + (f" deterministic at 0.5 cm, % of {episodes} |"
                                                                 if evaluated else ""),
                  "|---|---|---:|---:|---:|---:|---:|" + ("---:|" if evaluated else "")]
        for method, group in methods.items():  # the paper's order (analysis.group_runs)
            row = summary.get((model, method))
            if row is None:
                continue
            per_task = " / ".join(f"{100 * np.mean([_end(r, f'success_window/{s}') for r in group]):.0f}"
                                  for s in subtasks)
            ret = int(round(np.mean([_end(r, "reward_window/mean") for r in group])))  # int: no "-0"
            wall = [walls[r.path] for r in group if r.path in walls]
            wall_text = f"{min(wall):.0f}-{max(wall):.0f}" if wall else "-"
            lines.append(
                f"| {method} | {', '.join(map(str, sorted(row['seeds'])))} "
                f"| **{100 * row['final']:.0f}** [{100 * row['final_min']:.0f}, {100 * row['final_max']:.0f}] "
                f"| {100 * row['area']:.0f} [{100 * row['area_min']:.0f}, {100 * row['area_max']:.0f}] "
                f"| {per_task} | {ret} | {wall_text} |" + (f" {_deterministic(group, evals)} |" if evaluated else ""))
        lines.append("")
    return "\n".join(lines)


def _deterministic(group: Sequence[analysis.RunLog], evals: dict[str, dict]) -> str:
    """Per manipulation the mean over the group's evaluated runs of their success at 0.5 cm."""
    rates = [evals[r.path]["success"]["0.5"] for r in group if "0.5" in evals.get(r.path, {}).get("success", {})]
    if not rates:
        return "-"
    return " / ".join(f"{100 * np.mean([x[s] for x in rates]):.0f}" for s in sorted(rates[0], key=int))


def _per_run(roots: Sequence[str], from_bundle, from_dir) -> dict:
    """Run path (as load_runs names it) -> what from_bundle(bundled run) or from_dir(run
    directory) reads of it, where that is not None."""
    found = {}
    for root in roots:
        if root.endswith(analysis.RUN_BUNDLE_SUFFIX):
            items = ((f"{root}:{r['path']}", from_bundle(r)) for r in analysis.read_bundle(root)[1])
        else:
            items = ((d, from_dir(d)) for d in analysis.find_runs([root]))
        found.update((path, value) for path, value in items if value is not None)
    return found


def end_evaluations(roots: Sequence[str]) -> dict[str, dict]:
    """Run path -> analysis.end_eval, from bundles or run directories."""
    return _per_run(roots, lambda r: r.get("end_eval"), analysis.end_eval)


def _log_tail(run_dir: str) -> list[str] | None:
    log = os.path.join(run_dir, "train.log")
    if not os.path.isfile(log):
        return None
    with open(log) as f:
        return f.read().splitlines()[-3:]


def wall_seconds(roots: Sequence[str]) -> dict[str, float]:
    """Run path -> wall seconds from the kept train.log tail."""
    walls = {}
    for path, tail in _per_run(roots, lambda r: r.get("log_tail"), _log_tail).items():
        for line in tail:
            if m := re.match(r"wall_s (\d+)", line.strip()):
                walls[path] = float(m.group(1))
    return walls


def missing(runs: Sequence[analysis.RunLog], seeds: Sequence[int] = (0, 1, 2)) -> list[tuple[str, str, list[int]]]:
    """(chain, variant, seeds) of Fig. 4's runs (<chain>_<variant>_seed<seed>, as fig4.sh names
    them) that `runs` lack, in `train.py --list` order."""
    have = {os.path.basename(r.path) for r in runs}
    rows = []
    for chain in configs.CHAINS:
        for name in (n for n in configs.names() if n.startswith(f"{chain}_")):
            if todo := [s for s in seeds if f"{name}_seed{s}" not in have]:
                rows.append((chain, name[len(chain) + 1:], todo))
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("roots", nargs="+", help="run bundles (*.runs.json.gz) or folders of run directories")
    parser.add_argument("--area-from-decision", type=int, default=0,
                        help="'over the run' leaves out the points before every world has played this "
                             "many decisions (800, the skill episode cap: where the logger's windowed "
                             "columns start since 2026-12-20; 0: every point, as the tables were made)")
    parser.add_argument("--missing", action="store_true",
                        help="print the fig4.sh commands for the runs of seeds 0-2 the roots lack, not the table")
    args = parser.parse_args(argv)
    runs, _ = analysis.split_finetunes(analysis.load_runs(args.roots))
    if not runs:
        raise SystemExit(f"no runs under {' '.join(args.roots)}")
    if args.missing:  # as commands for the GPU machine (experiments/README.md: what fits a call)
        rows = missing(runs)
        for chain, variant, seeds in rows:
            print(f'bash experiments/fig4.sh {chain} "{" ".join(map(str, seeds))}" 9 {variant}')
        print(f"{sum(len(seeds) for *_, seeds in rows)} runs missing")
        return
    print(table(runs, wall_seconds(args.roots), args.area_from_decision, end_evaluations(args.roots)))


if __name__ == "__main__":
    main()
