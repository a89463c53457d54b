"""Deterministic success of a trained skill on the skill episodes of its manipulations.

The policy acts by its mean (no sampling), as it does inside the hierarchy. One jitted,
vmapped rollout covers every manipulation of the skill (world i plays manipulation
subtasks[i % K]) with per-world done masking (envs.lab.experts_rollout.make_rollout), so
`episodes` gives exactly that many episodes per manipulation. Seeds: the same keys as
bench/experts.py for the same seed and noise, so a skill meets the expert's episodes.

    python -m hiker_jax.skill_eval --policy runs/skill1_seed0 --noise 0.5 --episodes 1000
    python -m hiker_jax.skill_eval --policy runs/skill1_seed0 --start-bank runs/starts/expert.npz
    python -m hiker_jax.skill_eval --policy runs/skill1_panda --robot panda --episodes 100

--apart-starts: every episode starts from a placed scene with home drawn apart from the hand
(fingers closed in half of them; LabEnv(apart_start_fraction=1.0)), as a chain's handover.
--start-bank: every episode starts from a played scene of that bank (envs/lab/start_bank.py:
what the long-horizon chain leaves), not a placed one; manipulation 1 has none and is left out.
Success is the skill episode's: the objective met and then the hand back within 10 cm of the
start; the "(goal)" row counts the objective alone. From a played start the start is the
chain's home, which in the chain need not be reached until the case's end, so there the
goal row is the one to compare with the chain's per-manipulation success.
"""
from __future__ import annotations

import dataclasses
import json
import sys
from typing import Optional, Sequence

import jax
import jax.numpy as jnp

from hiker_jax import cli


@dataclasses.dataclass(frozen=True, eq=False)
class MeanActor:
    """A Policy in the expert's rollout interface (init / act), acting by its mean."""

    policy: object  # hiker_jax.policy_io.Policy

    def init(self, state):
        return jnp.zeros((), jnp.int32)

    def act(self, obs: jax.Array, memory: jax.Array):
        action = jnp.clip(self.policy.mean(obs), -1.0, 1.0)
        return action, memory, jnp.int32(0)


def evaluate_skill(policy, subtasks: Sequence[int], noise_cm: float, episodes: int, backend: str,
                   seed: int = 0, max_decisions: Optional[int] = None, start_bank=None,
                   robot: str = "hand", apart_starts: bool = False) -> dict:
    """{subtask: {"episodes", "success", "objective", "mean_decisions"}} plus "_wall_s" and
    "_compile_s". objective: the share of episodes that met the manipulation's objective,
    returned to the start or not (success also needs the return).
    start_bank: a start_bank.StartBank every episode starts from (None: placed starts).
    apart_starts: placed starts with home drawn apart from the hand (LabEnv apart_start_fraction=1).
    robot: "hand" (the floating hand) or "panda" (the same hand on the Franka arm)."""
    from envs.lab import LabEnv
    from envs.lab.experts_rollout import rollout_cells

    subtasks = tuple(int(s) for s in subtasks)
    played = dict(start_bank=start_bank, played_start_fraction=1.0) if start_bank is not None else {}
    if apart_starts:
        played["apart_start_fraction"] = 1.0
    envs = [LabEnv(subtasks=(s,), noise_cm=noise_cm, backend=backend, robot=robot, **played) for s in subtasks]
    key = jax.random.fold_in(jax.random.PRNGKey(seed), int(noise_cm * 100))
    r = rollout_cells(envs, MeanActor(policy), episodes, key, steps=max_decisions)
    cells = {s: {k: c[k] for k in ("episodes", "success", "objective", "mean_decisions")}
             for s, c in zip(subtasks, r["cells"])}
    cells["_wall_s"], cells["_compile_s"] = r["wall_s"], r["compile_s"]
    return cells


def main(argv=None) -> int:
    from hiker_jax import policy_io
    from hiker_jax.configs import ROBOTS

    p = cli.ArgumentParser(prog="python -m hiker_jax.skill_eval", description=__doc__.split("\n")[0])
    p.add_argument("--policy", required=True, help="a skill's run directory or exported policy")
    p.add_argument("--noise", type=float, nargs="+", default=[0.5], help="noise levels, cm")
    p.add_argument("--episodes", type=int, default=1000, help="episodes per manipulation")
    p.add_argument("--subtasks", type=int, nargs="+", default=None, help="default: the skill's chain")
    p.add_argument("--backend", choices=("auto", "mjx", "mujoco"), default="auto")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="write the results here")
    p.add_argument("--checkpoint", type=int, default=None,
                   help="a run directory's iteration to evaluate (default: its latest)")
    p.add_argument("--start-bank", default=None, metavar="FILE",
                   help="start every episode from this bank's played scenes (python -m envs.lab.start_bank)")
    p.add_argument("--apart-starts", action="store_true",
                   help="placed starts with home drawn apart from the hand, fingers closed in half")
    p.add_argument("--robot", choices=ROBOTS, default="hand",
                   help="the floating hand, or the same hand on the Franka Panda arm")
    args = p.parse_args(argv)
    if any(n < 0 for n in args.noise):
        p.error(f"--noise must be >= 0 cm, got {args.noise}")
    if args.episodes <= 0:
        p.error(f"--episodes must be > 0, got {args.episodes}")
    policy, subtasks = policy_io.load_for_cli(p, args.policy, args.checkpoint, args.subtasks)
    bank = None
    if args.start_bank and args.apart_starts:
        p.error("give --start-bank or --apart-starts, not both")
    if args.start_bank:
        from envs.lab import start_bank

        bank, subtasks = start_bank.load_for_cli(p, args.start_bank, subtasks)
    backend = args.backend if args.backend != "auto" else ("mjx" if jax.default_backend() != "cpu" else "mujoco")
    results = {}
    starts = (f"played starts from {args.start_bank}" if bank is not None
              else "placed starts, home apart" if args.apart_starts else "placed starts")
    print(f"{policy.config.name} ({args.policy}), deterministic, {args.episodes} episodes per cell, {starts}, "
          f"robot {args.robot}, backend {backend} on {jax.devices()[0].device_kind}")
    print("noise_cm " + " ".join(f"{s:>8d}" for s in subtasks) + "   wall_s")
    for noise in args.noise:
        cells = evaluate_skill(policy, subtasks, noise, args.episodes, backend, args.seed, start_bank=bank,
                              robot=args.robot, apart_starts=args.apart_starts)
        results[str(noise)] = {str(k): v for k, v in cells.items()}
        print(f"{noise:8.1f} " + " ".join(f"{100 * cells[s]['success']:7.1f}%" for s in subtasks)
              + f"   {cells['_wall_s']:.1f}", flush=True)
        print(f"{'(goal)':>8s} " + " ".join(f"{100 * cells[s]['objective']:7.1f}%" for s in subtasks), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(policy=args.policy, config=policy.config.name, episodes=args.episodes,
                           backend=backend, device=jax.devices()[0].device_kind, seed=args.seed,
                           start_bank=args.start_bank, apart_starts=args.apart_starts, robot=args.robot,
                           step=policy.step, results=results), f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
