"""Forward + backward time of every network of the paper, and ratios to ROMAN's MLP 3 x 256.

For each network and batch size: jit(grad of mean(apply(params, x)^2) w.r.t. params),
warm-up calls excluded, median of --repeats timed calls (each ended by
block_until_ready). Grid updates (DyKAN's Algorithm 1, KAN's QR / pivoted-QR refits on
the batch) are timed as separate rows. Ratios are to the MLP 3 x 256 at the same batch,
measured in the same run.

    python bench/networks.py                                   # GPU: full table
    python bench/networks.py --batches 256 --repeats 3         # CPU smoke, seconds
    python bench/networks.py --json out/networks.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without install

from hiker_jax.nn import build  # noqa: E402
from hiker_jax.nn.dykan import IMPLS  # noqa: E402


def cases(impls):
    """(label, registry name, overrides) of every forward+backward row."""
    rows = [("mlp 3x256", "mlp", dict(hidden=(256, 256, 256))),
            ("mlp+dyt 3x256", "mlp_dyt", dict(hidden=(256, 256, 256)))]
    for width in (16, 64):
        for impl in impls:
            rows.append((f"dykan 3x{width} [{impl}]", "dykan", dict(hidden=(width,) * 3, impl=impl)))
    rows.append(("kan 3x16, frozen base (configs 1-3)", "kan_qr", dict(hidden=(16,) * 3)))
    rows.append(("kan 3x16, trainable base (config 4)", "kan_qr_trainbase", dict(hidden=(16,) * 3)))
    return rows


def update_cases(impls):
    """(label, registry name, overrides) of every grid-update row."""
    rows = [("dykan 3x16 update_grid (Algorithm 1)", "dykan", dict(hidden=(16,) * 3, impl=impls[0]))]
    rows.append(("kan 3x16 QR refit", "kan_qr", dict(hidden=(16,) * 3)))
    rows.append(("kan 3x16 pivoted-QR refit", "kan_qr_pivot", dict(hidden=(16,) * 3)))
    return rows


def time_call(fn, args, warmup, repeats):
    for _ in range(warmup):
        jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(1e3 * (time.perf_counter() - start))
    return statistics.median(times), min(times)


def fwd_bwd(net):
    def loss(params, state, x):
        return jnp.mean(net.module.apply({**state, "params": params}, x) ** 2)

    return jax.jit(jax.value_and_grad(loss))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", default="4096,65536", help="comma-separated batch sizes")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--in-features", type=int, default=52, help="input size (HIKER's state S in envs/lab: 52)")
    parser.add_argument("--out-features", type=int, default=4, help="output size (the skill's 4 actions)")
    parser.add_argument("--impls", default=",".join(IMPLS), help=f"DyKAN forward implementations, from {IMPLS}")
    parser.add_argument("--no-updates", action="store_true", help="skip the grid-update rows")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args(argv)
    batches = [int(b) for b in args.batches.split(",")]
    impls = [i.strip() for i in args.impls.split(",")]
    bad = [i for i in impls if i not in IMPLS]
    if bad:
        parser.error(f"unknown --impls {bad}; valid: {IMPLS}")

    device = jax.devices()[0]
    print(f"jax {jax.__version__} on {device.platform}: {device.device_kind} "
          f"(matmul precision: {jax.config.jax_default_matmul_precision or 'default'})")
    results = []
    rng = jax.random.PRNGKey(0)
    initialised = {}  # same module, same variables: init once (compiling init is not free)
    for batch in batches:
        x = 2.0 * jax.random.normal(jax.random.fold_in(rng, batch), (batch, args.in_features))
        rows = [(label, name, kw, "fwd+bwd") for label, name, kw in cases(impls)]
        if not args.no_updates:
            rows += [(label, name, kw, "update") for label, name, kw in update_cases(impls)]
        mlp_ms = None
        for label, name, overrides, kind in rows:
            net = build(name, args.out_features, **overrides)
            key = repr(net.module)
            if key not in initialised:
                initialised[key] = jax.jit(net.module.init)(rng, x[:8])
            variables = initialised[key]
            params = variables["params"]
            state = {k: v for k, v in variables.items() if k != "params"}
            if kind == "fwd+bwd":
                fn, fn_args = fwd_bwd(net), (params, state, x)
            else:
                fn, fn_args = jax.jit(net.update), (variables, jnp.int32(0), x)
            median, best = time_call(fn, fn_args, args.warmup, args.repeats)
            if name == "mlp" and kind == "fwd+bwd":
                mlp_ms = median
            results.append(dict(network=label, registry_name=name, kind=kind, batch=batch,
                                ms_median=median, ms_min=best,
                                ratio_to_mlp=median / mlp_ms if mlp_ms else None))
            print(f"  measured {label} {kind} batch {batch}: {median:.3f} ms", flush=True)

    header = f"{'network':40s} {'kind':8s} {'batch':>7s} {'ms (median)':>12s} {'ms (min)':>9s} {'x MLP 3x256':>12s}"
    print(header)
    print("-" * len(header))
    for r in results:
        ratio = f"{r['ratio_to_mlp']:.2f}" if r["ratio_to_mlp"] is not None else "-"
        print(f"{r['network']:40s} {r['kind']:8s} {r['batch']:7d} {r['ms_median']:12.3f} {r['ms_min']:9.3f} {ratio:>12s}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(dict(
            device=device.device_kind, platform=device.platform, jax=jax.__version__,
            in_features=args.in_features, out_features=args.out_features,
            repeats=args.repeats, warmup=args.warmup, results=results), indent=2))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
