"""Played starts from a learned hierarchy: the scenes HIKER's (or ROMAN's) own long-horizon
episodes leave when their progress pointer reaches each manipulation.

envs/lab/start_bank.py records them from the scripted expert; a learned hierarchy hands
over in its own states (a half-done return, a blend of two skills), which are what its
skills meet in Fig. 6. Same file format (`skill_eval --start-bank`, `--set start_bank=`):

    python -m hiker_jax.hierarchy_starts --method hiker --episodes 250 --noise 0.5 1.0 1.5 2.0 \\
        --out runs/starts/hiker_case7.npz

Every episode counts, finished or not; the scene is the one at the step the pointer reaches
m, so m - 1 has just been done (the pointer latches: a manipulation done before that may
have been undone since, e.g. the drawer pushed part-way shut); manipulation m's entries come
from the episodes that got that far.
"""
from __future__ import annotations

import sys
import time
from typing import Optional, Sequence

import jax


def record_hierarchy(method: str, episodes: int, key: jax.Array, noise_levels: Sequence[float],
                     cases: Sequence[int] = (7,), backend: str = "mujoco", checkpoint: Optional[str] = None):
    """start_bank.StartBank of `episodes` long-horizon episodes per noise level played by the
    hierarchy of `method` ("hiker" / "roman"; checkpoint: its directory, default the
    shipped one), acting by the planner's mean as evaluate.py does."""
    from envs.lab import start_bank
    from hiker_jax import evaluation
    from hiker_jax.hierarchy import MixedSkillEnv, make_long_horizon_env
    from hiker_jax.skill_eval import MeanActor

    if method not in ("hiker", "roman"):
        raise ValueError(f"method must be hiker or roman, got {method!r}")
    hierarchy = evaluation.load_method(method, checkpoint)
    if hierarchy.memory:  # start_bank.record drives a memoryless policy
        raise ValueError(f"{hierarchy.source}: a memory planner (planner_memory) cannot record a start bank yet")
    lab = make_long_horizon_env(cases, noise_cm=float(noise_levels[0]), backend=backend)
    mixed = MixedSkillEnv(lab, hierarchy.skills, hierarchy.mixing)
    return start_bank.record(lab, episodes, key, noise_levels, successful_only=False,
                             policy=MeanActor(hierarchy.planner), step_env=mixed)


def main(argv: Optional[Sequence[str]] = None) -> int:
    from envs.lab import start_bank
    from hiker_jax import policy_io

    prog = "python -m hiker_jax.hierarchy_starts"
    p = start_bank.recording_parser(prog, __doc__.split("\n\n")[0])
    p.add_argument("--method", choices=("hiker", "roman"), default="hiker")
    p.add_argument("--checkpoint", default=None, help="the hierarchy's directory (default: the shipped one)")
    a = start_bank.parse_recording_args(p, argv)
    t0 = time.perf_counter()
    try:
        bank = record_hierarchy(a.method, a.episodes, jax.random.PRNGKey(a.seed), a.noise, a.cases, a.backend,
                                a.checkpoint)
    except (policy_io.PolicyLoadError, ValueError) as e:
        p.error(str(e))
    start_bank.save_recorded(bank, a, prog, argv, time.perf_counter() - t0, method=a.method, checkpoint=a.checkpoint)
    return 0


if __name__ == "__main__":
    sys.exit(main())
