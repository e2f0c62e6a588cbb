"""Thermal noise: below which size can the triangular robot not out-swim diffusion?

Question. In water at room temperature, thermal agitation translates and turns the robot by
its rigid-body mobility (fluctuation-dissipation, `trijax._noise`). How do its Peclet number
`Pe = V L / D` and its long-time effective diffusivity `D_eff` depend on its size `L`, for
the seed's gaits and for the small-amplitude optimal stroke, where is the crossover, and is
the gait that is fastest without noise still the best at reaching a distance in a fixed
time when the robot is small?

Method. RPY, `delta = 3R/(4L) = 0.1`; the seed's isosceles gait at peak relative amplitude
`eps = 0.2`, its fixed-angle gait and the small-amplitude optimal stroke of speed per power
(`tj.optimal_stroke`) at the same mean power, and a passive triangle; stroke
`omega = 30 1/s` (the seed's), water at 20 C, `T = 293.15 K`; sizes `L` (the mean side)
from 0.3 to 30 microns. `tj.period_noise` gives the exact per-period motion and the
per-period noise covariance (proportional to `kT`, so one quadrature per gait serves every
size; `kT / (6 pi eta R L^2 omega)` scales as `L^-3`). The equivalent active Brownian
particle (`PeriodNoise.abp`: `D`, `D_r`, `V`, `Omega`) gives `Pe` and
`D_eff = D + V^2 D_r / (2 (D_r^2 + Omega^2))` at every size; the crossovers are `Pe = 1`
and `D_eff = 2 D` (active transport as large as the passive one). Ensembles of the
per-period map (`tj.random_walk`) check `D_eff` (time-averaged MSD at a lag with
`D_r t ~ 3`, error bars one standard error over robots) where the map is valid
(rotational variance per period `Sigma_thth < 0.2`), and give the fraction of robots that
get `REACH_L = 2` body lengths away from the start within `REACH_S = 240` seconds (poses
every 5 periods, 2 in quick runs). The full run also
checks the map against the resolved SDE (`tj.brownian_trajectories`) at the optimal
stroke's crossover size.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

import _common as C
from _common import tj

NAME = "thermal_noise"
OMEGA = 30.0
EPS = 0.2
DELTA = 0.1
REACH_L, REACH_S = 2.0, 240.0  # body lengths, seconds


OPT = "optimal stroke (max V/<P>)"


def _gaits(eps, robot):
    """The seed's isosceles gait at `eps`, and the fixed-angle gait and the small-amplitude
    optimum of speed per power rescaled to the same mean power (the fair comparison: at
    equal power the noise-free optimum is the fastest), plus a passive triangle."""
    iso = C.seed_gait("isosceles", eps)
    power = float(tj.period_summary(iso, robot).mean_power)
    opt = tj.optimal_stroke(np.ones(3), robot, "speed", amplitude=eps, direction=0.0).gait
    gaits = {
        "isosceles (seed)": iso,
        "fixed-angle (seed)": C.at_power(C.seed_gait("fixed-angle", eps), robot, power)[0],
        OPT: C.at_power(opt, robot, power)[0],
        "passive (no stroke)": tj.Gait(np.ones(3), np.zeros((3, 1))),
    }
    return {k: g.with_harmonics(3) for k, g in gaits.items()}


def _scaled(noise1, kts, idx):
    """`PeriodNoise` of the gaits `idx` (axis 0) at every `kT` (axis 1) from the one at
    `kT = 1`: Sigma is linear in kT. (`kT` field: 1, the scale is in the covariance.)"""
    k = jnp.asarray(kts)[None, :]
    net, cov, chol, mob = (x[np.asarray(idx)] for x in (noise1.net, noise1.covariance, noise1.cholesky, noise1.mobility))
    return tj.PeriodNoise(
        net=jnp.broadcast_to(net[:, None, :], (net.shape[0], k.shape[1], 3)),
        covariance=cov[:, None] * k[..., None, None],
        cholesky=chol[:, None] * jnp.sqrt(k)[..., None, None],
        mobility=jnp.broadcast_to(mob[:, None], (net.shape[0], k.shape[1], 3, 3)),
        kT=jnp.asarray(1.0),
    )


def _crossing(x, y, level):
    """First `x` (log-log interpolation) where `y` rises through `level`."""
    above = np.nonzero(y >= level)[0]
    if not above.size or above[0] == 0:
        return float("nan")
    i = above[0]
    lx, ly = np.log(x[i - 1 : i + 1]), np.log(y[i - 1 : i + 1])
    return float(np.exp(lx[0] + (math.log(level) - ly[0]) * (lx[1] - lx[0]) / (ly[1] - ly[0])))


def main(argv=None):
    p = C.parser(NAME, __doc__)
    p.add_argument("--robots", type=C.COUNT, default=None, help="robots per ensemble (default 1000, quick 200)")
    p.add_argument("--seed", type=C.SEED, default=0)
    args = C.parse(p, NAME, argv)
    quick = args.quick
    robots = args.robots or (200 if quick else 1000)
    robot = tj.Robot.from_delta(DELTA, "rpy")
    gaits = _gaits(EPS, robot)
    names = list(gaits)
    batch = tj.stack_gaits(list(gaits.values()))
    noise1 = tj.period_noise(batch, robot, 1.0)  # Sigma at kT = 1
    d1, dr1, v, om = (np.asarray(x) for x in noise1.abp())
    rot1 = np.asarray(noise1.rotation_variance)

    sizes = np.geomspace(0.3e-6, 30e-6, 13 if quick else 41)
    kt = np.array([tj.thermal_energy(robot, length=float(L), omega=OMEGA) for L in sizes])
    rows, curves = [], {}
    for i, name in enumerate(names):
        d, dr = kt * d1[i], kt * dr1[i]
        deff = np.asarray(tj.abp_diffusivity(d, dr, v[i], om[i]))
        pe = v[i] / d
        curves[name] = dict(pe=pe, ratio=deff / d, deff_si=deff * sizes**2 * OMEGA, d_si=d * sizes**2 * OMEGA)
        for j, L in enumerate(sizes):
            rows.append(dict(gait=name, L_um=L * 1e6, kT=kt[j], V_L_per_s=v[i] * OMEGA, Omega_rad_per_s=om[i] * OMEGA,
                             D_m2_per_s=d[j] * L**2 * OMEGA, D_r_per_s=dr[j] * OMEGA,
                             D_eff_m2_per_s=deff[j] * L**2 * OMEGA, Peclet=pe[j], D_eff_over_D=deff[j] / d[j],
                             rotation_variance_per_period=kt[j] * rot1[i]))
    files = [C.write_table(args.out, "size_sweep", rows)]
    cross = {n: dict(L_Pe1_um=1e6 * _crossing(sizes, curves[n]["pe"], 1.0),
                     L_Deff2D_um=1e6 * _crossing(sizes, curves[n]["ratio"], 2.0)) for n in names if "passive" not in n}
    for n in cross:
        L = cross[n]["L_Pe1_um"] * 1e-6
        cross[n]["rotation_variance_at_Pe1"] = tj.thermal_energy(robot, length=L, omega=OMEGA) * rot1[names.index(n)]

    # Ensembles of the per-period map where it is valid: D_eff with error bars.
    sim_sizes = np.array([1.5e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6, 8e-6]) if not quick else np.array([2e-6, 4e-6])
    sim_kt = np.array([tj.thermal_energy(robot, length=float(L), omega=OMEGA) for L in sim_sizes])
    active = [n for n in names if "passive" not in n]
    idx = np.array([names.index(n) for n in active])
    noise = _scaled(noise1, sim_kt, idx)
    key = jax.random.key(args.seed)
    every = 2 if quick else 5  # reaching is detected on poses every `every` periods
    reach_periods = every * int(math.ceil(REACH_S * OMEGA / (2 * math.pi) / every))
    reach_noise = _scaled(noise1, sim_kt, np.arange(len(names)))
    rw = tj.random_walk(reach_noise, jax.random.fold_in(key, 1), reach_periods, robots, save_every=every)
    if quick:  # one ensemble for both (the lags below are then clipped to half the run)
        walk, save = tj.Walk(times=rw.times, poses=rw.poses[idx]), every
    else:
        save = 20
        walk = tj.random_walk(noise, key, 3000, robots, save_every=save)
    sim_rows = []
    for a, n in enumerate(active):
        for b, L in enumerate(sim_sizes):
            i = names.index(n)
            d, dr = sim_kt[b] * d1[i], sim_kt[b] * dr1[i]
            dt = float(walk.times[1])
            lag = int(np.clip(round(3.0 / (dr * dt)), 1, (walk.times.size - 1) // 2))
            est, err = (float(x) for x in tj.effective_diffusivity(walk.poses[a, b], walk.times, lag))
            theory = float(tj.abp_msd(lag * dt, d, dr, v[i], om[i])) / (4 * lag * dt)
            sim_rows.append(dict(gait=n, L_um=L * 1e6, lag_periods=lag * save, D_r_t=dr * lag * dt,
                                 D_eff_sim=est, D_eff_sim_se=err, D_eff_abp_at_lag=theory,
                                 z=(est - theory) / err, D_eff_sim_m2_per_s=est * L**2 * OMEGA,
                                 D_eff_sim_se_m2_per_s=err * L**2 * OMEGA,
                                 rotation_variance_per_period=sim_kt[b] * rot1[i]))
    files.append(C.write_table(args.out, "map_ensembles", sim_rows))

    # Reaching REACH_L body lengths within REACH_S seconds (every gait, passive included).
    reach_sizes = sim_sizes
    dist = np.asarray(jnp.max(jnp.linalg.norm(rw.positions, axis=-1), axis=-1))  # (gaits, sizes, R)
    reach = (dist >= REACH_L).mean(axis=-1)
    reach_rows = [dict(gait=n, L_um=L * 1e6, fraction=float(reach[i, j]),
                       se=float(math.sqrt(max(reach[i, j] * (1 - reach[i, j]), 1e-300) / robots)))
                  for i, n in enumerate(names) for j, L in enumerate(reach_sizes)]
    files.append(C.write_table(args.out, "reach", reach_rows))
    best = {f"{L * 1e6:g} um": names[int(np.argmax(reach[:, j]))] for j, L in enumerate(reach_sizes)}

    # Full runs: the resolved SDE against the map at the optimal stroke's crossover size.
    sde_check = None
    if not quick:
        n = OPT
        i = names.index(n)
        L = cross[n]["L_Pe1_um"] * 1e-6
        kT = tj.thermal_energy(robot, length=L, omega=OMEGA)
        g = jax.tree_util.tree_map(lambda x: x[i], batch)
        per = 40
        tr = tj.brownian_trajectories(g, robot, kT, jax.random.fold_in(key, 2), periods=per, realisations=robots,
                                      steps_per_period=32, brownian="grid")
        nz = tj.period_noise(g, robot, kT)
        wk = tj.random_walk(nz, jax.random.fold_in(key, 3), per, robots)
        m_sde, e_sde = (float(x[-1]) for x in tj.msd(tr.poses))
        m_map, e_map = (float(x[-1]) for x in tj.msd(wk.poses))
        sde_check = dict(L_um=L * 1e6, kT=kT, periods=per, msd_sde=m_sde, msd_sde_se=e_sde, msd_map=m_map,
                         msd_map_se=e_map, var_theta_sde=float(np.var(np.asarray(tr.theta[:, -1]))),
                         var_theta_map=float(np.var(np.asarray(wk.theta[:, -1]))))

    # Figures.
    fig, ax = C.figure(2.8)
    for n in names:
        if "passive" in n:
            continue
        (line,) = ax.loglog(sizes * 1e6, curves[n]["pe"], label=n)
        ax.axvline(cross[n]["L_Pe1_um"], color=line.get_color(), lw=0.6, ls=":")
    ax.axhline(1.0, color="k", lw=0.6)
    invalid = sizes[kt * rot1.max() > 0.2]
    if invalid.size:
        ax.axvspan(sizes[0] * 1e6, invalid.max() * 1e6, color="0.9", zorder=0, label=r"map invalid ($\Sigma_{\theta\theta}>0.2$)")
    ax.set_xlabel(r"robot size $L$ [$\mu$m]")
    ax.set_ylabel(r"Peclet number $V L / D$")
    ax.set_title(rf"RPY, $\delta$ = {DELTA}, $\varepsilon$ = {EPS}, $\omega$ = {OMEGA:g}/s, water 20 C"
                 "\n(the three gaits' lines overlap: speeds within 3.5%)", fontsize=6.5)
    ax.legend(loc="upper left")
    files += C.save_figure(fig, args.out, "peclet")

    fig, ax = C.figure(2.8)
    for n in names:
        (line,) = ax.loglog(sizes * 1e6, curves[n]["deff_si"] * 1e12, label=n, ls="--" if "passive" in n else "-")
        pts = [r for r in sim_rows if r["gait"] == n]
        if pts:
            ax.errorbar([r["L_um"] for r in pts], [r["D_eff_sim_m2_per_s"] * 1e12 for r in pts],
                        yerr=[r["D_eff_sim_se_m2_per_s"] * 1e12 for r in pts], fmt="o", ms=2.5, color=line.get_color())
            ax.plot([r["L_um"] for r in pts], [r["D_eff_abp_at_lag"] * (r["L_um"] * 1e-6) ** 2 * OMEGA * 1e12 for r in pts],
                    "x", ms=4, color=line.get_color())
    for n in cross:
        ax.axvline(cross[n]["L_Deff2D_um"], color="0.5", lw=0.5, ls=":")
    ax.set_xlabel(r"robot size $L$ [$\mu$m]")
    ax.set_ylabel(r"$D_\mathrm{eff}$ [$\mu$m$^2$/s]")
    ax.set_title("lines: long-time ABP; dots: map ensembles at a finite lag,\n"
                 "x: ABP MSD/4t at that lag; dotted: D_eff = 2D", fontsize=6.5)
    ax.legend(loc="upper left")
    files += C.save_figure(fig, args.out, "effective_diffusivity")

    fig, ax = C.figure(2.6)
    for i, n in enumerate(names):
        ax.errorbar(reach_sizes * 1e6, reach[i], yerr=[r["se"] for r in reach_rows if r["gait"] == n], marker="o",
                    ms=2.5, label=n, ls="--" if "passive" in n else "-")
    ax.set_xscale("log")
    ax.set_xlabel(r"robot size $L$ [$\mu$m]")
    ax.set_ylabel(f"fraction {REACH_L:g} L away within {REACH_S:g} s")
    ax.legend(loc="best")
    files += C.save_figure(fig, args.out, "reach")

    head = dict(crossovers=cross, reach_best_gait=best, sde_check=sde_check,
                max_abs_z_map_vs_abp=max(abs(r["z"]) for r in sim_rows),
                speeds_L_per_s={n: float(v[i] * OMEGA) for i, n in enumerate(names)})
    return C.write_summary(args, dict(eps=EPS, delta=DELTA, omega=OMEGA, robots=robots, headline=head,
                                      sim=sim_rows, reach=reach_rows, files=files))


if __name__ == "__main__":
    s = C.run(main, NAME)
    h = s["headline"]
    for n, c in h["crossovers"].items():
        print(f"{n:35s} V = {h['speeds_L_per_s'][n]:.4g} L/s; Pe = 1 at L = {c['L_Pe1_um']:.3g} um "
              f"(Sigma_thth {c['rotation_variance_at_Pe1']:.3g}); D_eff = 2D at L = {c['L_Deff2D_um']:.3g} um")
    for r in s["sim"]:
        print(f"  {r['gait']:35s} L = {r['L_um']:.3g} um: D_eff map {r['D_eff_sim']:.4g} +- {r['D_eff_sim_se']:.2g}, "
              f"ABP at lag {r['D_eff_abp_at_lag']:.4g} (z = {r['z']:+.2f})")
    print("best at reaching:", h["reach_best_gait"])
    for r in s["reach"]:
        print(f"  {r['gait']:35s} L = {r['L_um']:.3g} um: {r['fraction']:.3f} +- {r['se']:.3f}")
    print("SDE check:", h["sde_check"])
    print(f"wall time {s['wall_time_s']} s -> {s['out']}")
