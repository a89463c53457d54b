"""Diagnostic: HIKER skills under an oracle planner (hiker_jax/oracle.py)

The oracle mixes with the weights the planner's demonstrations label: the skill whose
chain owns the scene's current manipulation (state.info["subtask"], the true progress
pointer). Same episodes as evaluate.py for a seed. --handover: see its help.

    python bench/oracle_planner.py --noise 0.5 2.0 --episodes 20 --handover return
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from hiker_jax import evaluation, hierarchy  # noqa: E402
from hiker_jax.oracle import pointer_action, return_aware_actor  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--noise", type=float, nargs="+", default=[0.5, 2.0])
    p.add_argument("--cases", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--checkpoint", default=evaluation.DEFAULT_CHECKPOINTS["hiker"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--handover", choices=("pointer", "return"), default="pointer",
                   help="pointer: switch once a manipulation is done; return: once the grip is back at the start")
    p.add_argument("--handover-timeout", type=int, default=0, metavar="STEPS",
                   help="return: hand over STEPS env steps after a manipulation is done anyway (0: no)")
    args = p.parse_args(argv)
    if args.handover_timeout < 0 or (args.handover_timeout and args.handover == "pointer"):
        p.error(f"--handover-timeout takes STEPS >= 0 with --handover return only, got {args.handover_timeout}")
    from envs.lab import LabEnv

    backend = "mjx" if jax.default_backend() != "cpu" else "mujoco"
    h = evaluation.load_method("hiker", args.checkpoint)
    # sanity: the oracle labels agree with the planner's behaviour-cloning targets
    labels = jnp.arange(1, 8)
    assert (pointer_action(type("S", (), {"info": {"subtask": labels}})())
            == hierarchy.planner_targets(labels, "hiker")).all()
    worlds = evaluation.DEFAULT_WORLDS["cpu" if backend == "mujoco" else "accelerator"]
    print(f"HIKER skills ({args.checkpoint}), oracle planner (handover: {args.handover}, timeout "
          f"{args.handover_timeout}), {args.episodes} episodes per cell, {backend}")
    print("noise  " + " ".join(f"Case {c}" for c in args.cases))
    for noise in args.noise:
        lab = LabEnv(case=args.cases[0], noise_cm=noise, backend=backend)
        mixed = hierarchy.MixedSkillEnv(lab, h.skills, "hiker")
        actor = (return_aware_actor(lab, args.handover_timeout) if args.handover == "return"
                 else evaluation.Actor.stateless(lambda state, key: pointer_action(state)))
        keys, cell = evaluation.episode_keys(args.seed, args.cases, noise, args.episodes)
        cases = jnp.asarray(args.cases, jnp.int32)
        runner = evaluation.make_pool_runner(mixed, actor, lambda key, j: lab.reset_to(key, case=cases[j]),
                                             keys, cell, worlds)
        t0 = time.perf_counter()
        success, _, pointer = evaluation.run_pool(runner, jax.random.PRNGKey(args.seed), args.episodes * len(args.cases))
        part = lambda x, i: x[i * args.episodes:(i + 1) * args.episodes]
        rates = [100 * part(success, i).mean() for i in range(len(args.cases))]
        print(f"{noise:4.1f}   " + " ".join(f"{r:6.1f}" for r in rates) + f"   ({time.perf_counter() - t0:.0f} s)",
              flush=True)
        for i, case in enumerate(args.cases):  # where the failed episodes stopped (evaluate's JSON field)
            stopped, done = evaluation.progress_of(case, part(success, i), part(pointer, i))
            print(f"       case {case}: {done:.1f}/{case} manipulations done; failures stopped at {stopped}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
