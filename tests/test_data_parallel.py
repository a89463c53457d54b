"""Data parallel over 2 (fake CPU) devices gives the same numbers as 1 device, and its
checkpoint (worlds sharded over both) loads as a policy in a 1-device process.

XLA_FLAGS=--xla_force_host_platform_device_count=2 must be set before jax initialises,
so the comparison runs in a subprocess; the rest of the suite keeps one device.
"""
import json
import os
import subprocess
import sys
import textwrap

import jax
import numpy as np

from hiker_jax import policy_io

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SCRIPT = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    sys.path.insert(0, "tests")
    from toy_env import small_config, toy_setup
    from hiker_jax.rl import actor_critic, parallel
    from hiker_jax.rl.trainer import make_trainer
    from hiker_jax import checkpoint
    from hiker_jax.rl import loop

    assert jax.device_count() == 2, jax.devices()
    env, demos = toy_setup()
    config = small_config("skill1_mlp", hidden=(16,))
    agent = actor_critic.build(config, env.observation_size, env.action_size, 4)
    trainer = make_trainer(config, env, agent, config.num_envs, use_demos=True)
    out = {}
    for n in (1, 2):
        mesh = parallel.make_mesh(jax.devices()[:n])
        init, iteration, _ = parallel.compile_trainer(trainer, mesh)
        state = init(jax.random.PRNGKey(0))
        if n == 2:  # the worlds really are split across the two devices
            leaf = state.env_state.obs
            assert len(leaf.sharding.device_set) == 2 and leaf.addressable_shards[0].data.shape[0] == 2
        d = parallel.put_replicated(demos.as_jax(), mesh)
        for _ in range(2):
            state, metrics = iteration(state, d)
        leaves = jax.tree.leaves(jax.device_get((state.params, state.net_state, state.disc_params,
                                                  state.obs_stats, state.env_state.obs)))
        if n == 2:
            loop.save_config(config, sys.argv[1]); checkpoint.Checkpointer(sys.argv[1]).save(2, state)
            policy = (state.params["actor"], state.params["log_std"], state.net_state["actor"], state.obs_stats)
            out["policy"] = [np.asarray(x, np.float64).ravel().tolist() for x in jax.tree.leaves(jax.device_get(policy))]
        out[n] = {"leaves": [np.asarray(x, np.float64).ravel().tolist() for x in leaves],
                  "loss": float(metrics["loss"]), "reward": float(metrics["reward_extrinsic"])}
    print("RESULT" + json.dumps(out))
""")


def test_two_devices_equal_one_device(tmp_path):
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2".strip()
    env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=400)
    assert r.returncode == 0, r.stderr[-3000:]
    line = [l for l in r.stdout.splitlines() if l.startswith("RESULT")][0]
    out = json.loads(line[len("RESULT"):])
    one, two = out["1"], out["2"]
    assert len(one["leaves"]) == len(two["leaves"])
    for a, b in zip(one["leaves"], two["leaves"]):
        assert len(a) == len(b)
        diff = max((abs(x - y) - 1e-4 * abs(x) for x, y in zip(a, b)), default=0.0)
        assert diff <= 1e-5, diff
    assert abs(one["loss"] - two["loss"]) <= 1e-4 * max(1.0, abs(one["loss"]))
    assert abs(one["reward"] - two["reward"]) <= 1e-5
    # Here one device: orbax alone would rebuild the 2-device shardings ("Topology mismatch").
    policy = policy_io.load_policy(str(tmp_path))
    loaded = [np.asarray(x, np.float64).ravel().tolist() for x in jax.tree.leaves(
        (policy.actor_params, policy.log_std, policy.actor_state, policy.obs_stats))]
    assert policy.step == 2 and loaded == out["policy"] and len(loaded) > 4
