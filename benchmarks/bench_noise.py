"""Thermal noise: the per-period stochastic map against the resolved SDE, then its speed.

Checked before timed. For a circling swimmer (the isosceles gait at `eps = 0.3` plus a
travelling wave of 0.01, RPY, `R = 0.1`) at several `kT`, i.e. rotational variances per
period `Sigma_thth = 4 pi D_r` from 0.005 to 0.5 (the map's validity parameter), the pose
after `P` periods from `R` resolved trajectories (`tj.brownian_trajectories`, Stratonovich,
Heun, 32 steps per period) and from `R` robots of the map (`tj.random_walk`): the mean
position's distance in standard errors, and the variance ratios of `X`, `Y`, `theta`. Then
the Ito form (Euler-Maruyama with the divergence drift, 128 steps per period) against the
Stratonovich one for a passive triangle followed at sphere 1 (where the drift matters),
and a pathwise gradient `d E[X(T)] / d c` through the SDE against central differences with
the same noise.

Timed: the map at `10^4` robots x `10^4` periods (saving every 100), and the resolved SDE
per realisation-period; the speed-up is the ratio of the two measured throughputs.

    python benchmarks/bench_noise.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402

ROBOT = tj.Robot(0.1, "rpy")


def _gait():
    return (tj.isosceles_gait(0.3) + tj.travelling_wave_gait(0.01)).with_harmonics(3)


def agreement(kts, periods, realisations):
    g = _gait()
    rows = []
    for kT in kts:
        tr = tj.brownian_trajectories(g, ROBOT, kT, jax.random.key(1), periods=periods, realisations=realisations,
                                      steps_per_period=32, brownian="grid")
        noise = tj.period_noise(g, ROBOT, kT)
        w = tj.random_walk(noise, jax.random.key(2), periods, realisations)
        a, b = np.asarray(tr.poses[:, -1]), np.asarray(w.poses[:, -1])
        se = np.sqrt(a.var(0, ddof=1) / len(a) + b.var(0, ddof=1) / len(b))
        rows.append(dict(kT=kT, rotation_variance=float(noise.rotation_variance), periods=periods,
                         realisations=realisations, mean_z=((a.mean(0) - b.mean(0)) / se).tolist(),
                         var_ratio_sde_over_map=(a.var(0, ddof=1) / b.var(0, ddof=1)).tolist(),
                         var_ratio_tolerance_4se=4 * np.sqrt(4 / realisations)))
    return rows


def ito_vs_stratonovich(realisations):
    mean = np.array([1.0, 1.25, 0.85])
    g = tj.Gait(mean, np.zeros((3, 3)))
    p = np.asarray(tj.body_positions(jnp.asarray(mean)))[0]
    out = {}
    for calc, steps in (("stratonovich", 32), ("ito", 128)):
        tr = tj.brownian_trajectories(g, ROBOT, 0.01, jax.random.key(3), periods=4, realisations=realisations,
                                      steps_per_period=steps, point=p, initial_pose=np.r_[p, 0.0], calculus=calc,
                                      brownian="grid")
        x = np.asarray(tr.poses[:, -1])
        out[calc] = dict(mean=x.mean(0).tolist(), se=(x.std(0, ddof=1) / np.sqrt(len(x))).tolist(),
                         var=x.var(0, ddof=1).tolist())
    m = np.asarray(tj.rigid_mobility(jnp.asarray(mean), ROBOT))
    star = np.asarray(tj.centre_of_mobility(m))
    t = 4 * 2 * np.pi
    out["closed_form_mean_xy"] = (star + np.exp(-0.01 * m[2, 2] * t) * (p - star)).tolist()
    return out


def gradient_check(realisations=64, periods=2, h=1e-5):
    g = _gait()
    key = jax.random.key(5)

    def mean_x(c):
        gg = tj.Gait(g.mean, c, g.sin)
        tr = tj.brownian_trajectories(gg, ROBOT, 1e-3, key, periods=periods, realisations=realisations,
                                      steps_per_period=16, brownian="grid", validate=False)
        return jnp.mean(tr.poses[:, -1, 0])

    grad = jax.jit(jax.grad(mean_x))(g.cos)
    d = np.zeros_like(np.asarray(g.cos))
    d[0, 0] = 1.0
    fd = (mean_x(g.cos + h * d) - mean_x(g.cos - h * d)) / (2 * h)
    return dict(grad=float(grad[0, 0]), central_difference=float(fd), rel=float(abs(grad[0, 0] - fd) / abs(fd)))


def timing(robots, periods, sde_realisations, sde_periods):
    g = _gait()
    noise = tj.period_noise(g, ROBOT, 1e-3)
    t0 = time.perf_counter()
    jax.block_until_ready(tj.random_walk(noise, jax.random.key(0), periods, robots, save_every=100).poses)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(tj.random_walk(noise, jax.random.key(1), periods, robots, save_every=100).poses)
    walk = time.perf_counter() - t0
    run = lambda k: tj.brownian_trajectories(g, ROBOT, 1e-3, jax.random.key(k), periods=sde_periods,  # noqa: E731
                                             realisations=sde_realisations, steps_per_period=32, brownian="grid").poses
    jax.block_until_ready(run(0))
    t0 = time.perf_counter()
    jax.block_until_ready(run(1))
    sde = time.perf_counter() - t0
    map_rate = robots * periods / walk
    sde_rate = sde_realisations * sde_periods / sde
    return dict(map_robots=robots, map_periods=periods, map_wall_s=walk, map_first_call_s=first,
                map_robot_periods_per_s=map_rate, sde_realisations=sde_realisations, sde_periods=sde_periods,
                sde_steps_per_period=32, sde_wall_s=sde, sde_realisation_periods_per_s=sde_rate,
                speedup=map_rate / sde_rate, load_average=os.getloadavg()[0])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "noise.json"))
    args = p.parse_args(argv)
    q = args.quick
    res = dict(device=str(jax.devices()[0]))
    res["agreement"] = agreement([4e-4, 4e-3, 1.6e-2, 4e-2], periods=20, realisations=500 if q else 4000)
    res["ito_vs_stratonovich"] = ito_vs_stratonovich(500 if q else 4000)
    res["gradient"] = gradient_check()
    res["timing"] = timing(1000 if q else 10_000, 1000 if q else 10_000, 1000, 20)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    return res


if __name__ == "__main__":
    r = main()
    for row in r["agreement"]:
        print(f"kT {row['kT']:.3g}: Sigma_thth {row['rotation_variance']:.3g}; mean z {np.round(row['mean_z'], 2)}; "
              f"Var SDE/map {np.round(row['var_ratio_sde_over_map'], 3)} (4 SE {row['var_ratio_tolerance_4se']:.3f})")
    iv = r["ito_vs_stratonovich"]
    print("Ito vs Stratonovich (passive, sphere 1):", {k: np.round(v["mean"], 4).tolist() for k, v in iv.items() if k != "closed_form_mean_xy"},
          "SE", np.round(iv["stratonovich"]["se"], 4).tolist(), "closed form", np.round(iv["closed_form_mean_xy"], 4).tolist())
    print("gradient:", r["gradient"])
    print("timing:", r["timing"])
