"""Throughput and accuracy of the diffrax trajectory path over one period.

Two ways to integrate many gaits with diffrax (`Dopri8`, one period, the end pose only:
`samples_per_period=1`), both under `jax.jit`:

- `vmap(simulate)`: `jax.vmap` over `tj.simulate`, each gait with its own adaptive steps
  (under `vmap` the loop runs until the slowest gait is done);
- `simulate_batch`: `tj.simulate_batch`, the batch as one ODE system with one step
  sequence whose error norm is the worst gait's, so each gait meets the tolerance.

Each row first checks accuracy: the end pose against the tight per-period map
(`net_motion`, `N = 1024`) on the timed gaits; a tolerance is only called sufficient for
1e-9 where it meets it in this run. Default tolerances are `rtol = 1e-12`, `atol = 1e-13`;
the fast rows use `rtol = 3e-10`, `atol = 1e-14`.

    python benchmarks/bench_simulate.py [--models rpy,...] [--batches 1,100,10000,100000]
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import (  # noqa: E402
    RADIUS, RESULTS, baseline, benchmark_gaits, best_time, fmt_ratio, ratio, relative_error, take,
    write_json,
)

MODELS = ("stokes", "oseen-linear", "oseen", "rpy")
# With the worst-gait norm (chunks of 1024) these meet 1e-9 on the benchmark set up to 10^5
# gaits; the hardest are gaits whose net displacement or rotation nearly vanishes, where the
# relative error is set by absolute errors of ~1e-15 (hence atol below the default).
FAST_RTOL, FAST_ATOL = 3e-10, 1e-14


def vmapped(robot, rtol, atol):
    return jax.jit(jax.vmap(lambda g: tj.simulate(g, robot, 1, samples_per_period=1, rtol=rtol, atol=atol)))


def batched(robot, rtol, atol):
    return jax.jit(lambda g: tj.simulate_batch(g, robot, 1, samples_per_period=1, rtol=rtol, atol=atol))


def main(argv=None, base=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--batches", default="1,100,10000,100000")
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    base = base if base is not None else baseline()
    batches = [int(b) for b in args.batches.split(",")]
    gaits = benchmark_gaits(max(batches))
    rows = []
    print(f"diffrax path (Dopri8, one period), load average {os.getloadavg()[0]:.2f}")
    print(f"{'model':13s} {'path':16s} {'rtol/atol':>11s} {'batch':>7s} {'steps':>6s} {'gait-periods/s':>15s} "
          f"{'vs scipy':>9s} {'max rel. err':>13s}")

    def measure(model, path, make, rtol, atol, b):
        robot = tj.Robot(RADIUS, model)
        g = take(gaits, slice(0, b))
        ref = np.asarray(jax.jit(lambda g: tj.net_motion(g, robot, nodes=1024))(g))
        fn = make(robot, rtol, atol)
        traj = fn(g)
        err = float(relative_error(np.asarray(traj.poses[:, -1]), ref).max())
        t = best_time(fn, g, repeats=1 if b >= 100_000 else 3)
        r = dict(model=model, path=path, rtol=rtol, atol=atol, batch=b, steps=int(np.max(traj.steps)), rate=b / t,
                 vs_scipy=ratio(b / t, model, base), max_rel_err=err)
        rows.append(r)
        print(f"{model:13s} {path:16s} {rtol:5.0e}/{atol:5.0e} {b:7d} {r['steps']:6d} {b / t:15.3g} "
              f"{fmt_ratio(r['vs_scipy']):>9s} {err:13.1e}", flush=True)

    for model in args.models.split(","):
        if model == "rpy":
            for b in [b for b in batches if b <= 10_000]:
                measure(model, "vmap(simulate)", vmapped, 1e-12, 1e-13, b)
            for b in batches:
                measure(model, "simulate_batch", batched, FAST_RTOL, FAST_ATOL, b)
            if 10_000 in batches:
                measure(model, "simulate_batch", batched, 1e-12, 1e-13, 10_000)
        else:
            measure(model, "simulate_batch", batched, FAST_RTOL, FAST_ATOL, min(10_000, max(batches)))
    write_json(args.out, "bench_simulate.json", dict(rows=rows))
    return rows


if __name__ == "__main__":
    main()
