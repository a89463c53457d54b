"""DAgger labels: the states a trained skill visits, labelled with the scripted expert's actions.

Behaviour cloning on the expert's own episodes teaches the expert's states only; a skill
that drifts off them (a rack tilted in the grasp, a hand handed over away from home) meets
states no demonstration shows. DAgger (Ross et al., 2011) rolls the learner out, lets the
expert say what it would have done in every state the learner reached, and trains on the
union. Here the skill acts by its mean (as in the hierarchy); the stateful scripted expert
(envs/lab/experts.py) reads the same noisy S at every step and its action is the label.
Every episode is kept, successful or not: the failures hold the states that matter.

    python -m hiker_jax.dagger --policy hiker_jax/checkpoints/hiker/skill2 --episodes 100 \\
        --noise 0.5 --seed 10 --with runs/demos/chain2_200.npz --out runs/demos/chain2_dagger1.npz

The output is a demonstration file (envs/lab/demos.py format; `--with` files' rows first)
that `--set bc_demos=FILE` makes the behaviour-cloning set of a run while GAIL keeps
`demos`, the expert's own states: GAIL's discriminator must only see expert states.
Use a --seed other than the evaluation's scenes (skill_eval's seeds 0 and 1).
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from typing import Optional, Sequence

import numpy as np


def label_rollouts(policy, subtasks: Sequence[int], episodes: int, noise_cm: float = 0.5, seed: int = 10,
                   backend: str = "mujoco", nthread: Optional[int] = None, obs_dtype: str = "float16",
                   apart_start_fraction: float = 0.0, command: str = "") -> dict:
    """`episodes` deterministic episodes of `policy` per subtask, every visited state labelled
    by the expert. Returns the arrays of envs.lab.demos (rows of the learner's episodes, the
    expert's actions) with meta_json, whose "learner_success" gives the skill's success per
    subtask on these episodes."""
    import jax
    import jax.numpy as jnp
    import mujoco

    from envs.lab import LabEnv
    from envs.lab import demos as lab_demos
    from envs.lab.experts import scripted_policy
    from envs.lab.experts_rollout import make_rollout
    from envs.lab.observation import OBS_LAYOUT, OBS_SIZE

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    rows = {k: [] for k in ("obs", "actions", "subtask", "manip", "episode_start")}
    groups, learner_success = [], {}
    driver = jax.vmap(lambda obs, expert_action: jnp.clip(policy.mean(obs), -1.0, 1.0))
    for s in (int(s) for s in subtasks):
        env = LabEnv(subtasks=(s,), noise_cm=noise_cm, backend=backend, nthread=nthread,
                     apart_start_fraction=apart_start_fraction)
        run = make_rollout(env, scripted_policy(env), record=True, driver=driver)
        key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), s), int(round(noise_cm * 100)))
        out = jax.device_get(run(jax.random.split(key, episodes)))
        learner_success[str(s)] = float(np.mean(out["success"]))
        for i in range(episodes):
            n = int(out["length"][i])
            rows["obs"].append(out["obs"][:n, i])
            rows["actions"].append(out["action"][:n, i])
            rows["subtask"].append(out["pointer"][:n, i])
            rows["manip"].append(out["manip"][:n, i])
            start = np.zeros(n, bool)
            start[0] = True
            rows["episode_start"].append(start)
            groups.append(s)
    arrays = dict(
        obs=np.concatenate(rows["obs"]).astype(obs_dtype),
        actions=np.concatenate(rows["actions"]).astype(np.float32),
        subtask=np.concatenate(rows["subtask"]).astype(np.int8),
        manip=np.concatenate(rows["manip"]).astype(np.int8),
        episode_start=np.concatenate(rows["episode_start"]),
        episode_group=np.asarray(groups, np.int8),
    )
    arrays["chain"] = np.where(arrays["manip"] % 2 == 1, 1, 2).astype(np.int8)
    meta = dict(
        format_version=lab_demos.FORMAT_VERSION, kind="subtasks", groups=[int(s) for s in subtasks],
        episodes_per_group=episodes, noise_cm=noise_cm, seed=seed, backend=backend, obs_dtype=obs_dtype,
        obs_size=OBS_SIZE, obs_layout={k: [v.start, v.stop] for k, v in OBS_LAYOUT.items()},
        scene_sha256_16=lab_demos._scene_hash(), mujoco=mujoco.__version__, jax=jax.__version__,
        num_steps=int(arrays["obs"].shape[0]), num_episodes=len(groups), command=command,
        dagger=dict(policy=policy.source, step=int(policy.step),
                    learner_success=learner_success, apart_start_fraction=apart_start_fraction),
    )
    arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True))
    return arrays


def merge(first: Sequence, arrays: dict) -> dict:
    """The rows of the loaded demonstration files `first` (envs.lab.demos.Demos), then
    `arrays`'; meta_json is `arrays`' with the merged files' paths and sizes added."""
    names = ("obs", "actions", "subtask", "manip", "chain", "episode_start", "episode_group")
    parts = [{k: np.asarray(getattr(d, k)) for k in names} for d in first] + [arrays]
    dtype = arrays["obs"].dtype
    out = {k: np.concatenate([p[k].astype(dtype) if k == "obs" else p[k] for p in parts]) for k in names}
    meta = json.loads(str(arrays["meta_json"]))
    meta["merged_first"] = [dict(path=d.path, num_steps=int(d.obs.shape[0])) for d in first]
    meta["num_steps"], meta["num_episodes"] = int(out["obs"].shape[0]), int(out["episode_group"].shape[0])
    out["meta_json"] = np.array(json.dumps(meta, sort_keys=True))
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    from envs.lab import demos as lab_demos
    from hiker_jax import policy_io

    p = argparse.ArgumentParser(prog="python -m hiker_jax.dagger", description=__doc__.split("\n")[0])
    p.add_argument("--policy", required=True, help="a skill's run directory or exported policy")
    p.add_argument("--checkpoint", type=int, default=None, help="a run directory's iteration (default: latest)")
    p.add_argument("--subtasks", type=int, nargs="+", default=None, help="default: the skill's chain")
    p.add_argument("--episodes", type=int, default=100, help="learner episodes per subtask")
    p.add_argument("--noise", type=float, default=0.5, help="observation noise n in cm")
    p.add_argument("--seed", type=int, default=10)
    p.add_argument("--apart-fraction", type=float, default=0.0,
                   help="share of starts with home drawn apart from the hand (LabEnv apart_start_fraction)")
    p.add_argument("--nthread", type=int, default=None, help="C MuJoCo threads (default: all cores)")
    p.add_argument("--with", dest="merge", nargs="*", default=[], metavar="DEMOS",
                   help="demonstration files whose rows come first (the expert's demos, earlier rounds)")
    p.add_argument("--out", required=True, help="output .npz")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.noise < 0:
        p.error(f"--noise must be >= 0 cm, got {args.noise}")
    if not 0.0 <= args.apart_fraction <= 1.0:
        p.error(f"--apart-fraction {args.apart_fraction}: give a share in [0, 1]")
    try:
        policy = policy_io.load_policy(args.policy, checkpoint=args.checkpoint)
    except policy_io.PolicyLoadError as e:
        p.error(str(e))
    subtasks = tuple(args.subtasks or policy.config.subtasks)
    if any(s < 1 or s > 7 for s in subtasks):
        p.error(f"--subtasks must be in 1..7, got {list(subtasks)}")
    try:
        first = [lab_demos.load(path) for path in args.merge]
    except lab_demos.DemoFileError as e:
        p.error(str(e))
    started = time.perf_counter()
    command = "python -m hiker_jax.dagger " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    arrays = label_rollouts(policy, subtasks, args.episodes, args.noise, args.seed, nthread=args.nthread,
                            apart_start_fraction=args.apart_fraction, command=command)
    learner = json.loads(str(arrays["meta_json"]))["dagger"]["learner_success"]
    if first:
        arrays = merge(first, arrays)
    lab_demos.save(args.out, arrays)
    print(f"{args.out}: {arrays['obs'].shape[0]} rows ({len(first)} file(s) merged first); learner success "
          + ", ".join(f"{s}: {100 * v:.0f}%" for s, v in learner.items())
          + f"; {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
