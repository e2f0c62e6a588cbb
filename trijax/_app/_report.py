"""The files an optimisation run leaves in its output folder, and its summary table."""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from .._io._runfolder import atomic_write, atomic_write_json, software_versions


def margins(gait, space, samples: int = 8192) -> dict:
    """Smallest margins of the three constraints over the period (sampled finely; the gait is
    also certified by `trijax.validate`)."""
    tau = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    sides = np.asarray(gait.sides(tau))
    mean = np.asarray(gait.mean)
    dev = np.abs(sides - mean).max(axis=0)
    perim = mean.sum()
    tri = min((np.delete(sides, i, axis=1).sum(axis=1) - sides[:, i]).min() for i in range(3))
    return {
        "amplitude": float(np.min(float(space.eps_max) - dev / mean)),  # fraction of each mean side
        "contact": float(sides.min() - 2 * float(space.robot.radius) - float(space.gap)),  # L
        "triangle": float(tri - float(space.margin) * perim),  # L
        "peak_relative_amplitude": float(np.max(dev / mean)),
    }


def write_report(out, result, space, problem, config, options, wall, plots=True):
    """`result.json`, `history.csv` (atomically) and the figures of one run in `out`; returns
    the summary table as `(label, text)` rows."""
    from .._core._period import period_summary
    from .._core._validate import validate
    from .._optim._objectives import towing_drag
    from .._theory._strokes import optimal_stroke

    gait, robot, tol = result.gait, space.robot, float(problem.tol)
    validate(gait, robot, triangle_margin=float(space.margin))  # certified over the whole period
    summ = period_summary(gait, robot)
    mm = summ.mean
    speed, power = float(mm.speed), float(summ.mean_power)
    drag = float(towing_drag(gait.mean, robot, mm.velocity)) if speed > 0 else float("nan")
    feasible_values = result.values[result.violations <= tol]
    kind = problem.stroke()
    oracle = None
    if kind is not None and not space.free_mean:
        oracle = float(optimal_stroke(gait.mean, robot, kind, amplitude=1e-3).value)
    marg = margins(gait, space)
    res = {
        "status": result.status,
        "feasible": result.feasible,
        "objective": problem.describe(),
        "problem": problem.options(),
        "objective_value_normalised": result.value,
        "constraint_violation_normalised": result.violation,
        "gait": {"mean": np.asarray(gait.mean).tolist(), "cos": np.asarray(gait.cos).tolist(),
                 "sin": np.asarray(gait.sin).tolist()},
        "net_motion": np.asarray(summ.net).tolist(),
        "quadrature_error_bound": float(np.max(np.asarray(summ.error))),
        "mean_velocity_body": np.asarray(mm.velocity).tolist(),
        "mean_velocity_mean_axes": np.asarray(summ.velocity_mean_axes).tolist(),
        "speed": speed,
        "omega": float(mm.omega),
        "circle_radius": float(mm.radius) if np.isfinite(float(mm.radius)) else None,
        "mean_power": power,
        "efficiency_speed_per_power": speed / power,
        "lighthill_efficiency": drag * speed**2 / power,
        "towing_drag": drag,
        "small_amplitude_optimum_speed_per_power": oracle,
        "margins": marg,
        "starts": {"count": int(result.values.size), "feasible": int(feasible_values.size),
                   "value_quantiles_0_25_50_75_100": np.percentile(feasible_values, [0, 25, 50, 75, 100]).tolist()
                   if feasible_values.size else None},
        "steps": result.steps,
        "wall_time_s": wall,
        "robot": {"model": robot.model.name, "radius": float(robot.radius), "delta": float(robot.delta(gait))},
        "config": {k: v for k, v in options.items() if k != "func"},
        "seed": config.seed,
        "versions": software_versions(),
    }
    atomic_write_json(os.path.join(out, "result.json"), res, indent=2)
    hist = result.history
    if hist:
        keys = list(hist)
        text = io.StringIO()
        w = csv.writer(text)
        w.writerow(keys)
        for row in zip(*(hist[k] for k in keys)):
            w.writerow([x.item() if hasattr(x, "item") else x for x in row])
        atomic_write(os.path.join(out, "history.csv"), lambda f: f.write(text.getvalue().encode()))
    if plots:
        _figures(out, result, gait, robot, mm)
    rows = [
        ("objective", problem.describe()),
        ("status", f"{result.status} after {result.steps} steps, {wall:.1f} s; feasible: {result.feasible}"),
        ("starts feasible", f"{res['starts']['feasible']}/{res['starts']['count']}"),
        ("mean speed |V|", f"{speed:.6e} L omega"),
        ("Omega", f"{float(mm.omega):+.3e} omega"),
        ("mean power <P>", f"{power:.6e} (6 pi eta R L^2 omega^2)"),
        ("efficiency |V|/<P>", f"{speed / power:.6e}" + (f"  (small-amplitude optimum {oracle:.6e})" if oracle else "")),
        ("Lighthill c|V|^2/<P>", f"{drag * speed**2 / power:.4e}"),
        ("constraint violation", f"{result.violation:.2e} (normalised, tol {tol:g})"),
        ("margins", f"amplitude {marg['amplitude']:.2e}, contact {marg['contact']:.3g} L, triangle {marg['triangle']:.3g} L"),
        ("files", f"{out}/result.json, history.csv" + (", sides/shape_loop/trajectory/convergence .png/.pdf" if plots else "")),
    ]
    return rows


def _figures(out, result, gait, robot, mm):
    from . import _plot
    from .._core._integrate import simulate

    plt = _plot._plt()
    fig, ax = plt.subplots(figsize=(3.4, 2.4))
    _plot.plot_sides(gait, ax=ax)
    ax.set_title("sides over one period", fontsize=9)
    _plot.save(fig, os.path.join(out, "sides"))
    fig, ax = plt.subplots(figsize=(3.4, 3.0))
    _plot.plot_shape_loop(gait, ax=ax)
    ax.set_title("loop in shape space", fontsize=9)
    _plot.save(fig, os.path.join(out, "shape_loop"))
    # Enough periods to show the motion: a tenth of a turn, at least 20, at most 400.
    om = abs(float(mm.omega))
    periods = int(np.clip(0.1 / max(om, 1e-12), 20, 400)) if om > 0 else 60
    traj = simulate(gait, robot, periods=periods, samples_per_period=32, compose=True)
    fig, ax = plt.subplots(figsize=(3.4, 3.4))
    _plot.plot_trajectory(traj, radius=robot.radius, ax=ax, snapshots=3,
                          circle=(mm.centre, mm.radius) if np.isfinite(float(mm.radius)) and float(mm.radius) < 50 else None,
                          title=f"{periods} periods")
    _plot.save(fig, os.path.join(out, "trajectory"))
    hist = result.history
    if hist:
        fig, axes = plt.subplots(2, 1, figsize=(3.4, 4.0), sharex=True)
        x = np.arange(1, len(hist["step"]) + 1)
        axes[0].plot(x, hist["best_value"], label="best start")
        axes[0].plot(x, hist["median_value"], label="median start")
        axes[0].set_ylabel("objective (normalised)")
        axes[0].legend(fontsize=7)
        axes[1].semilogy(x, np.maximum(hist["best_violation"], 1e-16))
        axes[1].set_ylabel("constraint violation")
        axes[1].set_xlabel("optimisation step")
        _plot.save(fig, os.path.join(out, "convergence"))
