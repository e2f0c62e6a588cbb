"""Convergence of the per-period quadrature in the number of nodes.

For random valid gaits (`tj.random_gaits`: flat harmonic spectrum, peak side amplitude
`amp` of the mean side, triangle margin 0.05) this measures the worst relative error of
`net_motion` against a 2048-node reference, for each node count, and the smallest node
count that reaches 1e-9, next to the fixed default `trijax.default_nodes(H)` and its error
(without the refinement that eager calls add where the error estimate asks for it).

`--tail N` measures the tail instead: for each cell `N` random gaits (far more than the
table's sample) at amplitudes 0.2 and 0.4, the error of the fixed default against 2048
nodes (translation relative to the translation, rotation to the rotation), how many gaits
miss 1e-9, and which of those the refinement rule (`needs_more_nodes`, per component)
flags, beside the earlier rule that compared the estimate with the largest component; and
the error of the eager default, which refines the flagged gaits.

    python benchmarks/quadrature_convergence.py [--gaits 6] [--tail N] [--out benchmarks/results]
"""

import argparse
import json
import os
import sys

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import relative_error as per_gait_error  # noqa: E402
from trijax._core._period import REFINE_ATOL, needs_more_nodes  # noqa: E402

NODES = [16, 32, 48, 64, 96, 128, 192, 256, 320, 384, 512]


def per_component_error(net, ref):
    """Per gait `max(|dZ - dZ_ref| / |dZ_ref|, |dth - dth_ref| / |dth_ref|)` (`_common`'s
    measure without its floor)."""
    return per_gait_error(net, ref, floor=0.0)


def relative_error(net, ref):
    """The worst over the batch of `per_component_error`."""
    return float(np.max(per_component_error(net, ref)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gaits", type=int, default=6, help="random gaits per cell")
    p.add_argument("--out", default="benchmarks/results")
    p.add_argument("--tail", type=int, default=0, help="gaits per cell for the tail study (0: the table)")
    args = p.parse_args(argv)
    if args.tail:
        return tail(args.tail, args.out)
    key = jax.random.key(2012)
    rows = []
    for model in ("rpy", "oseen-linear"):
        robot = tj.Robot(0.1, model)
        for h in (1, 2, 3, 5, 8):
            for amp in (0.1, 0.2, 0.4):
                key, sub = jax.random.split(key)
                g = tj.random_gaits(sub, args.gaits, harmonics=h, eps=amp, robot=robot, spectrum="flat",
                                    triangle_margin=0.05)
                ref = np.asarray(tj.net_motion(g, robot, nodes=2048))
                worst = np.array([relative_error(np.asarray(tj.net_motion(g, robot, nodes=n)), ref) for n in NODES])
                default_err = relative_error(np.asarray(tj.net_motion(g, robot, nodes=tj.default_nodes(h))), ref)
                ok = [n for n, e in zip(NODES, worst) if e < 1e-9]
                rows.append(dict(model=model, harmonics=h, amplitude=amp, worst=dict(zip(NODES, worst.tolist())),
                                 nodes_for_1e9=ok[0] if ok else None, default_nodes=tj.default_nodes(h),
                                 default_error=default_err))
                print(f"{model:12s} H={h} amp={amp:.1f}: nodes for 1e-9 = {rows[-1]['nodes_for_1e9']}, "
                      f"default {tj.default_nodes(h)} -> worst error {default_err:.1e}", flush=True)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "quadrature_convergence.json"), "w") as f:
        json.dump(rows, f, indent=1)


def largest_component_rule(net, est):
    """The rule before 2026-12-24: the estimate against 1e-6 of the largest component."""
    return est.max(axis=-1) > np.maximum(1e-6 * np.abs(net).max(axis=-1), REFINE_ATOL)


def tail(count, out):
    rows = []
    for model in ("rpy", "oseen-linear"):
        robot = tj.Robot(0.1, model)
        reference = jax.jit(lambda g: tj.net_motion(g, robot, nodes=2048))
        for h in (1, 2, 3, 5, 8):
            fixed = jax.jit(lambda g, n=tj.default_nodes(h): tj.net_motion_and_error(g, robot, nodes=n))
            for amp in (0.2, 0.4):
                g = tj.random_gaits(jax.random.key(7 + h), count, harmonics=h, eps=amp, robot=robot,
                                    spectrum="flat", triangle_margin=0.05)
                ref = np.asarray(reference(g))
                net, est = (np.asarray(x) for x in fixed(g))
                err = per_component_error(net, ref)
                now, before = np.asarray(needs_more_nodes(net, est, xp=np)), largest_component_rule(net, est)
                miss = err > 1e-9
                eager = per_component_error(np.asarray(tj.net_motion(g, robot)), ref)
                row = dict(model=model, harmonics=h, amplitude=amp, gaits=count, worst=float(err.max()),
                           missing=int(miss.sum()), flagged=int(now.sum()), left=int((miss & ~now).sum()),
                           worst_left=float(err[~now].max()), flagged_before=int(before.sum()),
                           left_before=int((miss & ~before).sum()), worst_left_before=float(err[~before].max()),
                           default_refined_worst=float(eager.max()))
                rows.append(row)
                print(f"{model:12s} H={h} amp={amp}: default {tj.default_nodes(h)} nodes, worst {row['worst']:.1e}, "
                      f"{row['missing']} of {count} above 1e-9; refined {row['flagged']}, unrefined worst "
                      f"{row['worst_left']:.1e} ({row['left']} above 1e-9); largest-component rule: refined "
                      f"{row['flagged_before']}, unrefined worst {row['worst_left_before']:.1e} "
                      f"({row['left_before']} above 1e-9); the eager default (refined) worst "
                      f"{row['default_refined_worst']:.1e}", flush=True)
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "quadrature_tail.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
