"""The files an optimisation run leaves in its output folder, and its summary table."""

from __future__ import annotations

import csv
import functools
import io
import os

import jax
import numpy as np

from .._compile import RUN_ONCE_CPU, cpu_jit, placed_like_outputs
from .._io._runfolder import atomic_write, atomic_write_json, software_versions


# The report's few array computations, each one jitted program (persistently cached by the
# CLI) instead of dozens of eagerly dispatched primitives, each compiled on its own; each
# runs once, so it is compiled quickly (trijax/_compile.py).
@functools.partial(cpu_jit, cpu_options=RUN_ONCE_CPU)
def _sides(gait, tau):
    return gait.sides(tau)


@functools.partial(cpu_jit, cpu_options=RUN_ONCE_CPU)
def _body_at_start(gait):
    from .._core._geometry import body_positions

    return body_positions(gait.sides(jax.numpy.zeros(1))[0])


@functools.partial(cpu_jit, cpu_options=RUN_ONCE_CPU)
def _towing_drag(sides, robot, velocity):
    from .._optim._objectives import towing_drag

    return towing_drag(sides, robot, velocity)


def _certify(gait, space, problem):
    """The certification of a run's best gait: validated over the whole period, its
    per-period summary, towing drag, the closed-form small-amplitude optimum (where the
    problem has one) and the margins; `(summary, drag, oracle, margins)`."""
    from .._core._period import period_summary
    from .._core._validate import validate
    from .._theory._strokes import optimal_stroke

    robot = space.robot
    validate(gait, robot, triangle_margin=float(space.margin))  # certified over the whole period
    summ = period_summary(gait, robot, validate=False)  # certified just above: once is enough
    mm = summ.mean
    drag = float(_towing_drag(gait.mean, robot, mm.velocity)) if float(mm.speed) > 0 else float("nan")
    kind = problem.stroke()
    oracle = None
    if kind is not None and not space.free_mean:
        oracle = float(optimal_stroke(gait.mean, robot, kind, amplitude=1e-3).value)
    return summ, drag, oracle, margins(gait, space)


def warm_up(space, problem, figures: bool = True) -> None:
    """Compile the report's programs (certification and figures) for the gaits of `space`,
    and import matplotlib: work for a background thread (`trijax._io._ahead`) while the
    optimiser runs. Any valid gait of the space's structure compiles the same programs as
    the result will (`_certify` of it); nothing is kept but the compiled code."""
    import jax.numpy as jnp

    from . import _plot

    params = {"coef": jnp.full((3, 2, space.harmonics), 0.1, jnp.float64)}
    if space.free_mean:
        params["shape"] = jnp.zeros(2, jnp.float64)
    gait = space.gait(placed_like_outputs(params))  # as the optimiser's results are placed
    _certify(gait, space, problem)
    if figures:
        _sides(gait, np.zeros(400))
        _body_at_start(gait)
        _plot._plt()


def margins(gait, space, samples: int = 8192) -> dict:
    """Smallest margins of the three constraints over the period (sampled finely; the gait is
    also certified by `trijax.validate`)."""
    tau = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    sides = np.asarray(_sides(gait, tau))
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


def _constraint_rows(problem, mm, tol):
    """`(label, text)` for every constraint of `problem`: what it asks, what was reached."""
    import numpy as np

    speed, omega = float(mm.speed), float(mm.omega)
    rows, doc = [], []
    for c in problem.constraints:
        o = c.options()
        name = o["name"]
        if name == "zero-rotation":
            asked, reached = "Omega = 0", f"Omega = {omega:+.3e} omega"
            value = omega
        elif name == "target-omega":
            asked, reached = f"Omega = {o['omega']:g}", f"Omega = {omega:+.6e} omega"
            value = omega
        elif name == "target-radius":
            r = speed / omega if omega else float("inf")
            asked, reached = f"circle radius {o['radius']:g} L", f"|V|/Omega = {r:+.6g} L"
            value = r
        elif name == "min-speed":
            asked, reached = f"|V| >= {o['speed']:g}", f"|V| = {speed:.6e} L omega"
            value = speed
        elif name == "no-translation":
            v = np.asarray(mm.velocity)
            asked, reached = "V = 0", f"|V| = {float(np.hypot(*v)):.3e} L omega"
            value = float(np.hypot(*v))
        else:
            asked, reached, value = c.describe(), "see the normalised violation", None
        rows.append((f"constraint {c.describe()}", f"asked {asked}; reached {reached}"))
        doc.append({"constraint": o, "reached": value})
    return rows, doc


def _status_text(result, config, tol):
    """Converged or not, and why."""
    hist = result.history
    converged = int(hist["done"][-1]) if hist and "done" in hist and len(hist["done"]) else 0
    n = int(result.values.size)
    if result.status == "converged":
        why = (f"converged: all {n} starts feasible (violation <= tol {tol:g}) and stationary (gradient norm <= "
               f"gtol {config.gtol:g}, or relative change <= ftol {config.ftol:g} for {config.patience} steps) "
               f"after {result.steps} steps")
    else:
        why = (f"not converged: the step limit ({result.steps} steps) came first, {converged}/{n} starts had "
               f"converged; more --steps with --resume continue the run, and --init result.json --optimizer lbfgs "
               f"refines its best gait")
    return why + ("" if result.feasible else "; the best start is INFEASIBLE (violation above tol)")


def write_report(out, result, space, problem, config, options, wall, plots=True, units=None, phases=None):
    """`result.json`, `history.csv` (atomically) and the figures of one run in `out`; returns
    the summary table as `(label, text)` rows. `units` (a `tj.Units`) adds SI values;
    `phases` (a `Phases`) times certifying and the figures and lists every phase."""
    from .._io._progress import Phases
    from ._cli import _direction, _si_rows

    clock = Phases(enabled=False) if phases is None else phases
    gait, robot, tol = result.gait, space.robot, float(problem.tol)
    clock.start("certify", "validating the best gait over the whole period, its quadrature, drag, "
                           "the small-amplitude optimum")
    summ, drag, oracle, marg = _certify(gait, space, problem)
    mm = summ.mean
    speed, power = float(mm.speed), float(summ.mean_power)
    feasible_values = result.values[result.violations <= tol]
    direction = _direction(mm.velocity)
    constraint_rows, constraint_doc = _constraint_rows(problem, mm, tol)
    straight = not np.isfinite(float(mm.radius))
    si_rows, si = ([], None) if units is None else _si_rows(units, speed, float(mm.omega), power,
                                                           None if straight else float(mm.radius))
    clock.stop()
    status_text = _status_text(result, config, tol)
    res = {
        "status": result.status,
        "status_text": status_text,
        "feasible": result.feasible,
        "objective": problem.describe(),
        "problem": problem.options(),
        "objective_value_normalised": result.value,
        "constraint_violation_normalised": result.violation,
        "constraints_reached": constraint_doc,
        "gait": {"mean": np.asarray(gait.mean).tolist(), "cos": np.asarray(gait.cos).tolist(),
                 "sin": np.asarray(gait.sin).tolist()},
        "net_motion": np.asarray(summ.net).tolist(),
        "quadrature_error_bound": float(np.max(np.asarray(summ.error))),
        "mean_velocity_body": np.asarray(mm.velocity).tolist(),
        "swimming_direction_body_rad": direction,
        "mean_velocity_mean_axes": np.asarray(summ.velocity_mean_axes).tolist(),
        "speed": speed,
        "omega": float(mm.omega),
        "circle_radius": None if straight else float(mm.radius),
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
        "robot": {"model": robot.model.name, "radius": float(robot.radius), "delta": float(robot.delta(gait)),
                  **robot.structure_options()},
        "physical": si,
        "config": {k: v for k, v in options.items() if k != "func"},
        "seed": config.seed,
        "versions": software_versions(),
    }

    def write_result():
        res["phases_s"] = {k: round(v, 3) for k, v in clock.seconds.items()}
        atomic_write_json(os.path.join(out, "result.json"), res, indent=2)

    write_result()  # before the figures: a failing figure loses nothing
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
        clock.start("figures", "sides, shape loop, trajectory (exact per-period composition), convergence")
        _figures(out, result, gait, robot, mm, space, problem)
        clock.stop()
        write_result()
    deg = "none (no translation)" if direction is None else f"{np.degrees(direction):+.2f} deg from the body x-axis"
    times = ", ".join(f"{k} {v:.1f} s" for k, v in clock.seconds.items())
    rows = [
        ("objective", problem.describe()),
        ("status", status_text),
        ("starts feasible", f"{res['starts']['feasible']}/{res['starts']['count']} (after polishing, full model)"),
        ("mean speed |V|", f"{speed:.6e} L omega"),
        ("swimming direction", deg + " (centroid to sphere 1) at tau = 0"),
        ("Omega", f"{float(mm.omega):+.3e} omega"),
        ("mean power <P>", f"{power:.6e} (6 pi eta R L^2 omega^2)"),
        ("efficiency |V|/<P>", f"{speed / power:.6e}" + (f"  (small-amplitude optimum {oracle:.6e})" if oracle else "")),
        ("Lighthill c|V|^2/<P>", f"{drag * speed**2 / power:.4e}"),
        *constraint_rows,
        ("constraint violation", f"{result.violation:.2e} (normalised, tol {tol:g})"),
        ("margins", f"amplitude {marg['amplitude']:.2e}, contact {marg['contact']:.3g} L, triangle {marg['triangle']:.3g} L"),
        *si_rows,
        ("time", f"{times}; total {sum(clock.seconds.values()):.1f} s"),
        ("files", f"{out}/result.json, config.json, history.csv"
                  + (", sides/shape_loop/trajectory/convergence .png/.pdf" if plots else "")),
    ]
    return rows


def stroboscopic(gait, net, periods: int):
    """The robot at the ends of `periods` periods, exactly, from the per-period map alone
    (no integration): pose `k` is the net motion composed `k` times, `g_k = g^k`, and the
    spheres sit at their `tau = 0` body positions in that pose. A `Trajectory`-like
    namespace (`times`, `centroid`, `theta`, `spheres`) for the plotting functions."""
    import types

    g = np.asarray(net, float)
    poses = np.zeros((periods + 1, 3))
    for k in range(periods):  # g_{k+1} = g_k o g, in the starting frame
        x, y, th = poses[k]
        c, s = np.cos(th), np.sin(th)
        poses[k + 1] = (x + c * g[0] - s * g[1], y + s * g[0] + c * g[1], th + g[2])
    rho = np.asarray(_body_at_start(gait))  # (3, 2), body frame at tau = 0
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (K+1, 2, 2)
    spheres = poses[:, None, :2] + np.einsum("kij,nj->kni", rot, rho)
    return types.SimpleNamespace(times=2 * np.pi * np.arange(periods + 1), centroid=poses[:, :2], theta=poses[:, 2],
                                 spheres=spheres)


def _figures(out, result, gait, robot, mm, space, problem):
    from . import _plot
    from .._optim._optimize import _Display

    plt = _plot._plt()
    tau = np.linspace(0, 2 * np.pi, 400)
    sides = np.asarray(_sides(gait, tau))
    fig, ax = plt.subplots(figsize=(3.4, 2.4), layout="constrained")
    _plot.plot_sides(gait, ax=ax, sides=sides)
    ax.set_title("sides over one period", fontsize=9)
    _plot.save(fig, os.path.join(out, "sides"), tight=False)
    fig, ax = plt.subplots(figsize=(4.2, 3.0), layout="constrained")
    _plot.plot_shape_loop(gait, ax=ax, sides=sides)
    ax.set_title("loop in shape space", fontsize=9)
    _plot.save(fig, os.path.join(out, "shape_loop"), tight=False)
    # Enough periods to show the motion: a quarter turn, at least 20, at most 400; the
    # poses at the period ends are exact (the per-period map composed), so this costs no
    # integration.
    om = abs(float(mm.omega))
    periods = int(np.clip(0.25 * np.pi / (2 * np.pi * max(om, 1e-12)), 20, 400)) if om > 0 else 60
    net = np.asarray(mm.net)  # the per-period map's own result: nothing recomputed
    traj = stroboscopic(gait, net, periods)
    circle = (mm.centre, mm.radius) if np.isfinite(float(mm.radius)) and float(mm.radius) < 50 else None
    extent = float(np.ptp(traj.centroid, axis=0).max())
    zoom = extent < 0.25
    fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(6.8 if zoom else 3.4, 3.4), squeeze=False,
                             layout="constrained")
    _plot.plot_trajectory(traj, radius=robot.radius, ax=axes[0, 0], snapshots=3, circle=circle,
                          title=f"{periods} periods (poses at the period ends)")
    if zoom:
        _plot.plot_centroid_path(traj, ax=axes[0, 1], circle=circle, title=f"centroid (zoom: {extent:.2g} L across)")
    _plot.save(fig, os.path.join(out, "trajectory"), tight=False)
    hist = result.history
    if hist:
        display = _Display(problem, result.scales)
        fig, axes = plt.subplots(2, 1, figsize=(3.4, 4.0), sharex=True, layout="constrained")
        x = np.arange(1, len(hist["step"]) + 1)
        scale = display.ratio if np.isfinite(display.ratio) else 1.0
        feasible_best = np.where(np.asarray(hist["feasible"]) > 0, hist["best_value"], -np.inf)
        so_far = np.maximum.accumulate(feasible_best)
        shown = np.isfinite(so_far)
        axes[0].plot(x[shown], so_far[shown] * scale, color="k", lw=1.6, label="best so far (feasible)")
        axes[0].plot(x, hist["best_value"] * scale, lw=0.8, label="best start at the step")
        axes[0].plot(x, hist["median_value"] * scale, lw=0.8, label="median start")
        axes[0].set_ylabel(f"{display.label}\n({'seed units' if np.isfinite(display.ratio) else 'normalised'})")
        axes[0].legend(fontsize=7, loc="lower right")
        axes[1].semilogy(x, np.maximum(hist["best_violation"], 1e-18))
        axes[1].axhline(float(problem.tol), color="0.5", ls="--", lw=0.8)
        axes[1].annotate("tolerance", (1.0, float(problem.tol)), xycoords=("axes fraction", "data"),
                         xytext=(-3, -2), textcoords="offset points", ha="right", va="top", fontsize=7, color="0.4")
        axes[1].set_ylabel("violation of the best\nstart (normalised)")
        phases = np.asarray(hist.get("phase", ["main"] * len(x)))
        refined = phases == "refine"
        if refined.any():  # where the refinement on the full model starts
            for ax in axes:
                ax.axvline(x[np.argmax(refined)], color="0.6", lw=0.6, ls=":")
        axes[1].set_xlabel("step (refine from dotted line)" if refined.any() else "step")
        _plot.save(fig, os.path.join(out, "convergence"), tight=False)

