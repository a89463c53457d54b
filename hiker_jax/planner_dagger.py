"""DAgger for the planner: the states a hierarchy visits, labelled by the return-aware oracle.

A planner fit by BC on the expert's switches (envs/lab/data/planner.npz) or refit by PPO
picks the wrong skill in states the expert never shows it (measured, RESULTS.md: cases 6
and 7 fail at manipulation 1 and at the Pick & Drop -> Rotate Open handover), while the
return-aware oracle (hiker_jax/oracle.py) over the same skills succeeds. DAgger (Ross et
al., 2011): roll the hierarchy out by its planner's mean (or, for a share of the episodes,
by the oracle: --oracle-fraction), label every state S it reached with the oracle's
choice, train the planner by BC on the union and repeat.

    python -m hiker_jax.planner_dagger --checkpoint DIR --episodes 40 --seed 21 \
        --out runs/pd/d1.npz [--with runs/pd/d0.npz ...]       (experiments/planner_dagger.sh)
    python train.py --config planner --set demos=runs/pd/d1.npz bc_pretrain_steps=20000 ...

The output is a long-horizon envs/lab/demos.py file (kind "cases"): `manip` is the
oracle's label (load_planner_demos turns it into the planner's BC target, its chain),
`subtask` the pointer, `actions` the mixed action executed. The oracle reads privileged
state at training time only; the planner it trains acts on S (and, with planner_memory,
its previous weights) alone.
"""
from __future__ import annotations

import json
import shlex
import sys
import time
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from hiker_jax import evaluation, hierarchy, oracle


def make_labelled_rollout(lab, mixed: hierarchy.MixedSkillEnv, planner, steps: Optional[int] = None,
                          planner_memory: bool = False, handover_timeout: int = 0):
    """run(keys (n, 2), case () int32, oracle_driven (n,) bool) -> dict, jitted: n episodes
    of `case` to the cap (every world frozen from the step it ends), each driven by the
    planner's mean or, where oracle_driven, by the oracle's outputs (planner_memory: it
    also reads the weights the previous step executed); per step t (time-major,
    zero past an episode's end): obs (T, n, D), label (T, n) the oracle's manipulation,
    pointer (T, n), action (T, n, 4) the mixed action executed, agree (T, n) the planner's
    larger output is the label's chain, valid (T, n); and success (n,), length (n,).
    handover_timeout: oracle.return_aware_labeller's timeout_steps (0: wait for the return)."""
    steps = lab.max_steps if steps is None else int(steps)
    labeller = oracle.return_aware_labeller(lab, handover_timeout)
    step = jax.vmap(mixed.step)

    def run(keys, case, oracle_driven):
        state = jax.vmap(lambda k: lab.reset_to(k, case=case))(keys)
        memory = labeller.init(state)
        n = keys.shape[0]
        previous = hierarchy.initial_weights((n,), 2)
        rec = dict(obs=jnp.zeros((steps, n, lab.observation_size), jnp.float32),
                   action=jnp.zeros((steps, n, 4), jnp.float32), label=jnp.zeros((steps, n), jnp.int32),
                   pointer=jnp.zeros((steps, n), jnp.int32), agree=jnp.zeros((steps, n), bool),
                   valid=jnp.zeros((steps, n), bool))
        carry0 = (jnp.int32(0), state, (memory, previous), jnp.zeros(n, bool), jnp.zeros(n, bool),
                  jnp.zeros(n, jnp.int32), rec)

        def cond(carry):
            return (carry[0] < steps) & ~jnp.all(carry[3])

        def body(carry):
            t, state, (memory, previous), done, success, length, rec = carry
            label, memory_next = labeller.label(state, memory)
            chain = hierarchy.chain_of(label)
            learner = planner.mean(hierarchy.planner_input(state.obs, previous) if planner_memory else state.obs)
            out = jnp.where(oracle_driven[:, None], oracle.chain_outputs(chain), learner)
            memory_next = (memory_next, hierarchy.executed_weights("hiker", out))
            nxt = step(state, out)
            live = ~done
            put = lambda buf, x: buf.at[t].set(jnp.where(live.reshape(live.shape + (1,) * (x.ndim - 1)), x, jnp.zeros_like(x)))
            rec = dict(obs=put(rec["obs"], state.obs), action=put(rec["action"], mixed.mixed_action(state.obs, out)),
                       label=put(rec["label"], label), pointer=put(rec["pointer"], state.info["subtask"]),
                       agree=put(rec["agree"], jnp.argmax(learner, axis=-1) + 1 == chain), valid=put(rec["valid"], live))
            state = evaluation.where_worlds(done, state, nxt)
            memories = evaluation.where_worlds(done, (memory, previous), memory_next)
            success = success | (live & (nxt.metrics["success"] > 0))
            length = length + live.astype(jnp.int32)
            return t + 1, state, memories, done | (nxt.done > 0), success, length, rec

        _, _, _, _, success, length, rec = jax.lax.while_loop(cond, body, carry0)
        return dict(rec, success=success, length=length)

    return jax.jit(run)


def label_hierarchy(h, cases: Sequence[int], episodes: int, noise_cm: float = 0.5, seed: int = 20,
                    oracle_fraction: float = 0.0, backend: str = "mujoco", obs_dtype: str = "float16",
                    command: str = "", progress=print, handover_timeout: int = 0) -> dict:
    """`episodes` long-horizon episodes per case of hierarchy `h` (policy_io.load_hierarchy;
    HIKER mixing), every state labelled by the oracle: the arrays of envs.lab.demos (kind
    "cases"), whose meta_json's "planner_dagger" gives per case the hierarchy's success on
    the planner-driven episodes and the planner's agreement with the labels."""
    from envs.lab import LabEnv
    from envs.lab import demos as lab_demos

    if h.mixing != "hiker":
        raise ValueError(f"the oracle labels HIKER's two chains; this hierarchy mixes {h.mixing!r}")
    if episodes < 1 or not 0.0 <= oracle_fraction <= 1.0:
        raise ValueError(f"episodes ({episodes}) must be >= 1 and oracle_fraction ({oracle_fraction}) in [0, 1]")
    cases = hierarchy.check_cases(cases)
    lab = LabEnv(case=cases[0], noise_cm=noise_cm, backend=backend)
    run = make_labelled_rollout(lab, hierarchy.MixedSkillEnv(lab, h.skills, "hiker"), h.planner, planner_memory=h.memory,
                                handover_timeout=handover_timeout)
    n_oracle = int(round(oracle_fraction * episodes))
    driven = jnp.arange(episodes) < n_oracle  # the first n_oracle episodes of each case
    rows, groups, stats = {}, [], {}
    for case in cases:
        t0 = time.perf_counter()
        key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), case), int(round(noise_cm * 100)))
        out = jax.device_get(run(jax.random.split(key, episodes), jnp.int32(case), driven))
        learner = ~np.asarray(driven)
        stats[str(case)] = dict(
            planner_success=float(out["success"][learner].mean()) if learner.any() else None,
            oracle_success=float(out["success"][~learner].mean()) if (~learner).any() else None,
            agreement=float(out["agree"][out["valid"]].mean()))
        for i in range(episodes):
            lab_demos.add_episode(rows, dict(out, manip=out["label"]), i)
            groups.append(case)
        progress(f"case {case}: {stats[str(case)]}  ({time.perf_counter() - t0:.0f} s)")
    meta = dict(kind="cases", groups=list(cases), episodes_per_group=episodes, noise_cm=noise_cm, seed=seed,
                backend=backend, command=command,
                planner_dagger=dict(planner=h.planner.source, step=int(h.planner.step), skills=[s.source for s in h.skills],
                                    planner_memory=h.memory,
                                    oracle_fraction=oracle_fraction, labeller="return_aware",
                                    handover_timeout=handover_timeout, cases=stats))
    return lab_demos.pack(rows, groups, obs_dtype, meta)


def main(argv: Optional[Sequence[str]] = None) -> int:
    from envs.lab import demos as lab_demos
    from hiker_jax import cli, dagger, policy_io

    p = cli.ArgumentParser(prog="python -m hiker_jax.planner_dagger", description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", default=None, help="the hierarchy's directory (default: the shipped HIKER)")
    p.add_argument("--cases", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7])
    p.add_argument("--episodes", type=int, default=30, help="episodes per case")
    p.add_argument("--noise", type=float, default=0.5, help="observation noise n in cm")
    p.add_argument("--seed", type=int, default=20, help="use one other than the evaluation scenes' (0, 1)")
    p.add_argument("--oracle-fraction", type=float, default=0.0,
                   help="share of each case's episodes driven by the oracle (DAgger's beta)")
    p.add_argument("--with", dest="merge", nargs="*", default=[], metavar="DEMOS",
                   help="long-horizon demo files whose rows come first (earlier rounds)")
    p.add_argument("--handover-timeout", type=int, default=0, metavar="STEPS",
                   help="the oracle hands over STEPS env steps after a manipulation is done even if the grip "
                        "is not back at the start (0: it waits for the return)")
    p.add_argument("--out", required=True, help="output .npz")
    args = p.parse_args(argv)
    if args.handover_timeout < 0:
        p.error(f"--handover-timeout must be >= 0, got {args.handover_timeout}")
    try:
        cases = hierarchy.check_cases(args.cases)
        h = evaluation.load_method("hiker", args.checkpoint)
        first = [lab_demos.load(path) for path in args.merge]
    except (ValueError, policy_io.PolicyLoadError) as e:
        p.error(str(e))
    if any(d.meta.get("kind") != "cases" for d in first):
        p.error("--with takes long-horizon demo files (kind 'cases') only")
    if args.noise < 0:
        p.error(f"--noise must be >= 0 cm, got {args.noise}")
    command = "python -m hiker_jax.planner_dagger " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    started = time.perf_counter()
    try:
        arrays = label_hierarchy(h, cases, args.episodes, args.noise, args.seed, args.oracle_fraction,
                                 command=command, handover_timeout=args.handover_timeout)
    except ValueError as e:
        p.error(str(e))
    if first:
        arrays = dagger.merge(first, arrays)
    lab_demos.save(args.out, arrays)
    info = json.loads(str(arrays["meta_json"]))["planner_dagger"]["cases"]
    print(f"{args.out}: {arrays['obs'].shape[0]} rows ({len(first)} files first); per case "
          + ", ".join(f"{c}: agree {100 * v['agreement']:.0f}%" for c, v in info.items())
          + f"; {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
