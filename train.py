"""Training CLI.

    python train.py --config skill1                      # HIKER skill model 1 on {1, 3, 5, 7}
    python train.py --config skill2_mlp --seed 3         # a Fig. 4 baseline on {2, 4, 6}
    python train.py --config skill1 --set num_envs=2048 total_env_steps=50_000_000
    python train.py --resume runs/skill1_seed0           # continue an interrupted run
    python train.py --config skill1 --seeds 0 1 2        # three seeds in one program (runs/skill1_seed{0,1,2})
    python train.py --resume runs/skill1_seed0 runs/skill1_seed1   # continue them together
    python train.py --config skill1 --set robot=panda    # on the Franka arm (envs/lab/panda.py)
    python train.py --config skill1 --set robot=panda init_from=runs/skill1_seed0 --out runs/skill1_panda
                                                         # fine-tune a hand run on the arm
    python train.py --list                               # every config name

A run directory holds config.json (the full resolved config), checkpoints/, metrics.csv,
tensorboard/ and reward_curves.png. Without an accelerator the run uses the C MuJoCo
backend and a few worlds (and says so). Bad names, keys or values exit with status 2 and
a one-line message listing what is valid.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

from hiker_jax import cli

PROG = "train.py"


def _fail(message: str, status: int = 2) -> None:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    sys.exit(status)


def _parser() -> argparse.ArgumentParser:
    p = cli.ArgumentParser(prog=PROG, description="Train a HIKER skill model or a Fig. 4 baseline.")
    p.add_argument("--config", help="config name (see --list)")
    p.add_argument("--set", dest="overrides", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="override config fields, e.g. --set num_envs=256 value_clip=true hidden=32,32")
    p.add_argument("--out", help="run directory (default: runs/<config>_seed<seed>); with --seeds it "
                                 "must hold {seed}, e.g. runs/sweep/skill1_seed{seed}")
    p.add_argument("--seed", type=int, help="random seed (overrides the config's)")
    p.add_argument("--seeds", type=int, nargs="+", metavar="SEED",
                   help="several seeds trained in one compiled program (vmapped), a run directory each")
    p.add_argument("--resume", metavar="DIR", nargs="+",
                   help="continue the run in DIR from its latest checkpoint (several: together, in one program)")
    p.add_argument("--list", action="store_true", help="list the config names and exit")
    p.add_argument("--show", action="store_true", help="print the resolved config as JSON and exit")
    p.add_argument("--distributed", action="store_true",
                   help="call jax.distributed.initialize() first (several hosts)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (logs only)")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from hiker_jax import configs  # light: no jax work yet

    if args.list:
        for name in configs.names():
            c = configs.get(name)
            print(f"{name:28s} subtasks={','.join(map(str, c.subtasks)):8s} actor={c.actor_network:17s} "
                  f"critic={c.critic_network:17s} hidden={'x'.join(map(str, c.hidden))}"
                  + (f" grid_step={c.grid_step}" if c.grid_step is not None and "mlp" not in c.actor_network else ""))
        return 0
    try:
        overrides = dict(configs.parse_override(a) for a in args.overrides)
        if args.seeds is not None and (args.seed is not None or args.resume):
            raise configs.ConfigError("--seeds trains fresh runs: drop --seed / --resume "
                                      "(a resumed group takes its seeds from its runs)")
        if args.seeds is not None and len(set(args.seeds)) != len(args.seeds):
            raise configs.ConfigError(f"--seeds {' '.join(map(str, args.seeds))}: each seed once")
        if args.seeds is not None and len(args.seeds) > 1 and args.out and "{seed}" not in args.out:
            raise configs.ConfigError(f"--out {args.out}: with several --seeds it must hold {{seed}}, "
                                      f"e.g. {args.out}_seed{{seed}}")
        if args.seed is not None:
            overrides["seed"] = args.seed
        if args.seeds is not None:
            overrides["seed"] = args.seeds[0]
        if args.resume:
            from hiker_jax.rl.loop import load_config

            config = load_config(args.resume[0])
            if args.config and args.config != config.name:
                raise configs.ConfigError(
                    f"--config {args.config} differs from the resumed run's {config.name} (drop --config)"
                )
        elif args.config:
            config = configs.get(args.config)
        else:
            raise configs.ConfigError(f"give --config NAME or --resume DIR; valid names: {', '.join(configs.names())}")
        config = configs.with_overrides(config, overrides)
    except configs.ConfigError as e:
        _fail(str(e))
    if args.show:
        print(json.dumps(config.to_dict(), indent=2))
        return 0

    if args.distributed:
        from hiker_jax.rl import parallel

        parallel.initialize_distributed()
    from hiker_jax.rl import loop

    if args.resume:
        run_dirs = args.resume
    elif args.seeds is not None:
        pattern = args.out or os.path.join("runs", f"{config.name}_seed{{seed}}")
        run_dirs = [pattern.replace("{seed}", str(s)) for s in args.seeds]
    else:
        run_dirs = [args.out or os.path.join("runs", f"{config.name}_seed{config.seed}")]
    try:
        if len(run_dirs) == 1:
            results = [loop.train(config, run_dirs[0], resume=bool(args.resume), progress=not args.no_progress,
                                  say=lambda m: print(m, flush=True))]
        else:
            results = loop.train_seeds(config, run_dirs, args.seeds, resume=bool(args.resume),
                                       progress=not args.no_progress, say=lambda m: print(m, flush=True))
    except configs.ConfigError as e:
        _fail(str(e))
    except (FileNotFoundError, FileExistsError) as e:
        _fail(str(e))
    except loop.TrainingDiverged as e:
        _fail(str(e), status=1)
    for result in results:
        _summarise(result)
    return 0


def _summarise(result) -> None:
    last = result.history[-1] if result.history else {}
    summary = {k: round(v, 4) for k, v in last.items()
               if k.startswith(("success/", "reward/")) and math.isfinite(v)}
    # success/reward are NaN (left out) until the worlds have played one episode cap
    print(f"done: {result.run_dir} (env steps {int(result.state.env_steps)})"
          + (f" {json.dumps(summary)}" if summary else ""))


if __name__ == "__main__":
    sys.exit(main())
