"""Diagnostic: what a hierarchy executes in the long-horizon episodes it fails (C MuJoCo).

Plays N case-7 episodes of a HIKER hierarchy by its planner's mean and prints, for each
failed one, the manipulation it stopped at, the mean weights (skill 1, skill 2) executed
while the pointer was there, the button and rack state and the grip's distance from home, then how many stopped at
each manipulation and, of those at Press Button, how many had lost the vial from the rack.

    python bench/handover_trace.py --checkpoint runs/pd5/h1 --noise 0.5 --episodes 200
    python bench/handover_trace.py --noise 2.0 --episodes 400 --backend mjx   (on the GPU)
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
    p.add_argument("--checkpoint", default=None, help="the hierarchy's directory (default: the shipped HIKER)")
    p.add_argument("--noise", type=float, default=0.5)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", choices=("mujoco", "mjx"), default="mujoco")
    a = p.parse_args(argv)
    h = evaluation.load_method("hiker", a.checkpoint)
    lab = hierarchy.make_long_horizon_env((7,), noise_cm=a.noise, backend=a.backend)
    env = hierarchy.MixedSkillEnv(lab, h.skills, h.mixing)

    def run(keys):
        def body(c, _):
            st, done, success, at, weights, lost_at = c
            out = h.planner.mean(st.obs)
            nxt = jax.vmap(env.step)(st, out)
            live = ~done
            st = evaluation.where_worlds(done, st, nxt)
            here = live[:, None] & jax.nn.one_hot(st.info["subtask"] - 1, 7, dtype=bool)  # (n, 7)
            w = hierarchy.executed_weights(h.mixing, out)
            # the first step, past Pick & Insert, with the vial out of the rack: the pointer then
            in_rack = jax.vmap(lambda s: tasks.predicates(lab.scene, lab.thresholds, tasks.facts(
                lab.scene, lab.thresholds, s.pipeline_state.physics.view))["vial_in_rack"])(st)
            lost = live & (st.info["subtask"] >= 6) & ~in_rack & (lost_at == 0)
            return (st, done | (nxt.done > 0), success | (live & (nxt.metrics["success"] > 0)), at + here,
                    weights + here[..., None] * w[:, None], jnp.where(lost, st.info["subtask"], lost_at)), None
        n = keys.shape[0]
        c0 = (jax.vmap(env.reset)(keys), jnp.zeros(n, bool), jnp.zeros(n, bool), jnp.zeros((n, 7)), jnp.zeros((n, 7, 2)),
              jnp.zeros(n, jnp.int32))
        (st, _, success, at, weights, lost_at), _ = jax.lax.scan(body, c0, None, length=lab.max_steps)
        f = jax.vmap(lambda s: tasks.facts(lab.scene, lab.thresholds, s.pipeline_state.physics.view))(st)
        pr = jax.vmap(lambda x: tasks.predicates(lab.scene, lab.thresholds, x))(f)
        home = jnp.linalg.norm(f.grip - st.pipeline_state.episode.start, axis=-1)
        activated = st.pipeline_state.episode.activated > 0
        return success, st.info["subtask"], at, weights, activated, pr["vial_in_rack"], pr["push_remaining"], home, lost_at

    keys = jax.random.split(jax.random.PRNGKey(a.seed), a.episodes)
    success, stop, at, weights, activated, vial, remaining, home, lost_at = jax.device_get(jax.jit(run)(keys))
    print(f"{a.episodes} episodes ({a.backend}, {a.noise} cm), success {100 * success.mean():.1f} %")
    for i in np.flatnonzero(~success):
        m = stop[i] - 1
        print(f"episode {i}: stopped at {stop[i]} after {at[i, m]:.0f} steps there, weights executed "
              f"{np.round(weights[i, m] / max(at[i, m], 1), 2)}, button activated {activated[i]}, vial in rack {vial[i]}, "
              f"push remaining {remaining[i]:.3f}, grip {home[i]:.2f} m from home")
    failed = ~success
    print("stopped at manipulation 1..7:", [int(np.sum(failed & (stop == k))) for k in range(1, 8)])
    at_button = failed & (stop == 7)
    print(f"of the {at_button.sum()} stopped at Press Button: vial out of the rack {np.sum(at_button & ~vial)}, "
          f"button activated {np.sum(at_button & activated)}, both {np.sum(at_button & ~vial & activated)}")
    for name, group in (("successes", success), ("stopped at Press Button", at_button)):
        print(f"{name}: the vial first out of the rack during Push {np.sum(group & (lost_at == 6))}, "
              f"during Press Button {np.sum(group & (lost_at == 7))}, never {np.sum(group & (lost_at == 0))} of {group.sum()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
