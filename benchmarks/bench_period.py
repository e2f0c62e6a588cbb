"""Throughput and accuracy of the per-period map `tj.net_motion`, per model and batch size.

For each model, the benchmark gait set (`_common.py`: H = 2, peak side amplitude 0.2,
R = 0.1) is first checked: the error of the default quadrature (`N = default_nodes(H)`,
96 for H = 2) against a tight `N = 1024` reference on the first 10^4 gaits. Then the map
is timed under `jax.jit` (the way it runs inside a user's jitted sweep or optimiser; the
run-time node checks are on) for batches of 1, 100, 10^4 and 10^5 gaits: best of several
blocked calls after compilation. Extra rows: the eager call at 10^4 (which certifies
every gait with `trijax.validate` meanwhile and refines where its estimate asks; a concrete
batch is split over one host thread per core), the same without validation and refinement, `N = 48` (only claimed where it meets 1e-9 on
the same 10^4 gaits), and the batch split over 2 CPU devices (`shard_map`, in a fresh
process with `--xla_force_host_platform_device_count=2`).

    python benchmarks/bench_period.py [--models rpy,...] [--batches 1,100,10000,100000]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import (  # noqa: E402
    RADIUS, RESULTS, baseline, benchmark_gaits, best_time, check_valid, fmt_ratio, ratio,
    relative_error, take, write_json,
)

MODELS = ("stokes", "oseen-linear", "oseen", "rpy")
BATCHES = (1, 100, 10_000, 100_000)
ACCURACY_GAITS = 10_000
REFERENCE_NODES = 1024
TARGET_ACCURACY = 1e-9


def _timed(batch):
    return dict(repeats=3 if batch >= 100_000 else 5, min_time=0.2 if batch <= 100 else 0.0)


def jitted(robot, nodes=None):
    return jax.jit(lambda g: tj.net_motion(g, robot, nodes=nodes))


def accuracy(gait, robot, nodes=None):
    ref = np.asarray(jitted(robot, REFERENCE_NODES)(gait))
    return float(relative_error(np.asarray(jitted(robot, nodes)(gait)), ref).max())


def two_device_rate(batch, harmonics):
    """gait-periods/s of the RPY map split over 2 CPU devices, measured in a fresh process."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    code = (
        "import sys, json; sys.path.insert(0, %r)\n"
        "import jax, trijax as tj\n"
        "from _common import benchmark_gaits, best_time, RADIUS\n"
        "assert len(jax.devices()) == 2\n"
        "g, n = tj.shard_gaits(benchmark_gaits(%d, %d))\n"
        "f = jax.jit(lambda g: tj.net_motion(g, tj.Robot(RADIUS, 'rpy')))\n"
        "t = best_time(f, g, repeats=5)\n"
        "print(json.dumps(dict(rate=n / t, shards=len(f(g).addressable_shards))))\n"
    ) % (os.path.dirname(os.path.abspath(__file__)), batch, harmonics)
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    if run.returncode:
        raise RuntimeError(run.stderr[-2000:])
    return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv=None, base=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--batches", default=",".join(map(str, BATCHES)))
    p.add_argument("--harmonics", type=int, default=2)
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    models = args.models.split(",")
    batches = [int(b) for b in args.batches.split(",")]
    base = base if base is not None else baseline()
    gaits = benchmark_gaits(max(batches + [ACCURACY_GAITS]), args.harmonics)
    acc_set = take(gaits, slice(0, ACCURACY_GAITS))
    check_valid(acc_set, tj.Robot(RADIUS, "rpy"))
    nodes = tj.default_nodes(args.harmonics)
    rows = []
    print(f"per-period map tj.net_motion under jax.jit: H={args.harmonics}, N={nodes}, R={RADIUS}, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'model':13s} {'variant':24s} {'batch':>7s} {'gait-periods/s':>15s} {'vs scipy':>9s} "
          f"{'max rel. err vs N=1024':>23s}")

    def row(model, variant, batch, rate, err, **extra):
        r = dict(model=model, variant=variant, batch=batch, rate=rate, vs_scipy=ratio(rate, model, base),
                 max_rel_err=err, **extra)
        rows.append(r)
        print(f"{model:13s} {variant:24s} {batch:7d} {rate:15.3g} {fmt_ratio(r['vs_scipy']):>9s} {err:23.1e}",
              flush=True)

    for model in models:
        robot = tj.Robot(RADIUS, model)
        if model in ("oseen", "oseen-linear"):
            check_valid(take(acc_set, slice(0, 256)), robot)  # definiteness (sampled, slow)
        err = accuracy(acc_set, robot)
        fn = jitted(robot)
        for b in batches:
            g = take(gaits, slice(0, b)) if b > 1 else take(gaits, 0)
            t = best_time(fn, g, **_timed(b))
            row(model, f"default N={nodes}", b, b / t, err)
        if model == "rpy" and 10_000 in batches:
            g = take(gaits, slice(0, 10_000))
            t = best_time(lambda g: tj.net_motion(g, robot), g, repeats=2)  # warm-up compiles
            row(model, "eager (validates)", 10_000, 10_000 / t, err)
            t = best_time(lambda g: tj.net_motion(g, robot, validate=False, refine=False), g, repeats=5)
            row(model, "eager, refine=False, validate=False", 10_000, 10_000 / t, err)
            for small in (48, 64):
                e = accuracy(acc_set, robot, small)
                if e < TARGET_ACCURACY:
                    t = best_time(jitted(robot, small), g, repeats=5)
                    row(model, f"N={small} (meets 1e-9)", 10_000, 10_000 / t, e)
                else:
                    print(f"{model:13s} N={small} misses 1e-9 on this set ({e:.1e}): not timed")
            try:
                two = two_device_rate(10_000, args.harmonics)
                row(model, f"2 CPU devices ({two['shards']} shards)", 10_000, two["rate"], err)
            except Exception as e:  # report, do not hide, a failure of the sharded path
                print(f"2-device run failed: {e}")
    write_json(args.out, "bench_period.json", dict(harmonics=args.harmonics, nodes=nodes, rows=rows))
    return rows


if __name__ == "__main__":
    main()
