"""The researcher's baseline: numpy + `scipy.integrate.solve_ivp`, one gait at a time.

This is how the per-period map would be computed without trijax, written from the physics
and independent of trijax's code (a different construction of the triangle, dense 6x6
matrices, the textbook rigid-body solve):

1. Sides `(k, l, m)` at time `tau` from the Fourier series; the triangle with sphere 1 at
   the origin, sphere 2 at `(l, 0)` and sphere 3 above the x-axis (counter-clockwise), then
   moved to the body frame (origin at the centroid, x-axis towards sphere 1). The body
   velocities `rho_dot` come from a complex-step derivative of that construction along the
   side rates (exact to rounding, no finite-difference error).
2. The dense 6x6 interaction matrix for the model: mobility `M = I + B` for `"stokes"`,
   `"oseen"`, `"rpy"`, resistance `R = I - B` for `"oseen-linear"`, with pair blocks
   `B_ij = a(r) I + b(r) e e^T` (CONVENTIONS.md).
3. Force- and torque-free rigid-body solve: with `K` the 6x3 rigid-motion matrix and sphere
   velocities `u = K xi + rho_dot`, the forces on the fluid are `f = R u` (`R = M^-1` by
   `np.linalg.solve`), and `K^T f = 0` gives `(K^T R K) xi = -K^T R rho_dot`, a dense 3x3
   `np.linalg.solve`.
4. `solve_ivp(DOP853, rtol=1e-9, atol=1e-12)` integrates `dX/dtau = Rot(theta) V`,
   `dtheta/dtau = Omega` from the origin over one period `2 pi`.

    python benchmarks/baseline_scipy.py [--gaits 8]

prints the time per gait for each model and the agreement with `tj.net_motion`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

MODELS = ("stokes", "oseen-linear", "oseen", "rpy")
RTOL, ATOL = 1e-9, 1e-12
STEP = 1e-30  # complex step: the imaginary part carries the derivative


def sides(mean, cos, sin, tau):
    """Sides and side rates at `tau` (arrays of 3)."""
    n = np.arange(1, cos.shape[1] + 1)
    c, s = np.cos(n * tau), np.sin(n * tau)
    return mean + cos @ c + sin @ s, sin @ (n * c) - cos @ (n * s)


def body_frame(k, l, m):
    """Sphere centres (3 x 2) in the body frame; analytic in (k, l, m), so complex-step safe."""
    px = (k * k + l * l - m * m) / (2.0 * l)
    py = np.sqrt(k * k - px * px)
    pts = np.array([[0.0 * k, 0.0 * k], [l, 0.0 * k], [px, py]])
    pts = pts - pts.mean(axis=0)
    ax, ay = pts[0]
    norm = np.sqrt(ax * ax + ay * ay)
    c, s = ax / norm, ay / norm  # rotate by -angle(a) so that sphere 1 lies on the x-axis
    return np.stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]], axis=1)


def pair_block(d, radius, model):
    r = np.sqrt(d @ d)
    e = np.outer(d, d) / (r * r)
    g = 0.75 * radius / r
    if model == "stokes":
        return np.zeros((2, 2))
    if model in ("oseen", "oseen-linear"):
        return g * (np.eye(2) + e)
    if model == "rpy":
        q = (radius / r) ** 2
        return g * ((1.0 + 2.0 * q / 3.0) * np.eye(2) + (1.0 - 2.0 * q) * e)
    raise ValueError(model)


def interaction(rho, radius, model):
    """The 6x6 mobility (or, for "oseen-linear", resistance) matrix, order (x1, y1, ..., y3)."""
    sign = -1.0 if model == "oseen-linear" else 1.0
    mat = np.eye(6)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        block = sign * pair_block(rho[j] - rho[i], radius, model)  # symmetric in i <-> j
        mat[2 * i : 2 * i + 2, 2 * j : 2 * j + 2] = block
        mat[2 * j : 2 * j + 2, 2 * i : 2 * i + 2] = block
    return mat


def body_twist(q, qdot, radius, model):
    """(V_x, V_y, Omega) of the force- and torque-free robot at shape q, shape rate qdot."""
    z = body_frame(*(q + 1j * STEP * qdot))  # real part: rho (exact); imaginary: rho_dot * STEP
    rho, rho_dot = z.real, z.imag / STEP
    kmat = np.zeros((6, 3))
    for i in range(3):
        kmat[2 * i : 2 * i + 2, :2] = np.eye(2)
        kmat[2 * i, 2], kmat[2 * i + 1, 2] = -rho[i, 1], rho[i, 0]
    mat = interaction(rho, radius, model)
    rhs = np.column_stack([kmat, rho_dot.reshape(6)])
    r_cols = mat @ rhs if model == "oseen-linear" else np.linalg.solve(mat, rhs)  # R [K | rho_dot]
    a = kmat.T @ r_cols[:, :3]
    b = -kmat.T @ r_cols[:, 3]
    return np.linalg.solve(a, b)


def net_motion(mean, cos, sin, radius, model, rtol=RTOL, atol=ATOL):
    """(dX, dY, dtheta) over one period, from (0, 0, 0) at tau = 0. Also returns the number
    of right-hand-side evaluations."""
    mean, cos, sin = (np.asarray(x, dtype=float) for x in (mean, cos, sin))

    def rhs(tau, y):
        q, qdot = sides(mean, cos, sin, tau)
        vx, vy, omega = body_twist(q, qdot, radius, model)
        c, s = np.cos(y[2]), np.sin(y[2])
        return [c * vx - s * vy, s * vx + c * vy, omega]

    sol = solve_ivp(rhs, (0.0, 2.0 * np.pi), [0.0, 0.0, 0.0], method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.y[:, -1], sol.nfev


def run(gaits, radius, model, repeats=1):
    """Time `net_motion` for each gait (batched `mean, cos, sin` numpy arrays); best of
    `repeats` passes over the gaits. Returns `(results, seconds_per_gait, nfev_per_gait)`."""
    best, out, nfev = float("inf"), None, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = [net_motion(m, c, s, radius, model) for m, c, s in zip(*gaits)]
        best = min(best, (time.perf_counter() - t0) / len(res))
        out = np.array([r[0] for r in res])
        nfev = float(np.mean([r[1] for r in res]))
    return out, best, nfev


def main(argv=None):
    import trijax as tj
    from _common import RADIUS, benchmark_gaits, relative_error, write_json, RESULTS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gaits", type=int, default=8)
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    gait = benchmark_gaits(args.gaits)
    arrays = tuple(np.asarray(x) for x in (gait.mean, gait.cos, gait.sin))
    rows = []
    print(f"scipy baseline (numpy + solve_ivp DOP853, rtol {RTOL:g}, atol {ATOL:g}), "
          f"{args.gaits} gaits of the benchmark set")
    print(f"{'model':14s} {'ms/gait':>9s} {'gaits/s':>9s} {'RHS evals':>9s} {'max rel. diff to tj.net_motion':>31s}")
    for model in MODELS:
        out, sec, nfev = run(arrays, RADIUS, model)
        diff = relative_error(out, np.asarray(tj.net_motion(gait, tj.Robot(RADIUS, model), nodes=1024)))
        rows.append(dict(model=model, seconds_per_gait=sec, gaits_per_s=1.0 / sec, nfev=nfev,
                         max_rel_diff=float(diff.max())))
        print(f"{model:14s} {sec * 1e3:9.1f} {1 / sec:9.1f} {nfev:9.0f} {diff.max():31.1e}")
    write_json(args.out, "baseline_scipy.json", dict(gaits=args.gaits, rtol=RTOL, atol=ATOL, rows=rows))
    return rows


if __name__ == "__main__":
    main()
