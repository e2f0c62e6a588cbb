"""Cost of the gradient of the per-period map, as a ratio to the forward pass.

The scalar is the squared net displacement summed over the batch,
`L = sum_b |dZ_b|^2` (`dZ = dX + i dY` from `tj.net_motion`), differentiated with
`jax.grad` with respect to `gait.cos` and `gait.sin` (RPY, benchmark gait set, batch 10^4
by default). Correctness first: the gradient's directional derivative along a random
direction matches a central finite difference of `L`. Then forward and gradient are timed
under `jax.jit` after compilation, in interleaved rounds (a forward run, then a gradient
run, each of blocked calls for at least 0.2 s): the ratio is the median of the rounds'
ratios, so that a drift of the machine's speed between two stages does not enter it; the
rates are the best rounds'.

`--floor` also times, at every batch above one chunk, what the gradient costs when no
chunk is rematerialised or stored: the scalar summed chunk by chunk, each chunk's gradient
taken inside the loop over chunks (`lax.map` of `jax.grad` of one chunk's sum), so that
its residuals stay in cache and are used at once. Only a scalar that is a sum over gaits
allows that; a general function of the batch's net motions needs every chunk's
cotangent before any chunk's backward pass, hence the forward pass again (or its
residuals stored). So the floor is a lower bound on the gradient's cost for any scalar: the
forward pass and one chunk's backward pass per chunk. It is checked against the gradient
first (to 1e-12).

    python benchmarks/bench_gradient.py [--batches 10000] [--model rpy] [--floor]
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from trijax._core._period import CHUNK  # noqa: E402
from trijax._core._sharding import equal_chunks, pad_rows  # noqa: E402
from _common import (  # noqa: E402
    RADIUS, RESULTS, baseline, benchmark_gaits, fmt_ratio, mean_call_time, ratio, take, write_json,
)


def functions(robot, mean):
    def loss(cos, sin):
        net = tj.net_motion(tj.Gait(mean, cos, sin), robot)
        return jnp.sum(net[..., 0] ** 2 + net[..., 1] ** 2)

    forward = jax.jit(lambda cos, sin: tj.net_motion(tj.Gait(mean, cos, sin), robot))
    return loss, forward, jax.jit(jax.grad(loss, argnums=(0, 1)))


def chunkwise_gradient(robot, gait):
    """The floor's gradient (module docstring): `lax.map` over the per-period map's own
    chunks (`CHUNK` gaits at most, `equal_chunks`; the batch padded with its last gait,
    weighted zero) of `jax.grad` of one chunk's weighted sum of `|dZ|^2`."""
    size = gait.cos.shape[0]
    chunks, per = equal_chunks(size, CHUNK)

    def split(x):
        return pad_rows(x, per).reshape((chunks, per) + x.shape[1:])

    weight = (jnp.arange(chunks * per) < size).astype(jnp.float64).reshape(chunks, per)
    mean = split(gait.mean)

    def one(args):
        m, c, s, w = args

        def loss(c, s):
            net = tj.net_motion(tj.Gait(m, c, s), robot)
            return jnp.sum(w * (net[..., 0] ** 2 + net[..., 1] ** 2))

        return jax.grad(loss, argnums=(0, 1))(c, s)

    def grad(cos, sin):
        gc, gs = jax.lax.map(one, (mean, split(cos), split(sin), weight))
        return gc.reshape((-1,) + cos.shape[1:])[:size], gs.reshape((-1,) + sin.shape[1:])[:size]

    return jax.jit(grad)


def check_gradient(robot, gait, h=1e-6):
    """Relative difference of the directional derivative to a central finite difference."""
    loss, _, grad = functions(robot, gait.mean)
    rng = np.random.default_rng(0)
    dc, ds = rng.standard_normal(gait.cos.shape), rng.standard_normal(gait.sin.shape)
    gc, gs = grad(gait.cos, gait.sin)
    exact = float(jnp.sum(gc * dc) + jnp.sum(gs * ds))
    f = jax.jit(loss)
    fd = (float(f(gait.cos + h * dc, gait.sin + h * ds)) - float(f(gait.cos - h * dc, gait.sin - h * ds))) / (2 * h)
    return abs(exact - fd) / abs(fd)


def paired_times(forward, grad, args, rounds=7):
    """`(best forward time, best gradient time, per-round gradient/forward ratios)`, the
    two timed alternately after one warm-up call each."""
    jax.block_until_ready(forward(*args))
    jax.block_until_ready(grad(*args))
    tf, tg = [], []
    for _ in range(rounds):
        tf.append(mean_call_time(forward, *args, min_time=0.2))
        tg.append(mean_call_time(grad, *args, min_time=0.2))
    return min(tf), min(tg), [g / f for f, g in zip(tf, tg)]


def main(argv=None, base=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batches", default="10000")
    p.add_argument("--model", default="rpy")
    p.add_argument("--rounds", type=int, default=7, help="interleaved forward/gradient timing rounds")
    p.add_argument("--floor", action="store_true", help="also time the chunk-by-chunk gradient of a sum (module docstring)")
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    base = base if base is not None else baseline()
    batches = [int(b) for b in args.batches.split(",")]
    robot = tj.Robot(RADIUS, args.model)
    gaits = benchmark_gaits(max(batches))
    fd_err = check_gradient(robot, take(gaits, slice(0, 4)))
    print(f"gradient of sum |dZ|^2 w.r.t. gait.cos, gait.sin ({args.model}, H=2): directional derivative "
          f"vs central finite difference: rel. diff {fd_err:.1e}; load average {os.getloadavg()[0]:.2f}")
    if not fd_err < 1e-5:
        raise RuntimeError(f"gradient check failed: {fd_err}")
    print(f"{'batch':>7s} {'forward /s':>11s} {'gradient /s':>12s} {'grad/forward':>13s} {'range':>13s}"
          f"{'grad vs scipy fwd':>18s}")
    rows = []
    for b in batches:
        g = take(gaits, slice(0, b))
        _, forward, grad = functions(robot, g.mean)
        tf, tg, ratios = paired_times(forward, grad, (g.cos, g.sin), rounds=args.rounds)
        r = dict(batch=b, forward_rate=b / tf, gradient_rate=b / tg, ratio=float(np.median(ratios)),
                 ratio_range=[float(min(ratios)), float(max(ratios))], ratio_of_best=tg / tf,
                 gradient_vs_scipy=ratio(b / tg, args.model, base), fd_rel_diff=fd_err)
        rows.append(r)
        print(f"{b:7d} {b / tf:11.3g} {b / tg:12.3g} {r['ratio']:13.2f} {min(ratios):6.2f}-{max(ratios):<6.2f}"
              f"{fmt_ratio(r['gradient_vs_scipy']):>18s}", flush=True)
        if args.floor and b > CHUNK:
            floor = chunkwise_gradient(robot, g)
            got, want = floor(g.cos, g.sin), grad(g.cos, g.sin)
            diff = max(float(jnp.max(jnp.abs(x - y)) / jnp.max(jnp.abs(y))) for x, y in zip(got, want))
            if not diff < 1e-12:
                raise RuntimeError(f"chunkwise gradient differs from the gradient by {diff:.1e}")
            _, _, floor_ratios = paired_times(forward, floor, (g.cos, g.sin), rounds=args.rounds)
            # the gradient again, in rounds with the same forward pass, for a ratio of the two
            _, _, again = paired_times(forward, grad, (g.cos, g.sin), rounds=args.rounds)
            r.update(floor_ratio=float(np.median(floor_ratios)), floor_rel_diff=diff,
                     ratio_again=float(np.median(again)))
            print(f"{'':7s} floor (chunk by chunk, a sum only): {r['floor_ratio']:.2f}x the forward pass "
                  f"(rounds {min(floor_ratios):.2f}-{max(floor_ratios):.2f}); the gradient again "
                  f"{r['ratio_again']:.2f}x; max rel. diff {diff:.1e}", flush=True)
    write_json(args.out, "bench_gradient.json", dict(model=args.model, rows=rows))
    return rows


if __name__ == "__main__":
    main()
