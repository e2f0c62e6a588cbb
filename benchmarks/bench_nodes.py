"""Fewer nodes where they are not needed: the fixed default against refinement per chunk.

Under `jit` the per-period map uses `default_nodes(H)` (96 at `H = 2`) and no refinement by
default. `refine=True` instead refines, inside the program, every chunk of 256 gaits that
holds a gait whose free estimate `|net(N) - net(N/2)|` asks for it (`needs_more_nodes`: the
translation's above 3e-7 of the translation, or the rotation's of the rotation), on
`REFINE_FACTOR` = 8 times the nodes; with it a smaller base node count could keep the
accuracy where the estimate is small and pay only where it is not. This script measures
that choice under `jax.jit`
(RPY, `R = 0.1`, `H = 2`), four settings: `N = 96` fixed (the default), `N = 96` refined,
`N = 64` fixed, `N = 64` refined.

**Correctness first**, per setting and gait set, the worst relative error
(`_common.relative_error`) against 2048 nodes:
- "amp 0.2": the benchmark gait set (10^4 gaits, peak side amplitude 0.2);
- "amp 0.4": 10^4 random valid gaits (`tj.random_gaits`, flat spectrum, amplitude 0.4,
  triangle margin 0.05), where the convergence table (README) needs 96 nodes;
- "near limit": eight gaits of the benchmark set's kind scaled to 0.999 of the largest
  amplitude validation accepts (`near_limit_gaits`).
Then the cost: the first call (compilation included) of the forward map and of the
gradient of `sum |dZ|^2` (batch 10^4), and their run times on the two large sets, best of
alternating rounds (every setting once per round; `_common.best_time` within a round).

    python benchmarks/bench_nodes.py [--batch 10000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import RADIUS, RESULTS, benchmark_gaits, best_time, relative_error, write_json  # noqa: E402

SETTINGS = {"96 fixed (default)": dict(nodes=96, refine=False), "96 refined": dict(nodes=96, refine=True),
            "64 fixed": dict(nodes=64, refine=False), "64 refined": dict(nodes=64, refine=True)}


def near_limit_gaits(robot, count=8):
    """`count` gaits of the benchmark set's kind, each oscillation scaled to 0.999 of the
    largest factor that `tj.is_valid` accepts (bisection): every one at the edge of
    validity, near contact or near a degenerate triangle, whichever its shape meets first."""
    raw = benchmark_gaits(count)
    lo, hi = np.ones(count), np.full(count, 20.0)
    assert np.all(np.asarray(tj.is_valid(raw, robot))) and not np.any(np.asarray(tj.is_valid(scaled(raw, hi), robot)))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = np.asarray(tj.is_valid(scaled(raw, mid), robot))
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return scaled(raw, 0.999 * lo)


def scaled(gait, factor):
    f = np.asarray(factor)[:, None, None]
    return tj.Gait(gait.mean, f * np.asarray(gait.cos), f * np.asarray(gait.sin))


def functions(robot, setting):
    forward = jax.jit(lambda g: tj.net_motion(g, robot, **setting))

    def loss(mean, cos, sin):
        net = tj.net_motion(tj.Gait(mean, cos, sin), robot, **setting)
        return jnp.sum(net[..., 0] ** 2 + net[..., 1] ** 2)

    return forward, jax.jit(jax.grad(loss, argnums=(1, 2)))


def first_call(fn, *args):
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=10_000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    robot = tj.Robot(RADIUS, "rpy")
    sets = {"amp 0.2": benchmark_gaits(args.batch),
            "amp 0.4": tj.random_gaits(jax.random.key(2012), args.batch, harmonics=2, eps=0.4, robot=robot,
                                       spectrum="flat", triangle_margin=0.05),
            "near limit": near_limit_gaits(robot)}
    for g in sets.values():
        tj.validate(g, robot)
    reference = jax.jit(lambda g: tj.net_motion(g, robot, nodes=2048))
    refs = {name: np.asarray(reference(g)) for name, g in sets.items()}

    rows, fns = [], {}
    big = sets["amp 0.2"]
    for label, setting in SETTINGS.items():
        forward, grad = functions(robot, setting)
        row = dict(setting=label, **setting)
        row["forward_first_s"] = first_call(forward, big)
        row["gradient_first_s"] = first_call(grad, big.mean, big.cos, big.sin)
        for name, g in sets.items():
            row[f"error {name}"] = float(np.max(relative_error(forward(g), refs[name])))
        rows.append(row)
        fns[label] = (forward, grad)
    print(f"per-period map under jax.jit, RPY, H=2, R={RADIUS}; worst relative error against 2048 nodes")
    print(f"  {'setting':20s} {'amp 0.2':>9s} {'amp 0.4':>9s} {'near limit':>10s}")
    for row in rows:
        print(f"  {row['setting']:20s} " + " ".join(f"{row[f'error {n}']:{w}.1e}"
                                                    for n, w in (("amp 0.2", 9), ("amp 0.4", 9), ("near limit", 10))))
    for row in rows:  # a refined setting must reach 1e-9 everywhere, the fixed default at amplitude 0.2
        if row["error amp 0.2"] >= 1e-9 or (row["refine"] and max(row["error amp 0.4"], row["error near limit"]) >= 1e-9):
            print(f"  FAILED: {row['setting']} misses 1e-9 where it must reach it")

    times = {(r["setting"], n, k): [] for r in rows for n in ("amp 0.2", "amp 0.4") for k in ("forward", "gradient")}
    for _ in range(args.rounds):
        for label, (forward, grad) in fns.items():
            for name in ("amp 0.2", "amp 0.4"):
                g = sets[name]
                times[label, name, "forward"].append(best_time(forward, g, repeats=3))
                times[label, name, "gradient"].append(best_time(grad, g.mean, g.cos, g.sin, repeats=2))
    print(f"\n  {'setting':20s} {'compile+1st fwd':>15s} {'1st grad':>9s}   forward gait-periods/s   gradient ms"
          f"\n  {'':20s} {'s':>15s} {'s':>9s}   {'amp 0.2':>10s} {'amp 0.4':>10s}   {'amp 0.2':>6s} {'amp 0.4':>7s}")
    for row in rows:
        label = row["setting"]
        for name in ("amp 0.2", "amp 0.4"):
            row[f"forward_per_s {name}"] = args.batch / min(times[label, name, "forward"])
            row[f"gradient_ms {name}"] = 1e3 * min(times[label, name, "gradient"])
        print(f"  {label:20s} {row['forward_first_s']:15.2f} {row['gradient_first_s']:9.2f}   "
              f"{row['forward_per_s amp 0.2']:10.3g} {row['forward_per_s amp 0.4']:10.3g}   "
              f"{row['gradient_ms amp 0.2']:6.0f} {row['gradient_ms amp 0.4']:7.0f}")
    path = write_json(args.out, "bench_nodes.json", dict(batch=args.batch, rounds=args.rounds, rows=rows))
    print(f"\nwrote {path}")
    return rows


if __name__ == "__main__":
    main()
