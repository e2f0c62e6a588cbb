"""Throughput of the seed's closed-form surrogate `tj.paper_surrogate` (gaits/s).

`paper_surrogate` needs no quadrature: bilinear forms of the Fourier coefficients. Timed
under `jax.jit` on 10^6 gaits: the benchmark set of 10^5 gaits repeated 10 times (the cost
does not depend on the values). Correctness first: the batched result equals the surrogate
of single gaits evaluated one by one, and the closed form agrees with the full simulation
(`"oseen-linear"`) in the regime where it is valid (`delta, eps -> 0`).

    python benchmarks/bench_surrogate.py [--batch 1000000]
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import RADIUS, RESULTS, baseline, benchmark_gaits, best_time, fmt_ratio, ratio, take, write_json  # noqa: E402


def check(gaits):
    """Worst relative difference of the batched surrogate to single-gait evaluations, and of
    the surrogate's mean speed to the simulated one for a small gait at small delta."""
    robot = tj.Robot(RADIUS, "rpy")
    batched = jax.jit(lambda g: tj.paper_surrogate(g, robot))(gaits)
    worst = 0.0
    for i in range(4):
        one = tj.paper_surrogate(take(gaits, i), robot)
        for a, b in ((batched.velocity[i], one.velocity), (batched.omega[i], one.omega)):
            worst = max(worst, float(jnp.max(jnp.abs(a - b)) / jnp.max(jnp.abs(b))))
    small = take(gaits, 0)
    small = tj.Gait(small.mean, 0.05 * small.cos, 0.05 * small.sin)  # eps = 0.01
    lin = tj.Robot.from_delta(1e-3, "oseen-linear")
    sim = tj.period_summary(small, lin)
    sur = tj.paper_surrogate(small, lin)
    speed = abs(float(sur.speed) / float(sim.mean.speed) - 1.0)
    return worst, speed


def main(argv=None, base=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=1_000_000)
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    base = base if base is not None else baseline()
    pool = benchmark_gaits(min(args.batch, 100_000))
    reps = -(-args.batch // pool.mean.shape[0])
    gaits = jax.tree_util.tree_map(lambda x: jnp.tile(x, (reps,) + (1,) * (x.ndim - 1))[: args.batch], pool)
    worst, speed = check(take(pool, slice(0, 16)))
    robot = tj.Robot(RADIUS, "rpy")
    fn = jax.jit(lambda g: tj.paper_surrogate(g, robot))
    t = best_time(fn, gaits, repeats=5)
    rate = args.batch / t
    r = dict(batch=args.batch, rate=rate, vs_scipy=ratio(rate, "rpy", base), batched_vs_single=worst,
             speed_vs_simulation_eps_0_01_delta_1e_3=speed)
    print(f"paper_surrogate: batched vs single {worst:.1e}; speed vs full simulation "
          f"(oseen-linear, eps 0.01, delta 1e-3) rel. diff {speed:.1e}")
    print(f"{'batch':>8s} {'gaits/s':>10s} {'vs scipy (rpy)':>15s}")
    print(f"{args.batch:8d} {rate:10.3g} {fmt_ratio(r['vs_scipy']):>15s}")
    write_json(args.out, "bench_surrogate.json", r)
    return r


if __name__ == "__main__":
    main()
