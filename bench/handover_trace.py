"""Diagnostic: how a HIKER hierarchy fails case 7 (planner mean): per failed episode
where it stopped, the weights executed there, button, vial, rack, grip and how far the
hand went; then stops per manipulation and when the vial left the rack.

    python bench/handover_trace.py --noise 2.0 --episodes 400 [--backend mjx] [--case 1] [--evaluate-scenes]
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from envs.lab import tasks  # noqa: E402
from hiker_jax import evaluation, hierarchy  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default=None, help="default: the shipped HIKER")
    p.add_argument("--noise", type=float, default=0.5)
    p.add_argument("--case", type=int, default=7)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", choices=("mujoco", "mjx"), default="mujoco")
    p.add_argument("--evaluate-scenes", action="store_true", help="evaluate.py's scenes of the cell, not our own")
    a = p.parse_args(argv)
    h = evaluation.load_method("hiker", a.checkpoint)
    lab = hierarchy.make_long_horizon_env((a.case,), noise_cm=a.noise, backend=a.backend)
    env = hierarchy.MixedSkillEnv(lab, h.skills, h.mixing)
    facts = jax.vmap(lambda s: tasks.facts(lab.scene, lab.thresholds, s.pipeline_state.physics.view))
    predicates = jax.vmap(lambda f: tasks.predicates(lab.scene, lab.thresholds, f))
    from_home = lambda st, f: jnp.linalg.norm(f.grip - st.pipeline_state.episode.start, axis=-1)  # noqa: E731

    def run(keys):
        def body(c, _):
            st, done, success, at, weights, lost_at, far = c
            out = h.planner.mean(st.obs)
            nxt = jax.vmap(env.step)(st, out)
            live = ~done
            st = evaluation.where_worlds(done, st, nxt)
            here = live[:, None] & jax.nn.one_hot(st.info["subtask"] - 1, 7, dtype=bool)
            w = hierarchy.executed_weights(h.mixing, out)
            f = facts(st)
            # the pointer when the vial first left the rack past Pick & Insert
            lost = live & (st.info["subtask"] >= 6) & ~predicates(f)["vial_in_rack"] & (lost_at == 0)
            return (st, done | (nxt.done > 0), success | (live & (nxt.metrics["success"] > 0)), at + here,
                    weights + here[..., None] * w[:, None], jnp.where(lost, st.info["subtask"], lost_at),
                    jnp.maximum(far, from_home(st, f))), None
        n = keys.shape[0]
        c0 = (jax.vmap(env.reset)(keys), jnp.zeros(n, bool), jnp.zeros(n, bool), jnp.zeros((n, 7)), jnp.zeros((n, 7, 2)),
              jnp.zeros(n, jnp.int32), jnp.zeros(n))
        (st, _, success, at, weights, lost_at, far), _ = jax.lax.scan(body, c0, None, length=lab.max_steps)
        f = facts(st)
        pr, home = predicates(f), from_home(st, f)
        return (success, st.info["subtask"], at, weights, st.pipeline_state.episode.activated > 0, pr["vial_in_rack"],
                pr["push_remaining"], home, lost_at, far)

    keys = (evaluation.episode_keys(a.seed, [a.case], a.noise, a.episodes)[0] if a.evaluate_scenes
            else jax.random.split(jax.random.PRNGKey(a.seed), a.episodes))
    success, stop, at, weights, pressed, vial, remaining, home, lost_at, far = jax.device_get(jax.jit(run)(keys))
    print(f"{a.episodes} episodes ({a.backend}, {a.noise} cm), success {100 * success.mean():.1f} %")
    for i in np.flatnonzero(~success):
        m = stop[i] - 1
        print(f"episode {i}: at {stop[i]} for {at[i, m]:.0f} steps, weights {np.round(weights[i, m] / max(at[i, m], 1), 2)}"
              f", pressed {pressed[i]}, vial in rack {vial[i]}, push left {remaining[i]:.3f}, grip {home[i]:.2f} m from home (at most {far[i]:.2f})")
    print("stops at 1..7:", [int(np.sum(~success & (stop == k))) for k in range(1, 8)], "; hand went > 1 / 3 m from"
          f" home in {np.sum(~success & (far > 1))} / {np.sum(~success & (far > 3))} failures, {np.sum(success & (far > 1))} successes")
    b = ~success & (stop == 7)
    print(f"of the {b.sum()} stopped at Press Button: pressed, vial out of the rack {np.sum(b & pressed & ~vial)}")
    for name, g in (("successes", success), ("stopped at Press Button", b)):
        print(f"{name}: vial left the rack: during Push {np.sum(g & (lost_at == 6))}, after Push "
              f"{np.sum(g & (lost_at == 7))}, never {np.sum(g & (lost_at == 0))} of {g.sum()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
