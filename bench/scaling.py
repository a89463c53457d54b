"""Benchmark: data-parallel scaling of the training iteration over the GPUs of one host.

For each device count N of --devices (capped at jax.local_device_count()), a mesh of the
first N local devices (hiker_jax.rl.parallel: worlds split, everything else replicated)
runs the jitted training iteration of --config, timed as bench/train.py times it: one
iteration to compile (excluded, reported), then --iterations iterations with the metrics
fetched every iteration, as the training loop does. Two modes, all in one process on the
same machine:

  weak    worlds per device fixed (--worlds-per-device): N x W worlds on N devices;
          efficiency = throughput_N / (N x throughput_1)
  strong  total worlds fixed (--total-worlds) on every N;
          efficiency = speedup / N = throughput_N / (N x throughput_1)

(the same formula: in both, the 1-device run of the mode is the reference). Throughput
is env steps (decisions of all worlds) per second. --time-to-success additionally
trains each set-up from scratch until the windowed mean training success
(success_window/mean, as hiker_jax.rl.loop logs it) reaches --target or --max-minutes
pass, and reports the wall time and env steps (the throughput run compiled the same
program just before, so the wall time is training only).
Prints a table with the card (jax.devices()[0].device_kind); --json writes the rows
after every run, so a cut run keeps what it measured.

    python bench/scaling.py --config skill1 --devices 1 2 4 8 --json out/scaling.json   # multi-GPU host
    python bench/scaling.py --devices 1 --json out/scaling_1gpu.json                     # one-GPU baseline
    XLA_FLAGS=--xla_force_host_platform_device_count=2 \\
      python bench/scaling.py --devices 1 2 --iterations 2 --worlds-per-device 4 --total-worlds 8   # CPU smoke

On CPU, fake devices (XLA_FLAGS above) share the same cores, and the C MuJoCo backend
steps all worlds in one host callback, so CPU numbers check the code path only; they are
not a scaling measurement.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from hiker_jax import configs  # noqa: E402
from hiker_jax.rl import actor_critic, parallel  # noqa: E402
from hiker_jax.rl.loop import EpisodeWindow, _scalars, load_lab_demos, make_lab_env  # noqa: E402
from hiker_jax.rl.trainer import make_trainer  # noqa: E402


def _accelerator() -> bool:
    return jax.default_backend() != "cpu"


def _demos(config, env):
    """The chain's demonstration file, else bench/train.py's synthetic stand-in (same
    sizes; the content does not matter for speed)."""
    try:
        return load_lab_demos(config), "file " + config.demos
    except FileNotFoundError:
        import importlib.util

        spec = importlib.util.spec_from_file_location(
            "bench_train", os.path.join(os.path.dirname(os.path.abspath(__file__)), "train.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module._demos(config, env)


def _setup(config, env, demos, num_envs: int, n_devices: int):
    """The training run's set-up (learning-rate schedules over the config's
    total_env_steps, as the loop builds them), so the throughput and the time-to-success
    runs of one set-up share one compiled program."""
    config = dataclasses.replace(config, num_envs=num_envs)
    total_iterations = configs.total_iterations(config, num_envs)
    configs.check_batch(config, num_envs, n_devices)
    mesh = parallel.make_mesh(jax.local_devices()[:n_devices])
    agent = actor_critic.build(config, env.observation_size, env.action_size, total_iterations=total_iterations)
    trainer = make_trainer(config, env, agent, num_envs, use_demos=demos is not None)
    init, iteration, _ = parallel.compile_trainer(trainer, mesh)
    demos_device = parallel.put_replicated(demos.as_jax(), mesh) if demos is not None else None
    return config, mesh, trainer, init, iteration, demos_device


def measure_throughput(config, env, demos, num_envs: int, n_devices: int, iterations: int,
                       warmup: int) -> dict:
    config, mesh, trainer, init, iteration, demos_device = _setup(config, env, demos, num_envs, n_devices)
    t0 = time.perf_counter()
    state = init(jax.random.PRNGKey(config.seed))
    state, metrics = iteration(state, demos_device)  # compiles
    jax.device_get(metrics)
    compile_s = time.perf_counter() - t0
    for _ in range(warmup):
        state, metrics = iteration(state, demos_device)
        jax.device_get(metrics)
    t0 = time.perf_counter()
    for _ in range(iterations):
        state, metrics = iteration(state, demos_device)
        jax.device_get(metrics)  # the training loop fetches metrics every iteration
    jax.block_until_ready(state)
    seconds = time.perf_counter() - t0
    leaf = state.env_state.obs
    per_device = leaf.addressable_shards[0].data.shape[0]
    split = len(leaf.sharding.device_set)
    del state
    steps = iterations * trainer.steps_per_iteration
    return {"steps_per_s": steps / seconds, "seconds": seconds, "env_steps": steps,
            "compile_s": compile_s, "worlds_per_device": per_device, "devices_holding_worlds": split}


def measure_time_to_success(config, env, demos, num_envs: int, n_devices: int, target: float,
                            max_minutes: float) -> dict:
    """Train from scratch (the config's seed) until success_window/mean >= target, checked
    every log interval as the loop logs it; no checkpoints."""
    per_iteration = num_envs * config.unroll_length
    total_iterations = configs.total_iterations(config, num_envs)
    config, mesh, trainer, init, iteration, demos_device = _setup(config, env, demos, num_envs, n_devices)
    started = time.perf_counter()
    state = init(jax.random.PRNGKey(config.seed))
    if config.bc_pretrain_steps > 0 and demos_device is not None:
        state, _ = parallel.compile_pretrain(trainer, mesh)(state, demos_device)
    cap = getattr(env, "max_steps", 0) or 0
    window = EpisodeWindow(cap)
    sums, count, success, first_s, reached = {}, 0, float("nan"), None, False
    curve = []
    it = 0
    for it in range(1, total_iterations + 1):
        state, metrics = iteration(state, demos_device)
        metrics = jax.device_get(metrics)
        if first_s is None:
            first_s = time.perf_counter() - started
        for key, value in metrics.items():
            sums[key] = sums.get(key, 0.0) + np.asarray(value, np.float64)
        count += 1
        elapsed = time.perf_counter() - started
        if it % config.log_every_iterations == 0:
            scalars = _scalars(config, sums, count, window, it * config.unroll_length)
            sums, count = {}, 0
            success = scalars["success_window/mean"]
            curve.append((it * per_iteration, round(elapsed, 2), success))
            if np.isfinite(success) and success >= target:
                reached = True
                break
        if elapsed > 60.0 * max_minutes:
            break
    del state
    return {"reached": reached, "target": target, "wall_s": time.perf_counter() - started,
            "first_iteration_s": first_s, "env_steps": it * per_iteration, "iterations": it,
            "last_success_window": success, "curve": curve}


def _rows_with_efficiency(rows: list[dict]) -> None:
    for mode in ("weak", "strong"):
        mine = [r for r in rows if r["mode"] == mode]
        base = next((r for r in mine if r["devices"] == 1), None)
        for r in mine:
            if base is not None:
                r["speedup"] = r["steps_per_s"] / base["steps_per_s"]
                r["efficiency"] = r["speedup"] / r["devices"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default="skill1")
    p.add_argument("--devices", type=int, nargs="+", default=[1, 2, 4, 8],
                   help="device counts to try (each capped at jax.local_device_count())")
    p.add_argument("--modes", nargs="+", default=["weak", "strong"], choices=("weak", "strong"))
    p.add_argument("--worlds-per-device", type=int, default=None,
                   help="weak scaling: worlds per device (default 2048 on an accelerator, 8 on CPU)")
    p.add_argument("--total-worlds", type=int, default=None,
                   help="strong scaling: worlds in total on every device count (default "
                        "8192 on an accelerator, 8 on CPU)")
    p.add_argument("--iterations", type=int, default=10, help="timed iterations")
    p.add_argument("--warmup", type=int, default=1, help="untimed iterations after the compiling one")
    p.add_argument("--backend", default="auto", choices=configs.BACKENDS,
                   help="auto: mjx on an accelerator, mujoco (C MuJoCo) on CPU")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="config overrides, e.g. unroll_length=10 num_minibatches=4")
    p.add_argument("--time-to-success", action="store_true",
                   help="also train every set-up until the windowed success reaches --target (long)")
    p.add_argument("--target", type=float, default=0.9)
    p.add_argument("--max-minutes", type=float, default=60.0, help="per time-to-success run")
    p.add_argument("--json", help="write the results here (after every run)")
    args = p.parse_args(argv)

    accel = _accelerator()
    wpd = args.worlds_per_device or (2048 if accel else 8)
    total = args.total_worlds or (8192 if accel else 8)
    overrides = dict(configs.parse_override(a) for a in args.set)
    overrides["backend"] = args.backend if args.backend != "auto" else ("mjx" if accel else "mujoco")
    config = configs.with_overrides(configs.get(args.config), overrides)
    available = jax.local_device_count()
    counts = sorted({min(n, available) for n in args.devices})
    if 1 not in counts:
        counts = [1] + counts  # the reference of the efficiency
    skipped = sorted({n for n in args.devices if n > available})

    env = make_lab_env(config)
    uses_demos = config.bc_strength > 0 or config.gail_strength > 0
    demos, demo_source = _demos(config, env) if uses_demos else (None, "none")

    card = str(jax.devices()[0].device_kind)
    results = {"config": config.name, "backend": config.backend, "card": card,
               "platform": jax.default_backend(), "local_devices": available,
               "process_count": jax.process_count(), "skipped_device_counts": skipped,
               "unroll_length": config.unroll_length, "num_minibatches": config.num_minibatches,
               "num_epochs": config.num_epochs, "iterations": args.iterations, "warmup": args.warmup,
               "worlds_per_device": wpd, "total_worlds": total, "overrides": args.set,
               "demos": demo_source, "jax": jax.__version__, "host": platform.node(),
               "xla_flags": os.environ.get("XLA_FLAGS", ""), "rows": []}
    if not accel:
        results["note"] = ("CPU: fake devices share the same cores; checks the code path, "
                           "not a scaling measurement")
    rows = results["rows"]

    def save():
        _rows_with_efficiency(rows)
        if args.json:
            os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
            with open(args.json, "w") as f:
                json.dump(results, f, indent=2)

    print(f"{config.name} on {available} x {card} ({config.backend}); device counts {counts}"
          + (f" (not available here: {skipped})" if skipped else ""), flush=True)
    for mode in args.modes:
        for n in counts:
            worlds = n * wpd if mode == "weak" else total
            row = {"mode": mode, "devices": n, "worlds": worlds}
            try:
                row.update(measure_throughput(config, env, demos, worlds, n, args.iterations, args.warmup))
                print(f"  {mode:6s} {n} device(s), {worlds} worlds: {row['steps_per_s']:,.0f} env steps/s "
                      f"(compile {row['compile_s']:.1f} s)", flush=True)
                if args.time_to_success:
                    row["time_to_success"] = measure_time_to_success(
                        config, env, demos, worlds, n, args.target, args.max_minutes)
                    t = row["time_to_success"]
                    print(f"         to {args.target:.0%} success: "
                          f"{'%.0f s' % t['wall_s'] if t['reached'] else 'not reached in %.0f s' % t['wall_s']}"
                          f", {t['env_steps']:,} env steps", flush=True)
            except (configs.ConfigError, RuntimeError, MemoryError) as e:  # e.g. out of memory
                row["error"] = f"{type(e).__name__}: {str(e).splitlines()[0][:300]}"
                print(f"  {mode:6s} {n} device(s), {worlds} worlds: FAILED {row['error']}", flush=True)
            rows.append(row)
            save()

    print(f"\n{config.name}: {card} ({config.backend}), {config.unroll_length} steps x "
          f"{config.num_minibatches} minibatches x {config.num_epochs} epochs, {args.iterations} timed iterations")
    header = f"{'mode':6s} {'devices':>7s} {'worlds':>7s} {'env steps/s':>13s} {'speedup':>8s} {'efficiency':>10s} {'compile s':>9s}"
    if args.time_to_success:
        header += f" {'to %d%% s' % round(100 * args.target):>9s}"
    print(header)
    for r in rows:
        if "error" in r:
            print(f"{r['mode']:6s} {r['devices']:7d} {r['worlds']:7d}   {r['error']}")
            continue
        line = (f"{r['mode']:6s} {r['devices']:7d} {r['worlds']:7d} {r['steps_per_s']:13.1f} "
                f"{r.get('speedup', float('nan')):8.2f} {r.get('efficiency', float('nan')):10.1%} "
                f"{r['compile_s']:9.1f}")
        if "time_to_success" in r:
            t = r["time_to_success"]
            line += f" {t['wall_s'] if t['reached'] else float('nan'):9.0f}"
        print(line)
    print("efficiency = throughput_N / (N x throughput_1); targets (weak): >= 90 % on 2 GPUs, >= 80 % on 8")
    if not accel:
        print("CPU fake devices: the code path only, not a scaling measurement")
    save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
