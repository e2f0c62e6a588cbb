"""Convergence of the per-period quadrature in the number of nodes.

For random valid gaits (`tj.random_gaits`: flat harmonic spectrum, peak side amplitude
`amp` of the mean side, triangle margin 0.05) this measures the worst relative error of
`net_motion` against a 2048-node reference, for each node count, and the smallest node
count that reaches 1e-9, next to the fixed default `trijax.default_nodes(H)` and its error
(without the refinement that eager calls add where the error estimate asks for it).

    python benchmarks/quadrature_convergence.py [--gaits 6] [--out benchmarks/results]
"""

import argparse
import json
import os

import jax
import numpy as np

import trijax as tj

NODES = [16, 32, 48, 64, 96, 128, 192, 256, 320, 384, 512]


def relative_error(net, ref):
    """The worst over the batch of `max(|dZ - dZ_ref| / |dZ_ref|, |dth - dth_ref| / |dth_ref|)`."""
    trans = np.linalg.norm(net[..., :2] - ref[..., :2], axis=-1) / np.linalg.norm(ref[..., :2], axis=-1)
    rot = np.abs(net[..., 2] - ref[..., 2]) / np.abs(ref[..., 2])
    return float(np.max(np.maximum(trans, rot)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gaits", type=int, default=6, help="random gaits per cell")
    p.add_argument("--out", default="benchmarks/results")
    args = p.parse_args(argv)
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


if __name__ == "__main__":
    main()
