"""Training cost per run against ROMAN's published training lengths (facts file: 16 M to
320 M env steps per skill, 240 M for the planner, on 24 to 32 Unity copies).

Reads each run directory's config.json, metrics.csv (last env_steps, steps/s) and, when
there, train.log (bash `time`'s "real" lines summed over a resumed run's invocations: wall
time with compilation); one row per run, the card's name from --card. A run trained in
stages by `bench/gpu_skill2_timed.sh` (seconds.txt and stage1/, stage2/, ... with their
config.json) is one row: env steps summed, wall time the sum of seconds.txt (every
training process, compilation included), the last stage's rate.

    python experiments/cost.py results/h100-2026-12-12/skill1 results/h100-2026-12-12/skill2 --card "H100 80GB"
"""
from __future__ import annotations

import argparse
import json
import os
import re

from hiker_jax import plots

ROMAN_STEPS = {"skill": (16e6, 320e6), "planner": (240e6, 240e6)}


def wall_seconds(run: str):
    path = os.path.join(run, "train.log")
    if not os.path.exists(path):
        return None
    # a resumed run's log has one "real" line per invocation: the wall time is their sum
    found = re.findall(r"^real\s+(\d+)m([\d.]+)s", open(path).read(), re.M)
    return sum(60 * int(m) + float(s) for m, s in found) if found else None


def stages(run: str) -> list[str]:
    """The stage directories of a staged run (stage1, stage2, ...), in order; [] for a plain run."""
    if not os.path.exists(os.path.join(run, "seconds.txt")):
        return []
    found = [d for d in os.listdir(run) if re.fullmatch(r"stage\d+", d)
             and os.path.isfile(os.path.join(run, d, "config.json"))]
    return [os.path.join(run, d) for d in sorted(found, key=lambda d: int(d[5:]))]


def staged_wall_seconds(run: str) -> float:
    """seconds.txt's sum: one "NAME SECONDS" line per training process."""
    return sum(float(line.split()[1]) for line in open(os.path.join(run, "seconds.txt")) if line.strip())


def last_row(run: str) -> dict:
    rows = plots.metrics_rows(os.path.join(run, "metrics.csv"))
    return rows[-1] if rows else {}


def row(run: str, card: str) -> dict:
    staged = stages(run)
    parts = staged or [run]  # a plain run is its own single stage
    config = json.load(open(os.path.join(parts[-1], "config.json")))
    lasts = [last_row(part) for part in parts]
    last = lasts[-1]
    steps = sum(int(float(r.get("env_steps", 0) or 0)) for r in lasts)
    wall = staged_wall_seconds(run) if staged else wall_seconds(run)
    kind = "planner" if config.get("mixing") else "skill"
    lo, hi = ROMAN_STEPS[kind]
    return dict(run=run, config=config["name"], card=card, worlds=config.get("num_envs"), env_steps=steps,
                wall_s=wall, steps_per_s=float(last.get("steps_per_second") or "nan"),
                roman_steps=f"{lo / 1e6:.0f} M" + ("" if lo == hi else f" - {hi / 1e6:.0f} M"),
                fraction_of_roman_min=steps / lo)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--card", default="?")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    for run in args.runs:
        if not (stages(run) or os.path.isfile(os.path.join(run, "config.json"))):
            p.error(f"{run}: not a run directory (no config.json, nor seconds.txt with stage1/, stage2/, ...)")
    rows = [row(r, args.card) for r in args.runs]
    print("| run | config | card | worlds | env steps | wall (s, with compile) | env steps/s | ROMAN's steps | ours / ROMAN's least |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        wall = f"{r['wall_s']:.0f}" if r["wall_s"] else "?"
        print(f"| {r['run']} | {r['config']} | {r['card']} | {r['worlds']} | {r['env_steps']:,} | {wall} | "
              f"{r['steps_per_s']:,.0f} | {r['roman_steps']} | {r['fraction_of_roman_min']:.2f} |")
    if args.json:
        json.dump(rows, open(args.json, "w"), indent=1)


if __name__ == "__main__":
    main()
