"""Evaluation CLI: the paper's long-horizon table (Fig. 6).

    python evaluate.py --noise 2.0                                   # shipped HIKER, cases 1..7
    python evaluate.py --noise 0.5 1.0 1.5 2.0 --method hiker roman expert --json table.json --png fig6.png
    python evaluate.py --noise 0.5 --cases 1 3 7 --episodes 100 --checkpoint runs/planner_seed0
    python evaluate.py --merge part1.json part2.json --json table.json   # one table from parts
    python evaluate.py --noise 0.5 2.0 --deadline-s 500 --json t.json   # under a wall-clock limit

Each (method, noise, case) cell is `--episodes` episodes (default 1,000, as the paper); the
cells of one (method, noise) run as one jitted, vmapped program over a pool of --worlds
worlds (hiker_jax/evaluation.py). Without an accelerator --backend auto uses C MuJoCo (and
says so): it works, slowly; lower --episodes there. Prints the table (rows method x noise,
columns Case 1..7, success %), and writes the JSON (--json) and heat map (--png) asked for.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

from hiker_jax import cli

PROG = "evaluate.py"
BACKENDS = ("auto", "mjx", "mujoco")


def _noise(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"noise {text!r} is not a number; give centimetres >= 0, e.g. 0.5 1.0 1.5 2.0")
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"noise {text!r} must be a finite number >= 0 (cm), e.g. 0.5 1.0 1.5 2.0")
    return value


def _cases(text: str) -> list[int]:
    out = []
    try:
        for part in text.split(","):
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise argparse.ArgumentTypeError(f"case range {part!r} is empty (its end is below its start); e.g. 1-7")
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"case {text!r} is malformed; valid cases are 1..7, e.g. 1 3 7 or 1-7")
    bad = [c for c in out if c not in range(1, 8)]
    if bad or not out:
        raise argparse.ArgumentTypeError(f"case {text!r} outside 1..7; valid cases are 1..7, e.g. 1 3 7 or 1-7")
    return out


def _positive(what: str):
    """argparse type: an integer >= 1, its error naming `what` (episodes, worlds, ...)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} {text!r} is not an integer >= 1")
        if value < 1:
            raise argparse.ArgumentTypeError(f"{what} {value} must be >= 1")
        return value
    return parse


_episodes = _positive("episodes")


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"deadline {text!r} is not a number of seconds")
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"deadline {text!r} must be a finite number of seconds > 0")
    return value


def _parser() -> argparse.ArgumentParser:
    from hiker_jax.configs import ROBOTS
    from hiker_jax.evaluation import DEFAULT_CHECKPOINTS, METHODS

    p = cli.ArgumentParser(prog=PROG, description="Long-horizon success table of HIKER / ROMAN / the scripted expert.")
    p.add_argument("--noise", type=_noise, nargs="+", metavar="CM",
                   help="noise levels in cm (the paper: 0.5 1.0 1.5 2.0)")
    p.add_argument("--cases", type=_cases, nargs="+", default=[[1, 2, 3, 4, 5, 6, 7]], metavar="C",
                   help="cases 1..7, e.g. 1 3 7 or 1-7 (default all)")
    p.add_argument("--episodes", type=_episodes, default=1000, help="episodes per cell (default 1000)")
    p.add_argument("--method", nargs="+", choices=METHODS, default=["hiker"], help="default: hiker")
    p.add_argument("--checkpoint", metavar="DIR",
                   help=f"hierarchy directory of the (single) learned method; default "
                   f"{DEFAULT_CHECKPOINTS['hiker']} / {DEFAULT_CHECKPOINTS['roman']}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.add_argument("--png", metavar="FILE", help="write a Fig. 6-like heat map")
    p.add_argument("--backend", choices=BACKENDS, default="auto",
                   help="auto: mjx on an accelerator, C MuJoCo on CPU")
    p.add_argument("--worlds", type=_positive("worlds"), default=None,
                   help="worlds stepped at once (default 8192 on an accelerator, 64 on CPU; at most the episodes of a noise level)")
    p.add_argument("--chunk", type=_positive("chunk (decisions per call)"), default=100, help="decisions per jitted call (progress granularity)")
    p.add_argument("--robot", choices=ROBOTS, default="hand",
                   help="hand: the floating hand (default); panda: the same hand on a Franka Panda arm")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--deadline-s", type=_seconds, default=None, metavar="S",
                   help="stop playing S seconds after the start and write what ended: cells cut there "
                        "count their unfinished episodes as failures (shown as >=); cells not started are left out")
    p.add_argument("--merge", nargs="+", metavar="FILE",
                   help="evaluate nothing: join these --json files (parts of one table) into --json / --png")
    return p


def merge(parser, args) -> int:
    """--merge: print the table of the parts' cells and write it as one --json / --png."""
    from hiker_jax import analysis, evaluation

    if args.noise is not None:
        parser.error("--merge joins finished tables; give no --noise with it")
    if not (args.json or args.png):
        parser.error("--merge needs --json FILE and/or --png FILE to write the joined table to")
    missing = [p for p in args.merge if not os.path.exists(p)]
    if missing:
        parser.error(f"--merge: no such file {missing[0]}")
    try:
        meta, cells = analysis.merge_evaluations(args.merge)
    except (ValueError, KeyError, TypeError) as e:
        parser.error(f"--merge: {e}")
    print(evaluation.format_table(cells))
    print(evaluation.format_progress(cells))
    print(f"{len(cells)} cells from {len(meta['parts'])} runs")
    return write_outputs(args, cells, meta)


def write_outputs(args, cells, meta: dict) -> int:
    """The --json / --png files asked for."""
    from hiker_jax import evaluation

    if args.json:
        evaluation.write_json(cells, args.json, meta)
        print(f"wrote {args.json}")
    if args.png:
        evaluation.plot_heatmap(cells, args.png)
        print(f"wrote {args.png}")
    return 0


def main(argv=None) -> int:
    t_start = time.perf_counter()
    parser = _parser()
    args = parser.parse_args(argv)
    if args.merge:
        return merge(parser, args)
    if args.noise is None:
        parser.error("the following arguments are required: --noise (e.g. --noise 0.5 1.0 1.5 2.0)")
    methods = list(dict.fromkeys(args.method))
    cases = sorted(set(c for group in args.cases for c in group))
    noises = list(dict.fromkeys(args.noise))
    learned = [m for m in methods if m != "expert"]
    if args.checkpoint and len(learned) != 1:
        parser.error(f"--checkpoint DIR names one hierarchy; give exactly one of hiker, roman with it "
                     f"(got methods {', '.join(methods)})")

    import jax

    from hiker_jax import evaluation, policy_io

    hierarchies = {}
    for m in learned:
        path = args.checkpoint or evaluation.DEFAULT_CHECKPOINTS[m]
        try:
            hierarchies[m] = evaluation.load_method(m, path)
        except policy_io.PolicyLoadError as e:
            print(f"{PROG}: error: {e}", file=sys.stderr)
            return 2
        if hierarchies[m].mixing != m:
            print(f"{PROG}: error: {path} holds a {hierarchies[m].mixing} hierarchy, not {m}", file=sys.stderr)
            return 2

    backend = args.backend
    on_accel = jax.default_backend() != "cpu"
    if backend == "auto":
        backend = "mjx" if on_accel else "mujoco"
        if not on_accel:
            print(f"{PROG}: no accelerator, using the C MuJoCo backend (slow; lower --episodes)", flush=True)
    t0 = time.perf_counter()
    deadline = None if args.deadline_s is None else t_start + args.deadline_s
    cells = evaluation.evaluate(methods, noises, cases, args.episodes, backend, seed=args.seed,
                                worlds=args.worlds, chunk=args.chunk, progress=not args.no_progress, hierarchies=hierarchies,
                                robot=args.robot, deadline=deadline)
    wall = time.perf_counter() - t0
    played = {(c.method, c.noise_cm, c.case) for c in cells}
    not_run = [(m, n, c) for m in methods for n in noises for c in cases if (m, n, c) not in played]
    complete = not not_run and not any(c.unfinished for c in cells)
    if cells:
        print(evaluation.format_table(cells))
        print(evaluation.format_progress(cells))
    if not_run:
        print(f"not run (the --deadline-s {args.deadline_s:g} had passed): "
              + ", ".join(f"{evaluation.METHOD_LABELS[m]} {n} cm case {c}" for m, n, c in not_run))
    device = jax.devices()[0]
    print(f"wall time {wall:.1f} s on {device.device_kind} ({device.platform}), backend {backend}, robot {args.robot}")
    meta = dict(
        command=" ".join(["python", PROG] + list(sys.argv[1:] if argv is None else argv)),
        methods=methods, noises=noises, cases=cases, episodes=args.episodes, seed=args.seed,
        backend=backend, robot=args.robot, device=f"{device.device_kind} ({device.platform})", wall_s=wall,
        checkpoints={m: os.path.abspath(h.source) for m, h in hierarchies.items()},
        # a learned method's episodes depend on the pool's width too (float rounding): kept
        worlds=args.worlds or evaluation.default_worlds(),
        tail_worlds=evaluation.DEFAULT_TAIL_WORLDS.get(backend),
        seeds="episode i of cell (case, noise) resets from split(fold_in(fold_in(PRNGKey(seed), case), "
        "round(1000 * noise)), episodes)[i], shared by all methods",
        complete=complete,
    )
    if args.deadline_s is not None:
        meta.update(deadline_s=args.deadline_s, not_run=[dict(method=m, noise_cm=n, case=c) for m, n, c in not_run])
    if not cells:
        print(f"{PROG}: the deadline passed before any cell was played; nothing to write", file=sys.stderr)
        return 1
    return write_outputs(args, cells, meta)


if __name__ == "__main__":
    sys.exit(main())
