"""Ptolemaic orbits: the sphere paths and the centroid of a rotating robot over many periods.

Question. The seed (eqs. circle, eqn-X-final and discussion (i)) predicts that a robot with
`Omega != 0` turns at constant rate while its centroid runs round a circle of radius
`delta L sqrt(A^2+B^2)/(9|D|)`, so each sphere traces an epicycloid (a "Ptolemaic"
orbit). Is the exact orbit such a circle, and how large is it compared with the asymptotic
predictions at finite amplitude?

Method. The seed's generic gait (no symmetry) at peak relative amplitude `eps` (default
0.25), RPY spheres, `delta = 0.1`. `tj.simulate(..., compose=True)` integrates one period
with diffrax and maps it forward with the exact per-period rigid motion; `tj.mean_motion`
gives the exact circle (fixed point of the per-period map and radius `|V_bar|/|Omega_bar|`).
A direct integration over a few periods (`compose=False`) checks the composition. The
asymptotic circles: the corrected seed surrogate (`tj.paper_surrogate`, first order in
`delta`, centre `X + i V/Omega` from the start with the seed's mean axis) and the
generalised small-amplitude theory (`tj.small_amplitude`, exact in `delta`). A table over
`eps` compares `Omega` and the radius.

Headline (full run, generic gait, `eps = 0.25`, RPY, `delta = 0.1`, 150 periods = two
turns). The centroid at every period start lies on the exact circle to 6e-15 L (1e-15 L for
the directly integrated periods): it is a circle, of radius 0.0263 L, with
`Omega = 0.01334`. The asymptotic radii do not depend on `eps`, the exact one grows with it:
the seed's circle (0.0177 L) is 33% too small and the small-amplitude theory's (0.0189 L)
28% too small, while their `Omega` is 15.6% and 5.0% too large. At `eps = 0.05` the radius
errors are still 14% and 8.6%: `O(eps)` corrections, large for this two-harmonic gait.
"""

from __future__ import annotations

import math

import numpy as np

import _common as C
from _common import tj

NAME = "ptolemaic_orbits"


def _circle(ax, centre, radius, **kw):
    t = np.linspace(0, 2 * np.pi, 400)
    return ax.plot(centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t), **kw)


def eps_table(gait_name, eps_list, delta, model):
    """Exact vs asymptotic Omega and radius over eps (one batched quadrature). Returns the
    rows and the batched `(period_summary, paper_surrogate, small_amplitude)`."""
    gaits = tj.stack_gaits([C.seed_gait(gait_name, e) for e in eps_list])
    robot = C.robot(delta, model)
    sim = tj.period_summary(gaits, robot)
    sur = tj.paper_surrogate(gaits, robot)
    sa = C.small_amplitude(gaits, robot)
    rows = []
    for i, e in enumerate(eps_list):
        om, rad = float(sim.mean.omega[i]), float(sim.mean.radius[i])
        rows.append(dict(
            gait=gait_name, model=model, eps=e, delta=delta,
            Omega_exact=om, Omega_seed=float(sur.omega[i]), Omega_small_amplitude=float(sa.omega[i]),
            radius_exact=rad, radius_seed=float(sur.radius[i]), radius_small_amplitude=float(sa.radius[i]),
            err_Omega_seed=abs(float(sur.omega[i]) / om - 1), err_Omega_small_amplitude=abs(float(sa.omega[i]) / om - 1),
            err_radius_seed=abs(float(sur.radius[i]) / rad - 1),
            err_radius_small_amplitude=abs(float(sa.radius[i]) / rad - 1),
            centre_x=float(sim.mean.centre[i, 0]), centre_y=float(sim.mean.centre[i, 1]),
            periods_per_turn=1.0 / abs(om),
        ))
    return rows, (sim, sur, sa)


def main(argv=None):
    p = C.parser(NAME, __doc__)
    p.add_argument("--gait", default="generic", choices=sorted(tj.SEED_GAITS), help="seed gait (default generic)")
    p.add_argument("--eps", type=C.AMPLITUDE, default=0.25, help="peak relative amplitude (default 0.25)")
    p.add_argument("--delta", type=C.DELTA, default=0.1, help="delta = 3R/(4L) (default 0.1)")
    p.add_argument("--model", default="rpy", choices=tj.MODELS)
    p.add_argument("--turns", type=C.POSITIVE, default=2.0, help="turns of the circle to simulate (default 2)")
    args = C.parse(p, NAME, argv)
    samples = 16 if args.quick else 64
    gait = C.seed_gait(args.gait, args.eps)
    robot = C.robot(args.delta, args.model, gait)

    # One batch over eps (the figure's eps among them) for the exact and asymptotic numbers.
    eps_list = [0.1, args.eps] if args.quick else sorted({0.05, 0.1, 0.15, 0.2, 0.25, args.eps})
    rows, (sims, surs, sas) = eps_table(args.gait, eps_list, args.delta, args.model)
    k = eps_list.index(args.eps)
    omega, radius = float(sims.mean.omega[k]), float(sims.mean.radius[k])
    centre = np.asarray(sims.mean.centre[k])
    if not (abs(omega) > 0 and math.isfinite(radius)):
        raise SystemExit(f"gait {args.gait!r} does not rotate (Omega = {omega:g}): no circle to draw")
    # Direct integration (diffrax, every period integrated): the independent check that its
    # period starts lie on the circle of the per-period map.
    few = 3 if args.quick else 5
    direct = tj.simulate(gait, robot, periods=few, compose=False, samples_per_period=samples)
    if args.quick:  # seconds: the direct trajectory is the figure
        periods, traj = few, direct
    else:  # many periods: one period integrated, the rest by the exact per-period map
        periods = max(few, int(math.ceil(args.turns / abs(omega))))
        traj = tj.simulate(gait, robot, periods=periods, compose=True, samples_per_period=samples)
    compose_err = float(np.max(np.abs(np.asarray(direct.poses) - np.asarray(traj.poses[: few * samples + 1]))))
    cen = np.asarray(traj.centroid)
    sph = np.asarray(traj.spheres)
    starts = cen[::samples]  # period starts (the step controller lands on them exactly)
    direct_starts = np.asarray(direct.centroid)[::samples]
    on_circle = np.abs(np.linalg.norm(starts - centre, axis=1) - radius)
    on_circle_direct = np.abs(np.linalg.norm(direct_starts - centre, axis=1) - radius)

    # The asymptotic circles, started from the same pose (X = 0, theta = 0 at tau = 0).
    sur = dict(velocity=np.asarray(surs.velocity[k]), omega=float(surs.omega[k]), radius=float(surs.radius[k]))
    sa = dict(velocity=np.asarray(sas.velocity[k]), omega=float(sas.omega[k]), radius=float(sas.radius[k]))
    # Seed: velocity along the mean axes, which sit at the mean angle relative to the start.
    v_seed = complex(*sur["velocity"]) * np.exp(1j * float(sims.mean_angle[k]))
    c_seed = 1j * v_seed / sur["omega"]
    c_sa = 1j * complex(*sa["velocity"]) / sa["omega"]

    # --- figure 1: the whole orbit (sphere paths, centroid, robot to scale at the start), and
    # a zoom on sphere 1 over the first periods: the epicycles on the deferent circle
    fig, (ax, az) = C.figure(height=5.6, nrows=2, gridspec_kw=dict(height_ratios=[1.25, 1]))
    for i in range(3):
        ax.plot(sph[:, i, 0], sph[:, i, 1], color=C.SPHERE_COLOURS[i], lw=0.3, label=f"sphere {i + 1}")
    ax.plot(cen[:, 0], cen[:, 1], "k-", lw=0.5, label="centroid")
    tri = np.vstack([sph[0], sph[0][:1]])
    ax.plot(tri[:, 0], tri[:, 1], color="0.3", lw=0.7)
    for i in range(3):
        ax.add_patch(C.plt.Circle(sph[0, i], float(robot.radius), color=C.SPHERE_COLOURS[i], alpha=0.4, lw=0))
    _circle(ax, centre, radius, color="k", ls="--", lw=0.7, label="exact circle")
    ax.set_aspect("equal")
    ax.set_xlabel("X / L")
    ax.set_ylabel("Y / L")
    ax.set_title(f"(a) {args.gait} gait, $\\varepsilon$ = {args.eps:g}, $\\delta$ = {args.delta:g}, {args.model}: "
                 f"{periods} periods", fontsize=7)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=5.5, frameon=False)
    zoom = min(periods, 6)
    seg = sph[: zoom * samples + 1, 0]
    az.plot(seg[:, 0], seg[:, 1], color=C.SPHERE_COLOURS[0], lw=0.8, label="sphere 1")
    az.plot(seg[::samples, 0], seg[::samples, 1], "k.", ms=3, label="at period starts")
    arc = np.linspace(0, 2 * np.pi * omega * zoom, 100)  # the mean (deferent) circle of sphere 1
    p0 = seg[0] - centre
    rot = (p0[0] + 1j * p0[1]) * np.exp(1j * arc)
    az.plot(centre[0] + rot.real, centre[1] + rot.imag, "k:", lw=0.6, label="circle through period starts")
    az.set_aspect("equal")
    az.set_xlabel("X / L")
    az.set_ylabel("Y / L")
    az.set_title(f"(b) sphere 1 over the first {zoom} periods: one epicycle per stroke", fontsize=7)
    az.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=5.5, frameon=False)
    files = C.save_figure(fig, args.out, "orbits", tight=True)

    # --- figure 2: zoom on the centroid, with the exact and the asymptotic circles
    fig, ax = C.figure(height=3.2)
    ax.plot(cen[:, 0], cen[:, 1], color="0.55", lw=0.4, label="centroid path")
    ax.plot(starts[:, 0], starts[:, 1], "k.", ms=2.0, label="centroid at period starts")
    _circle(ax, centre, radius, color="k", ls="--", lw=0.8, label=f"exact circle, r = {radius:.4f} L")
    _circle(ax, (c_seed.real, c_seed.imag), sur["radius"], color="tab:orange", lw=0.8,
            label=f"seed (corrected), r = {sur['radius']:.4f} L")
    _circle(ax, (c_sa.real, c_sa.imag), sa["radius"], color="tab:blue", lw=0.8, ls="-.",
            label=f"small-amplitude theory, r = {sa['radius']:.4f} L")
    ax.plot(*centre, "k+", ms=6)
    ax.plot(0, 0, "ko", ms=3, mfc="none")
    ax.set_aspect("equal")
    ax.set_xlabel("X / L")
    ax.set_ylabel("Y / L")
    ax.set_title("centroid: exact circle (per-period map) and asymptotic circles", fontsize=7)
    ax.legend(fontsize=5.5, loc="lower left", bbox_to_anchor=(0.0, 1.08), ncol=1, frameon=False)
    files += C.save_figure(fig, args.out, "centroid", tight=True)

    # --- table and figure 3: exact vs asymptotic over the amplitude
    fig, ax = C.figure(height=2.4)
    ee = [r["eps"] for r in rows]
    ax.plot(ee, [r["radius_seed"] / r["radius_exact"] for r in rows], "o-", color="tab:orange", ms=3,
            label="radius, seed")
    ax.plot(ee, [r["radius_small_amplitude"] / r["radius_exact"] for r in rows], "s-.", color="tab:blue", ms=3,
            label="radius, small-amplitude")
    ax.plot(ee, [r["Omega_seed"] / r["Omega_exact"] for r in rows], "o:", color="tab:orange", ms=3, mfc="none",
            label=r"$\Omega$, seed")
    ax.plot(ee, [r["Omega_small_amplitude"] / r["Omega_exact"] for r in rows], "s:", color="tab:blue", ms=3,
            mfc="none", label=r"$\Omega$, small-amplitude")
    ax.axhline(1, color="k", lw=0.5)
    ax.set_xlabel(r"peak relative amplitude $\varepsilon$")
    ax.set_ylabel("asymptotic / exact")
    ax.set_title(f"{args.gait} gait, $\\delta$ = {args.delta:g}, {args.model}", fontsize=7)
    ax.legend(fontsize=5.5)
    files += C.save_figure(fig, args.out, "asymptotic_vs_exact")
    rows_main = dict(
        gait=args.gait, model=args.model, eps=args.eps, delta=args.delta, periods=periods,
        Omega_exact=omega, radius_exact=radius, centre_x=centre[0], centre_y=centre[1],
        Omega_seed=sur["omega"], radius_seed=sur["radius"], centre_seed_x=c_seed.real, centre_seed_y=c_seed.imag,
        Omega_small_amplitude=sa["omega"], radius_small_amplitude=sa["radius"],
        centre_sa_x=c_sa.real, centre_sa_y=c_sa.imag,
        max_period_start_off_circle=float(on_circle.max()),
        max_direct_period_start_off_circle=float(on_circle_direct.max()),
        compose_vs_direct_max=compose_err,
    )
    files += [C.write_table(args.out, "orbit", [rows_main]), C.write_table(args.out, "eps_sweep", rows)]
    return C.write_summary(args, dict(orbit=rows_main, eps_sweep=rows, files=files))


if __name__ == "__main__":
    s = C.run(main, NAME)
    o = s["orbit"]
    print(f"Omega exact {o['Omega_exact']:.6g}, seed {o['Omega_seed']:.6g}, small-amplitude {o['Omega_small_amplitude']:.6g}")
    print(f"radius exact {o['radius_exact']:.6g} L, seed {o['radius_seed']:.6g} L, small-amplitude "
          f"{o['radius_small_amplitude']:.6g} L; {o['periods']} periods")
    print(f"period starts off the exact circle by at most {o['max_period_start_off_circle']:.2e} L "
          f"(direct integration: {o['max_direct_period_start_off_circle']:.2e} L); "
          f"composed vs direct integration {o['compose_vs_direct_max']:.2e}")
    print(f"wall time {s['wall_time_s']} s -> {s['out']}")
