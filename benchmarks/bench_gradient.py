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

For a scalar that adds one number per gait, as this one does, `tj.value_and_grad_of_sum`
takes each chunk's forward and backward pass back to back (no pass over the batch twice);
it is timed too, in its own interleaved rounds with the forward pass, after its gradient is
checked against `jax.grad`'s (to 1e-12). It is the gradient's floor for any scalar: a
general function of the batch's net motions needs every chunk's cotangent before any
chunk's backward pass, hence the forward pass again (or its residuals stored).

    python benchmarks/bench_gradient.py [--batches 10000] [--model rpy]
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
from _common import (  # noqa: E402
    RADIUS, RESULTS, baseline, benchmark_gaits, fmt_ratio, mean_call_time, ratio, take, write_json,
)


def functions(robot, mean):
    def loss(cos, sin):
        net = tj.net_motion(tj.Gait(mean, cos, sin), robot)
        return jnp.sum(net[..., 0] ** 2 + net[..., 1] ** 2)

    forward = jax.jit(lambda cos, sin: tj.net_motion(tj.Gait(mean, cos, sin), robot))
    return loss, forward, jax.jit(jax.grad(loss, argnums=(0, 1)))


def summed_gradient(robot, mean):
    """The same gradient by `tj.value_and_grad_of_sum` (module docstring), jitted."""
    def fn(summary):
        return summary.net[..., 0] ** 2 + summary.net[..., 1] ** 2

    def grad(cos, sin):
        g = tj.value_and_grad_of_sum(fn, tj.Gait(mean, cos, sin), robot, validate=False)[1]
        return g.cos, g.sin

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
        summed = summed_gradient(robot, g.mean)
        got, want = summed(g.cos, g.sin), grad(g.cos, g.sin)
        diff = max(float(jnp.max(jnp.abs(x - y)) / jnp.max(jnp.abs(y))) for x, y in zip(got, want))
        if not diff < 1e-12:
            raise RuntimeError(f"value_and_grad_of_sum differs from jax.grad by {diff:.1e}")
        _, ts, sum_ratios = paired_times(forward, summed, (g.cos, g.sin), rounds=args.rounds)
        r.update(sum_ratio=float(np.median(sum_ratios)), sum_rate=b / ts, sum_rel_diff=diff,
                 sum_ratio_range=[float(min(sum_ratios)), float(max(sum_ratios))])
        print(f"{'':7s} tj.value_and_grad_of_sum: {r['sum_ratio']:.2f}x the forward pass (rounds "
              f"{min(sum_ratios):.2f}-{max(sum_ratios):.2f}), {b / ts:.3g} gradients/s; max rel. diff to jax.grad "
              f"{diff:.1e}", flush=True)
    write_json(args.out, "bench_gradient.json", dict(model=args.model, rows=rows))
    return rows


if __name__ == "__main__":
    main()
