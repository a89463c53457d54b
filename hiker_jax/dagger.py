"""DAgger labels: the states a trained skill visits, labelled by the scripted expert.

BC on expert episodes teaches the expert's states only. DAgger (Ross et al., 2011) rolls
the learner out (here by its mean, as in the hierarchy), has the stateful expert label
every state it reached from the same noisy S, and trains on the union. Failed episodes stay.

    python -m hiker_jax.dagger --policy hiker_jax/checkpoints/hiker/skill2 --episodes 200 \
        --seed 10 --with runs/demos/chain2_200.npz --out runs/demos/chain2_dagger1.npz

The output is an envs/lab/demos.py file (`--with` files' rows first) for `--set
bc_demos=FILE`: BC reads it, GAIL keeps `demos` (its discriminator must see expert states
only). Use a --seed other than skill_eval's scenes (0, 1). Measured (RESULTS.md): on the
shipped skill 2's states the labels differ from its actions far more than on the expert's
(the expert corrects every velocity error at once), and BC on them collapsed the skill.
"""
from __future__ import annotations

import json
import shlex
import sys
import time
from typing import Optional, Sequence

import numpy as np


def label_rollouts(policy, subtasks: Sequence[int], episodes: int, noise_cm: float = 0.5, seed: int = 10,
                   backend: str = "mujoco", nthread: Optional[int] = None, obs_dtype: str = "float16",
                   command: str = "", start_bank=None) -> dict:
    """`episodes` deterministic episodes of `policy` per subtask (placed starts, or the played
    scenes of start_bank: a start_bank.StartBank such as hierarchy_starts records), every state
    labelled by the expert: the arrays of envs.lab.demos, whose meta_json's "dagger" gives
    per subtask the skill's success on them (learner_success) and the mean squared gap of
    its own (clipped) actions to the labels per action dimension (label_mse)."""
    import jax
    import jax.numpy as jnp

    from envs.lab import LabEnv
    from envs.lab import demos as lab_demos
    from envs.lab.experts import scripted_policy
    from envs.lab.experts_rollout import make_rollout

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    rows, groups, learner_success, label_mse = {}, [], {}, {}
    driver = jax.vmap(lambda obs, expert_action: jnp.clip(policy.mean(obs), -1.0, 1.0))
    for s in (int(s) for s in subtasks):
        played = dict(start_bank=start_bank, played_start_fraction=1.0) if start_bank is not None else {}
        env = LabEnv(subtasks=(s,), noise_cm=noise_cm, backend=backend, nthread=nthread, **played)
        run = make_rollout(env, scripted_policy(env), record=True, driver=driver)
        key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), s), int(round(noise_cm * 100)))
        out = jax.device_get(run(jax.random.split(key, episodes)))
        learner_success[str(s)] = float(np.mean(out["success"]))
        gap = np.square(out["driven"] - np.clip(out["action"], -1, 1))[out["valid"]]
        label_mse[str(s)] = np.mean(gap, axis=0).round(5).tolist()
        for i in range(episodes):
            lab_demos.add_episode(rows, out, i)
            groups.append(s)
    meta = dict(kind="subtasks", groups=[int(s) for s in subtasks], episodes_per_group=episodes,
                noise_cm=noise_cm, seed=seed, backend=backend, command=command,
                played_starts=start_bank is not None,
                dagger=dict(policy=policy.source, step=int(policy.step), learner_success=learner_success,
                            label_mse=label_mse))
    return lab_demos.pack(rows, groups, obs_dtype, meta)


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
    from hiker_jax import cli, policy_io

    p = cli.ArgumentParser(prog="python -m hiker_jax.dagger", description=__doc__.split("\n")[0])
    p.add_argument("--policy", required=True, help="a skill's run directory or exported policy")
    p.add_argument("--checkpoint", type=int, default=None, help="a run dir's iteration (default: latest)")
    p.add_argument("--subtasks", type=int, nargs="+", default=None, help="default: the skill's chain")
    p.add_argument("--episodes", type=int, default=100, help="learner episodes per subtask")
    p.add_argument("--noise", type=float, default=0.5, help="observation noise n in cm")
    p.add_argument("--seed", type=int, default=10)
    p.add_argument("--nthread", type=int, default=None, help="C MuJoCo threads (default: all cores)")
    p.add_argument("--with", dest="merge", nargs="*", default=[], metavar="DEMOS",
                   help="demo files whose rows come first (the expert's, earlier rounds)")
    p.add_argument("--start-bank", default=None, metavar="FILE",
                   help="learner episodes start from this bank's played scenes (hiker_jax.hierarchy_starts)")
    p.add_argument("--out", required=True, help="output .npz")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.noise < 0:
        p.error(f"--noise must be >= 0 cm, got {args.noise}")
    policy, subtasks = policy_io.load_for_cli(p, args.policy, args.checkpoint, args.subtasks)
    bank = None
    if args.start_bank:
        from envs.lab import start_bank

        bank, subtasks = start_bank.load_for_cli(p, args.start_bank, subtasks, leave_out_missing=False)
    try:
        first = [lab_demos.load(path) for path in args.merge]
    except lab_demos.DemoFileError as e:
        p.error(str(e))
    started = time.perf_counter()
    command = "python -m hiker_jax.dagger " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    arrays = label_rollouts(policy, subtasks, args.episodes, args.noise, args.seed, nthread=args.nthread,
                            command=command, start_bank=bank)
    info = json.loads(str(arrays["meta_json"]))["dagger"]
    if first:
        arrays = merge(first, arrays)
    lab_demos.save(args.out, arrays)
    print(f"{args.out}: {arrays['obs'].shape[0]} rows ({len(first)} files first); learner success "
          + ", ".join(f"{s}: {100 * v:.0f}%" for s, v in info["learner_success"].items())
          + "; label MSE per action dim " + str(info["label_mse"])
          + f"; {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
