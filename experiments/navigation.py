"""Navigation: steering the robot to targets and along a figure-eight, planned and with feedback.

Question. With gaits that all pass through one base shape (so that any sequence of whole
periods is an exact product of per-period rigid motions), how much energy and time does a
gradient-planned sequence save against the baseline "turn in place, swim straight, turn"
built from a library of primitives; how well does a cheap feedback rule, which plans every
period on the small-amplitude theory, reach targets on the full model (model mismatch) and
under thermal noise, against robot size?

Method. RPY, `delta = 3R/(4L) = 0.1`, base shape equilateral `(1, 1, 1)`, one harmonic,
amplitude bound `eps = 0.15` (`tj.Family`). Library (`tj.build_library`): fastest and most
efficient straight swimmers, turns of radius 0.05 L, rotors both ways, a sideways swimmer,
each matched exactly on the full model. Targets at a few thousandths of `L` (the robot swims
`4e-4 L` and turns `0.02-0.03 rad` per period at most). For each target: the baseline
(`tj.baseline`, fastest straight leg), the plan with the least energy in the baseline's
number of periods (`tj.plan`, the baseline among its starts), and the plan in half the
periods (time). Figure-eight: waypoints on a lemniscate (heading along the tangent), each
segment planned from the pose the previous one reached; the same waypoints followed by
feedback (each waypoint a target, switching at arrival). Feedback (`tj.feedback`): the
theory's cheapest stroke of `log(g^-1 g*) / 2 pi`, executed on the full model; its
open-loop counterpart is the theory's constant-twist arc (`tj.arc_start`,
`tj.open_loop`). Noise: per-period stochastic map (`tj.period_noise`) at
`kT = tj.thermal_energy(robot, length=L, omega=30 1/s)` in water at 20 C, robots of
`L` = 20 to 500 microns; success = within `2e-4 L` and `0.01 rad` of the target at a
period start within 120 periods; the Peclet number `Pe = V L / D` of the fastest straight
primitive (`PeriodNoise.abp`).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import _common as C
from _common import tj

NAME = "navigation"
DELTA, EPS, OMEGA = 0.1, 0.15, 30.0
TOL = dict(tol_position=2e-4, tol_angle=1e-2)  # feedback and noise
PLAN_TOL = dict(tol_position=1e-5, tol_angle=1e-4)
TARGETS = [(0.002, 0.001, 0.3), (0.001, -0.002, -0.5), (-0.001, 0.0015, 1.0), (0.0025, 0.0, 0.0)]


def _lemniscate(n, a):
    """`n` waypoints on `x = a sin t, y = a sin t cos t`, heading along the tangent."""
    t = 2 * np.pi * (np.arange(1, n + 1)) / n
    x, y = a * np.sin(t), a * np.sin(t) * np.cos(t)
    dx, dy = a * np.cos(t), a * np.cos(2 * t)
    return np.stack([x, y, np.unwrap(np.arctan2(dy, dx))], axis=1)


def main(argv=None):
    p = C.parser(NAME, __doc__)
    p.add_argument("--robots", type=C.COUNT, default=None, help="robots per noise level (default 64, quick 12)")
    args = C.parse(p, NAME, argv)
    quick = args.quick
    robot = tj.Robot.from_delta(DELTA, "rpy")
    family = tj.Family(robot, eps=EPS)
    model = tj.StrokeModel(family)
    lib = tj.build_library(family, turn_radius=0.05, model=model)
    lib.save(args.out / "library")
    files = [C.write_table(args.out, "primitives", lib.describe())]
    steps, starts = (60, 3) if quick else (200, 6)
    # Quick mode compiles as few programs as it can (each costs 10-20 s here): one feedback
    # program (8 robots, 120 periods) for every feedback run, no half-time plan, the noise
    # study reusing the first target's plan, two waypoints of the figure-eight.
    fb_robots = 8 if quick else 1

    # -- targets: plan against baseline, energy and time --------------------------------
    rows = []
    targets = TARGETS[:1] if quick else TARGETS
    start = jnp.zeros(3)
    shown = None
    for tgt in targets:
        tgt = jnp.asarray(tgt)
        base = tj.baseline(lib, start, tgt)
        eff = tj.baseline(lib, start, tgt, straight="efficient")
        pl = tj.plan(family, start, tgt, base.periods, starts=starts, steps=steps, init=(base,), stroke_model=model,
                     **PLAN_TOL)
        n_half = max(1, base.periods // 2)
        half = None if quick else tj.plan(family, start, tgt, n_half, starts=starts, steps=steps,
                                          init=_fitted(lib, start, tgt, n_half), stroke_model=model, **PLAN_TOL)
        arc = tj.arc_start(model, start, tgt, base.periods)
        arc_run = tj.open_loop(family, arc, start, tgt, robots=fb_robots, **TOL)  # noise-free: all alike
        fb = tj.feedback(model, start, tgt, periods=120, robots=fb_robots, **TOL)
        arc_end = np.asarray(arc_run.poses[0, -1])
        rows.append(dict(
            target=str(tuple(float(x) for x in tgt)), baseline_periods=base.periods,
            baseline_energy=float(base.energy), efficient_baseline_periods=eff.periods,
            efficient_baseline_energy=float(eff.energy), plan_reached=pl.reached, plan_energy=float(pl.energy),
            plan_energy_over_baseline=float(pl.energy) / float(base.energy),
            half_periods=None if half is None else half.sequence.periods,
            half_reached=None if half is None else half.reached,
            half_energy=None if half is None else float(half.energy),
            half_energy_over_baseline=None if half is None else float(half.energy) / float(base.energy),
            theory_arc_miss=float(np.hypot(arc_end[0] - tgt[0], arc_end[1] - tgt[1])),
            theory_arc_angle_miss=float(abs(arc_end[2] - tgt[2])),
            feedback_reached=bool(fb.reached[0]), feedback_periods=int(fb.arrival[0]),
            feedback_energy=float(fb.energy[0]), feedback_energy_over_baseline=float(fb.energy[0]) / float(base.energy)))
        if shown is None:
            shown = (tgt, base, pl, half, fb)
            first_plan = pl
    files.append(C.write_table(args.out, "targets", rows))

    fig, ax = C.figure(3.2)
    tgt, base, pl, half, fb = shown
    tj.plot_navigation([("baseline", base.chain.poses, None, {"color": "tab:orange"}),
                        ("plan, same time", pl.sequence.chain.poses, None, {"color": "tab:blue"})]
                       + ([] if half is None else [("plan, half the time", half.sequence.chain.poses, None,
                                                    {"color": "tab:green"})])
                       + [("feedback (theory)", fb.poses[0, : int(fb.arrival[0]) + 1], None, {"color": "tab:purple"})],
                       ax=ax, target=tgt, shrink=0.08, glyphs=6,
                       title=f"plan / baseline energy: {float(pl.energy) / float(base.energy):.2f} (same time)"
                       + ("" if half is None else f",\n{float(half.energy) / float(base.energy):.2f} (half the time)"))
    files += C.save_figure(fig, args.out, "target")

    # -- figure-eight ---------------------------------------------------------------------
    # Heading changes of about 2 pi / n_way per segment at most 0.03 rad per period.
    n_way, per_seg, size8 = (4, first_plan.sequence.periods, 0.004) if quick else (8, 40, 0.006)
    way = _lemniscate(n_way, size8)[: 2 if quick else n_way]
    n_way = len(way)
    pose = jnp.zeros(3)
    planned = [np.zeros((1, 3))]
    e_plan = e_base = 0.0
    n_base = 0
    seg_ok = True
    for w in way:
        w = jnp.asarray(w)
        b = tj.baseline(lib, pose, w)
        e_base += float(b.energy)
        n_base += b.periods
        pl8 = tj.plan(family, pose, w, per_seg, starts=starts, steps=steps, init=_fitted(lib, pose, w, per_seg),
                      stroke_model=model, **PLAN_TOL)
        seg_ok &= pl8.reached
        e_plan += float(pl8.energy)
        planned.append(np.asarray(pl8.sequence.chain.poses[1:]))
        pose = pl8.sequence.chain.end
    planned = np.concatenate(planned)

    def follow(kT, robots, key):
        """Feedback through the waypoints: each a target, switching when all robots arrived
        or after 150 periods; returns the path of every robot and the arrival fraction per
        waypoint."""
        poses = jnp.zeros((robots, 3))
        paths, fractions = [np.asarray(poses)[:, None]], []
        for i, w in enumerate(way):
            run = tj.feedback(model, poses, jnp.asarray(w), periods=120 if quick else 150, robots=robots, kT=kT,
                              key=key + i, **TOL)
            fractions.append(run.success_rate)
            paths.append(np.asarray(run.poses[:, 1:]))
            poses = run.poses[:, -1]
        return np.concatenate(paths, axis=1), fractions

    clean, clean_frac = follow(0.0, fb_robots, 0)
    size_fig8 = 100e-6
    kT8 = tj.thermal_energy(robot, length=size_fig8, omega=OMEGA)
    noisy, noisy_frac = follow(kT8, 8 if quick else 4, 10)
    fig, ax = C.figure(3.6)
    thin = {"marker": "", "lw": 0.5, "glyphs": 0}
    tj.plot_navigation([(f"feedback, {size_fig8 * 1e6:.0f} um robot", noisy[0], None, dict(thin, color="tab:red")),
                        ("feedback, no noise", clean[0], None, dict(thin, color="tab:purple")),
                        ("planned (exact)", planned, None, {"color": "tab:blue", "marker": "", "lw": 1.0})],
                       ax=ax, glyphs=n_way + 1, shrink=0.06,
                       legend=dict(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=6),
                       title=f"figure-eight, {n_way} waypoints (+)\nplan / baseline: energy {e_plan / e_base:.2f}, "
                       f"time {n_way * per_seg / n_base:.2f}")
    ax.plot(way[:, 0], way[:, 1], "k+", ms=5)
    for r in noisy[1:4]:  # at most four noisy robots drawn: more hide the plan
        ax.plot(r[:, 0], r[:, 1], lw=0.3, color="tab:red", alpha=0.4)
    files += C.save_figure(fig, args.out, "figure_eight", tight=True)  # the legend below the axes

    # -- noise: success against size --------------------------------------------------------
    sizes = [20e-6, 500e-6] if quick else [20e-6, 50e-6, 100e-6, 200e-6, 500e-6]
    robots = args.robots or (8 if quick else 64)
    tgt = jnp.asarray(TARGETS[0])
    pl = first_plan  # the plan of this target above
    fastest = lib.gait("fastest")
    unit = tj.period_noise(fastest, robot, 1.0)
    d_unit, dr_unit, v, _ = (float(x) for x in unit.abp())
    noise_rows = []
    for L in sizes:
        kT = float(tj.thermal_energy(robot, length=L, omega=OMEGA))
        fb = tj.feedback(model, start, tgt, periods=120, robots=robots, kT=kT, key=1, **TOL)
        ol = tj.open_loop(family, pl.sequence, start, tgt, robots=robots, kT=kT, key=2, **TOL)
        noise_rows.append(dict(
            L_um=L * 1e6, kT=kT, Peclet=float(tj.peclet(v, d_unit * kT)),
            noise_per_period_L=math.sqrt(float(jnp.trace(unit.covariance[:2, :2])) * kT),
            feedback_success=fb.success_rate, feedback_mean_periods=fb.mean_arrival(),
            feedback_se=math.sqrt(fb.success_rate * (1 - fb.success_rate) / robots),
            open_loop_success=ol.success_rate, robots=robots))
    files.append(C.write_table(args.out, "noise", noise_rows))
    fig, ax = C.figure(2.6)
    pe = [r["Peclet"] for r in noise_rows]
    ax.errorbar(pe, [r["feedback_success"] for r in noise_rows], yerr=[r["feedback_se"] for r in noise_rows],
                marker="o", label="feedback (theory-planned)")
    ax.plot(pe, [r["open_loop_success"] for r in noise_rows], "s--", label="open-loop plan (exact)")
    for r in noise_rows:  # labels above the points near 0, below those near 1
        up = r["feedback_success"] < 0.5
        ax.annotate(f"{r['L_um']:.0f} um", (r["Peclet"], r["feedback_success"]), fontsize=6,
                    xytext=(-4, 7 if up else -11), textcoords="offset points")
    ax.set_xscale("log")
    ax.margins(x=0.12)
    ax.set_xlabel("Peclet number V L / D of the fastest primitive")
    ax.set_ylabel(f"reached within {TOL['tol_position']:g} L")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(loc="center right")
    files += C.save_figure(fig, args.out, "success_vs_peclet")

    summary = dict(
        files=files,
        targets=rows,
        figure_eight=dict(waypoints=n_way, periods_per_segment=per_seg, planned_reached_all=bool(seg_ok),
                          planned_energy=e_plan, baseline_energy=e_base, baseline_periods=n_base,
                          energy_over_baseline=e_plan / e_base, time_over_baseline=n_way * per_seg / n_base,
                          feedback_no_noise_fractions=clean_frac, feedback_noisy_fractions=noisy_frac,
                          noisy_size_um=size_fig8 * 1e6),
        noise=noise_rows,
        library=lib.describe(),
    )
    return C.write_summary(args, summary)


def _fitted(lib, start, target, periods):
    """The baseline fitted into `periods` periods as a start of the plan (`tj.baseline`),
    or none where the amplitude bound does not allow it."""
    try:
        return (tj.baseline(lib, start, target, periods=periods),)
    except ValueError:
        return ()


if __name__ == "__main__":
    C.run(main, NAME)
