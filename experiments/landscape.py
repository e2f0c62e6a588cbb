"""Landscape: speed, rotation and efficiency over all single-harmonic gaits of the
equilateral robot.

Question. Among gaits `side_i = L + eps L r_i cos(tau - phi_i)` (one harmonic; peak relative
amplitude `eps = 0.1`, RPY spheres, `delta = 0.1`), how do the mean speed `|V_bar|`, the
rotation rate `Omega` and the efficiency `|V_bar| / <P>` depend on the amplitude ratios and
phase differences, where do the zero-rotation gaits lie, and where is the optimum?

Method. Cyclic relabelling `(k, l, m) -> (l, m, k)` and a time shift are symmetries, so side
`k` can carry the largest amplitude and phase 0: `r = (1, r2, r3)`, `r2, r3 in [0, 1]`,
`phi = (0, phi2, phi3)` covers every single-harmonic gait. Batched `tj.period_summary` (exact
per-period map and mean power, fixed chunks so one kernel serves all) over (A) the phase
plane `r2 = r3 = 1`, (B) a 4-D grid of `(r2, r3, phi2, phi3)`, (C) the amplitude-ratio
plane `(r2, r3)` at the phases of the best gait of (B), (D) the mirror-symmetric gaits
`l~ = m~` (`r2 = r3`, `phi2 = phi3`) on a fine grid. Zero-rotation gaits of (B) are
located by linear interpolation of `Omega` in `phi3`. Compared with the closed-form
small-amplitude optimum `tj.optimal_stroke(mean, robot, "speed")` and
`"speed-zero-rotation"` (`value` = speed/power at leading order), which is also simulated.

Headline (full run, 358,824 gaits). The closed form's leading-order optimum is a ring of
equally efficient strokes (one per swimming direction; value 0.011209). At `eps = 0.1` the
ring's simulated efficiency varies by 0.12%, from 0.011114 (direction 30 deg, close to the
seed's fixed-angle gait) to 0.011127 at its mirror-symmetric, non-rotating members (which
member `optimal_stroke` returns by default is arbitrary: the top singular value is double); the
best gait found, 0.0111301 (99.30% of the leading-order value), is mirror-symmetric too:
`r = (1, 0.794, 0.794)`, `phi = (0, 74.4, 74.4) deg` (the best 4-D grid point, refined,
is 0.0111300). The seed's fixed-angle gait reaches
98.7%, its isosceles gait 93.2%. With equal amplitudes the zero-rotation set is exactly the
three isosceles lines (`|Omega| < 1e-17` on them).
"""

from __future__ import annotations

import numpy as np

import _common as C
from _common import tj

NAME = "landscape"
TWO_PI = 2 * np.pi


def gaits(eps, r2, r3, p2, p3):
    """Single-harmonic gaits of the equilateral robot (flat parameter arrays)."""
    amp = eps * np.stack([np.ones_like(r2), r2, r3], -1)
    ph = np.stack([np.zeros_like(p2), p2, p3], -1)
    return tj.Gait(np.ones(amp.shape), (amp * np.cos(ph))[..., None], (amp * np.sin(ph))[..., None])


def params_of(gait):
    """`(r2, r3, phi2, phi3)` of a single-harmonic equilateral gait, relabelled cyclically so
    that side k has the largest amplitude (ties: the first), shifted to phase 0."""
    c, s = np.asarray(gait.cos)[:, 0], np.asarray(gait.sin)[:, 0]
    amp0, ph0 = np.hypot(c, s), np.arctan2(s, c)
    best = None
    for i in range(3):  # tj.Gait.relabelled(i): (k, l, m) -> (l, m, k), i times
        idx = np.roll(np.arange(3), -i)
        amp, ph = amp0[idx], ph0[idx]
        if amp[0] < amp0.max() * (1 - 1e-9):
            continue
        q = (amp[1] / amp[0], amp[2] / amp[0], (ph[1] - ph[0]) % TWO_PI, (ph[2] - ph[0]) % TWO_PI)
        if best is None or q[0] > best[0] + 1e-9:  # ties: the larger r2
            best = q
    return best


def evaluate(eps, robot, r2, r3, p2, p3, chunk):
    """Speed, Omega, mean power, efficiency (and the body-frame velocity) of many gaits, `chunk`
    at a time (the last chunk padded, so every call reuses one compiled kernel)."""
    shape = np.shape(r2)
    flat = [np.ravel(np.broadcast_to(x, shape)).astype(float) for x in (r2, r3, p2, p3)]
    n = flat[0].size
    out = {k: np.empty(n) for k in ("speed", "omega", "power", "efficiency", "vx", "vy")}
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        part = [np.pad(x[start:stop], (0, chunk - (stop - start)), mode="edge") for x in flat]
        s = tj.period_summary(gaits(eps, *part), robot)
        k = stop - start
        out["speed"][start:stop] = np.asarray(s.mean.speed)[:k]
        out["omega"][start:stop] = np.asarray(s.mean.omega)[:k]
        out["power"][start:stop] = np.asarray(s.mean_power)[:k]
        out["efficiency"][start:stop] = np.asarray(s.speed_per_power)[:k]
        v = np.asarray(s.mean.velocity)[:k]
        out["vx"][start:stop], out["vy"][start:stop] = v[:, 0], v[:, 1]
    return {k: v.reshape(shape) for k, v in out.items()}


def zero_rotation_crossings(res, r2, r3, p2, p3):
    """Gaits of the 4-D grid (last axis phi3, periodic) where Omega changes sign: linear
    interpolation of speed and efficiency to the crossing. Returns arrays of crossings."""
    om = res["omega"]
    nxt = lambda a: np.roll(a, -1, axis=-1)  # noqa: E731
    sign_change = (om * nxt(om) < 0)
    t = np.where(sign_change, om / np.where(sign_change, om - nxt(om), 1.0), 0.0)
    lerp = lambda a: a + t * (nxt(a) - a)  # noqa: E731
    dphi = p3[1] - p3[0]
    sel = np.nonzero(sign_change)
    return dict(
        r2=np.broadcast_to(r2[:, None, None, None], om.shape)[sel],
        r3=np.broadcast_to(r3[None, :, None, None], om.shape)[sel],
        phi2=np.broadcast_to(p2[None, None, :, None], om.shape)[sel],
        phi3=(np.broadcast_to(p3[None, None, None, :], om.shape) + t * dphi)[sel] % TWO_PI,
        speed=lerp(res["speed"])[sel], efficiency=lerp(res["efficiency"])[sel],
    )


def _wrap_deg(phi):
    """A phase in degrees, wrapped to [-180, 180)."""
    return (np.degrees(phi) + 180.0) % 360.0 - 180.0


def refine(eps, robot, start, key, chunk, steps=(0.05, 0.025, 0.0125), phase_steps=(5.0, 2.5, 1.25), n=7):
    """Zoom in on the maximum of `key` from `start` (a dict with r2, r3, phi2, phi3): local
    `n^4` grids of shrinking spacing, amplitude ratios clipped to [0, 1]."""
    best = dict(start)
    for h, hp in zip(steps, phase_steps):
        off = np.arange(n) - n // 2
        r2 = np.clip(best["r2"] + h * off, 0, 1)
        r3 = np.clip(best["r3"] + h * off, 0, 1)
        p2 = best["phi2"] + np.radians(hp) * off
        p3 = best["phi3"] + np.radians(hp) * off
        G = np.meshgrid(r2, r3, p2, p3, indexing="ij")
        res = evaluate(eps, robot, *G, chunk)
        i = np.unravel_index(np.argmax(res[key]), G[0].shape)
        cand = dict(r2=G[0][i], r3=G[1][i], phi2=G[2][i] % TWO_PI, phi3=G[3][i] % TWO_PI,
                    **{k: res[k][i] for k in res})
        if cand[key] >= best.get(key, -np.inf):
            best = cand
    return best, len(steps) * n**4


def _phase_axes(ax, p2, p3, field, label, cmap, norm=None, zero=None):
    deg = np.degrees
    im = ax.pcolormesh(deg(p2), deg(p3), field.T, cmap=cmap, norm=norm, shading="nearest", rasterized=True)
    if zero is not None:  # periodic extension, so the contour runs across the edges
        e2 = np.concatenate([[p2[-1] - TWO_PI], p2, [p2[0] + TWO_PI]])
        e3 = np.concatenate([[p3[-1] - TWO_PI], p3, [p3[0] + TWO_PI]])
        ax.contour(deg(e2), deg(e3), np.pad(zero, 1, mode="wrap").T, levels=[0.0], colors="k", linewidths=0.7)
    ax.set_xlim(-180, 180)
    ax.set_ylim(-180, 180)
    cb = C.plt.colorbar(im, ax=ax, pad=0.02)
    cb.set_label(label, fontsize=7)
    ax.set_xticks([-180, -90, 0, 90, 180])
    ax.set_yticks([-180, -90, 0, 90, 180])
    ax.set_ylabel(r"phase of $m$, $\varphi_3$ (deg)")
    ax.set_aspect("equal")
    return im


def main(argv=None):
    p = C.parser(NAME, __doc__)
    p.add_argument("--eps", type=C.AMPLITUDE, default=0.1, help="peak relative amplitude (default 0.1)")
    p.add_argument("--delta", type=C.DELTA, default=0.1, help="delta = 3R/(4L) (default 0.1)")
    p.add_argument("--model", default="rpy", choices=tj.MODELS)
    args = C.parse(p, NAME, argv)
    eps = args.eps
    robot = C.robot(args.delta, args.model)
    if args.quick:
        n_phase, n_r, n_p, n_c, chunk = 16, 3, 8, 8, 1024
    else:
        n_phase, n_r, n_p, n_c, chunk = 320, 11, 36, 101, 32768
    count = 0

    # (A) phase plane, equal amplitudes. Phases at cell centres: the exactly non-rotating
    # isosceles lines (two sides in phase) then fall between nodes and the Omega = 0
    # contour is clean; the lines themselves are evaluated separately below.
    pa = (np.arange(n_phase) + 0.5) * TWO_PI / n_phase - np.pi  # [-180, 180) deg
    P2, P3 = np.meshgrid(pa, pa, indexing="ij")
    A = evaluate(eps, robot, np.ones_like(P2), np.ones_like(P2), P2, P3, chunk)
    count += P2.size

    # (B) the 4-D grid
    rb = np.linspace(0.0, 1.0, n_r)
    pb = (np.arange(n_p) + 0.5) * TWO_PI / n_p
    R2, R3, Q2, Q3 = np.meshgrid(rb, rb, pb, pb, indexing="ij")
    B = evaluate(eps, robot, R2, R3, Q2, Q3, chunk)
    count += R2.size
    ib = np.unravel_index(np.argmax(B["efficiency"]), R2.shape)
    best = dict(r2=R2[ib], r3=R3[ib], phi2=Q2[ib], phi3=Q3[ib], **{k: B[k][ib] for k in B})
    isp = np.unravel_index(np.argmax(B["speed"]), R2.shape)
    fastest = dict(r2=R2[isp], r3=R3[isp], phi2=Q2[isp], phi3=Q3[isp], **{k: B[k][isp] for k in B})
    steps = dict(steps=(0.05,), phase_steps=(5.0,), n=3) if args.quick else {}
    best, k1 = refine(eps, robot, best, "efficiency", chunk, **steps)
    fastest, k2 = refine(eps, robot, fastest, "speed", chunk, **steps)
    count += k1 + k2
    zc = zero_rotation_crossings(B, rb, rb, pb, pb)
    jz = int(np.argmax(zc["efficiency"])) if zc["efficiency"].size else None

    # (C) amplitude-ratio plane at the best phases of (B)
    rc = np.linspace(0.0, 1.0, n_c)
    S2, S3 = np.meshgrid(rc, rc, indexing="ij")
    Cc = evaluate(eps, robot, S2, S3, np.full_like(S2, best["phi2"]), np.full_like(S2, best["phi3"]), chunk)
    count += S2.size

    # (D) the mirror-symmetric gaits l~ = m~ (r2 = r3 = r, phi2 = phi3 = phi), finely.
    n_s = (8, 16) if args.quick else (201, 360)
    rs = np.linspace(0.0, 1.0, n_s[0])
    ps = np.arange(n_s[1]) * TWO_PI / n_s[1]
    RS, PS = np.meshgrid(rs, ps, indexing="ij")
    D = evaluate(eps, robot, RS, RS, PS, PS, chunk)
    count += RS.size
    isym = np.unravel_index(np.argmax(D["efficiency"]), RS.shape)
    # ... and zoomed in on its best point (one grid step either way, 41 x 41)
    rz = np.clip(RS[isym] + (rs[1] - rs[0]) * np.linspace(-1, 1, 41), 0, 1)
    pz = PS[isym] + (ps[1] - ps[0]) * np.linspace(-1, 1, 41)
    RZ, PZ = np.meshgrid(rz, pz, indexing="ij")
    Dz = evaluate(eps, robot, RZ, RZ, PZ, PZ, chunk)
    count += RZ.size
    iz = np.unravel_index(np.argmax(Dz["efficiency"]), RZ.shape)
    symmetric = dict(r2=RZ[iz], r3=RZ[iz], phi2=PZ[iz] % TWO_PI, phi3=PZ[iz] % TWO_PI, **{k: Dz[k][iz] for k in Dz})

    # The isosceles lines of the phase plane: phi2 = 0, phi3 = 0, phi2 = phi3.
    line = np.arange(n_phase) * TWO_PI / n_phase
    zeros = np.zeros_like(line)
    iso = evaluate(eps, robot, np.ones(3 * n_phase), np.ones(3 * n_phase), np.concatenate([zeros, line, line]),
                   np.concatenate([line, zeros, line]), chunk)
    count += 3 * n_phase

    # Closed-form optimal strokes (leading order), mapped to the parameters and simulated.
    def simulate_gaits(gs):
        """Speed, Omega, power, efficiency of single-harmonic gaits at amplitude eps, through
        the chunked kernel (relabelling and time shift leave these four unchanged)."""
        q = np.array([params_of(g) for g in gs]).T
        res = evaluate(eps, robot, *q, chunk)
        return [dict(speed=res["speed"][i], omega=res["omega"][i], power=res["power"][i],
                     efficiency=res["efficiency"][i]) for i in range(len(gs))]

    strokes = {}
    # (Quick: one compiled variant of optimal_stroke; the zero-rotation one is checked in full runs.)
    # (Quick: one compiled variant of optimal_stroke, the direction-0 member, which
    # dimensional_estimate.py uses too.)
    pick = dict(direction=0.0) if args.quick else {}
    for obj in ("speed",) if args.quick else ("speed", "speed-zero-rotation"):
        st = tj.optimal_stroke(np.ones(3), robot, obj, amplitude=eps, **pick)
        q = params_of(st.gait)
        sim = simulate_gaits([st.gait])[0]
        strokes[obj] = dict(value=float(st.value), r2=q[0], r3=q[1], phi2=q[2], phi3=q[3],
                            sim_efficiency=sim["efficiency"], sim_speed=sim["speed"],
                            sim_omega=sim["omega"], theory_omega=float(st.twist[2]),
                            # which member of the degenerate ring the library returned:
                            direction_deg=float(np.degrees(np.arctan2(st.twist[1], st.twist[0]))))
    # Degeneracy: at leading order every swimming direction (in the body frame) is equally good
    # (3-fold symmetry); mirror and time reversal make 60 degrees a full period of directions.
    dirs = np.radians([]) if args.quick else np.radians(np.arange(0.0, 61.0, 5.0))
    ring = [tj.optimal_stroke(np.ones(3), robot, "speed", amplitude=eps, direction=a)
            for a in dirs]
    ring_values = np.array([float(s.value) for s in ring])
    ring_summ = simulate_gaits([s.gait for s in ring]) if ring else []
    ring_sim = np.array([r["efficiency"] for r in ring_summ])
    ring_params = [params_of(s.gait) for s in ring]
    # Seed gaits for reference, at the same peak amplitude.
    seeds = {}
    names = ("isosceles", "fixed-angle", "travelling-wave")
    for g, s in zip(names, simulate_gaits([C.seed_gait(g, eps) for g in names])):
        seeds[g] = dict(speed=s["speed"], omega=s["omega"], efficiency=s["efficiency"],
                        params=params_of(C.seed_gait(g, eps)))

    # ---------------------------------------------------------------- figures
    files = []
    deg = np.degrees
    fig, axes = C.figure(height=7.4, nrows=3, sharex=True)
    om_max = np.max(np.abs(A["omega"]))
    _phase_axes(axes[0], pa, pa, A["speed"] / eps**2, r"$|\bar V| / (\varepsilon^2 L\omega)$", "viridis",
                zero=A["omega"])
    _phase_axes(axes[1], pa, pa, A["omega"] / eps**2, r"$\bar\Omega / (\varepsilon^2\omega)$", "RdBu_r",
                norm=C.matplotlib.colors.Normalize(-om_max / eps**2, om_max / eps**2), zero=A["omega"])
    _phase_axes(axes[2], pa, pa, A["efficiency"], r"$|\bar V| / \langle P\rangle$ (units $1/(6\pi\eta R L\omega)$)",
                "magma", zero=A["omega"])
    marks = {"isosceles": "s", "travelling-wave": "^"}
    for ax in axes:
        for g, mk in marks.items():
            q = seeds[g]["params"]
            ax.plot(_wrap_deg(q[2]), _wrap_deg(q[3]), mk, mfc="w", mec="k", ms=4, label=g)
        ia = np.unravel_index(np.argmax(A["efficiency"]), P2.shape)
        ax.plot(deg(P2[ia]), deg(P3[ia]), "*", color="c", ms=6, mec="k", mew=0.4, label="best on this plane")
    axes[0].legend(fontsize=5.5, loc="upper right", framealpha=0.85)
    axes[0].set_title(f"equal amplitudes $r_2 = r_3 = 1$; black: $\\bar\\Omega = 0$ "
                      f"($\\varepsilon$ = {eps:g}, $\\delta$ = {args.delta:g}, {args.model})", fontsize=6.5)
    axes[2].set_xlabel(r"phase of $l$, $\varphi_2$ (deg); phase of $k$ = 0")
    files += C.save_figure(fig, args.out, "phase_plane", tight=True)

    fig, axes = C.figure(height=5.2, nrows=2, sharex=True)
    for ax, key, lab, cmap in ((axes[0], "efficiency", r"$|\bar V|/\langle P\rangle$", "magma"),
                               (axes[1], "omega", r"$\bar\Omega / (\varepsilon^2\omega)$", "RdBu_r")):
        field = Cc[key] / (eps**2 if key == "omega" else 1.0)
        norm = None
        if key == "omega":
            m = np.max(np.abs(field))
            norm = C.matplotlib.colors.Normalize(-m, m)
        im = ax.pcolormesh(rc, rc, field.T, cmap=cmap, norm=norm, shading="nearest", rasterized=True)
        ax.contour(rc, rc, Cc["omega"].T, levels=[0.0], colors="k", linewidths=0.7)
        C.plt.colorbar(im, ax=ax, pad=0.02).set_label(lab, fontsize=7)
        ax.plot(best["r2"], best["r3"], "*", color="c", ms=7, mec="k", mew=0.4, label="best of the 4-D grid")
        # the member swimming along the body x-axis
        q0 = ring_params[0] if ring_params else params_of(st.gait) if args.quick else (np.nan,) * 4
        if abs(q0[2] - best["phi2"]) < np.radians(3) and abs(q0[3] - best["phi3"]) < np.radians(3):
            ax.plot(q0[0], q0[1], "o", mfc="none", mec="k", mew=1.0, ms=6, label="closed-form optimum, symmetric member")
        ax.set_ylabel(r"amplitude ratio $r_3$ (side $m$)")
        ax.set_aspect("equal")
    # Below the figure: inside, any corner of the plane holds data.
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize=5.5, ncol=2)
    axes[0].set_title(f"phases fixed at $\\varphi_2$ = {deg(best['phi2']):.0f}, $\\varphi_3$ = "
                      f"{deg(best['phi3']):.0f} deg; black: $\\bar\\Omega = 0$", fontsize=6.5)
    axes[1].set_xlabel(r"amplitude ratio $r_2$ (side $l$)")
    files += C.save_figure(fig, args.out, "ratio_plane", tight=True)

    # Efficiency distribution of the 4-D grid and of its zero-rotation crossings
    fig, ax = C.figure(height=2.3)
    ax.hist(B["efficiency"].ravel(), bins=60, color="0.6", label="4-D grid, all gaits")
    if zc["efficiency"].size:
        ax.hist(zc["efficiency"], bins=60, histtype="step", color="k", label=r"zero-rotation crossings")
    ax.axvline(strokes["speed"]["value"], color="tab:red", lw=0.8, label="closed-form optimum (leading order)")
    ax.set_yscale("log")
    ax.set_ylim(top=ax.get_ylim()[1] * 8)  # room for the legend
    ax.set_xlabel(r"efficiency $|\bar V|/\langle P\rangle$ (units $1/(6\pi\eta R L\omega)$)")
    ax.set_ylabel("number of gaits")
    ax.legend(fontsize=5.5)
    files += C.save_figure(fig, args.out, "efficiency_histogram")

    # ---------------------------------------------------------------- tables
    rows = [
        dict(what="best efficiency, 4-D grid refined", **{k: best[k] for k in ("r2", "r3", "phi2", "phi3")},
             speed=best["speed"], omega=best["omega"], power=best["power"], efficiency=best["efficiency"]),
        dict(what="best speed, 4-D grid refined", **{k: fastest[k] for k in ("r2", "r3", "phi2", "phi3")},
             speed=fastest["speed"], omega=fastest["omega"], power=fastest["power"], efficiency=fastest["efficiency"]),
    ]
    ia = np.unravel_index(np.argmax(A["efficiency"]), P2.shape)
    rows.append(dict(what="best efficiency, phase plane r2 = r3 = 1", r2=1.0, r3=1.0, phi2=P2[ia], phi3=P3[ia],
                     speed=A["speed"][ia], omega=A["omega"][ia], power=A["power"][ia], efficiency=A["efficiency"][ia]))
    rows.append(dict(what="best mirror-symmetric gait (l~ = m~), fine 2-D scan",
                     **{k: symmetric[k] for k in ("r2", "r3", "phi2", "phi3", "speed", "omega", "power", "efficiency")}))
    iv = np.unravel_index(np.argmax(A["speed"]), P2.shape)
    rows.append(dict(what="best speed, phase plane r2 = r3 = 1", r2=1.0, r3=1.0, phi2=P2[iv], phi3=P3[iv],
                     speed=A["speed"][iv], omega=A["omega"][iv], power=A["power"][iv], efficiency=A["efficiency"][iv]))
    io = np.unravel_index(np.argmax(np.abs(A["omega"])), P2.shape)
    rows.append(dict(what="fastest rotation, phase plane", r2=1.0, r3=1.0, phi2=P2[io], phi3=P3[io],
                     speed=A["speed"][io], omega=A["omega"][io], power=A["power"][io], efficiency=A["efficiency"][io]))
    if jz is not None:
        rows.append(dict(what="best efficiency on the zero-rotation crossings of the 4-D grid (interpolated)",
                         r2=zc["r2"][jz], r3=zc["r3"][jz], phi2=zc["phi2"][jz], phi3=zc["phi3"][jz],
                         speed=zc["speed"][jz], omega=0.0, power=zc["speed"][jz] / zc["efficiency"][jz],
                         efficiency=zc["efficiency"][jz]))
    for obj, st in strokes.items():
        rows.append(dict(what=f"closed-form optimal stroke '{obj}' (simulated)", r2=st["r2"], r3=st["r3"],
                         phi2=st["phi2"], phi3=st["phi3"], speed=st["sim_speed"], omega=st["sim_omega"],
                         power=st["sim_speed"] / st["sim_efficiency"], efficiency=st["sim_efficiency"]))
    for i, (a, q) in enumerate(zip(dirs, ring_params)):
        rows.append(dict(what=f"closed-form optimal stroke, direction {np.degrees(a):.0f} deg (simulated)",
                         r2=q[0], r3=q[1], phi2=q[2], phi3=q[3], speed=ring_summ[i]["speed"],
                         omega=ring_summ[i]["omega"], power=ring_summ[i]["power"],
                         efficiency=ring_sim[i]))
    for g, s in seeds.items():
        q = s["params"]
        rows.append(dict(what=f"seed gait {g}", r2=q[0], r3=q[1], phi2=q[2], phi3=q[3], speed=s["speed"],
                         omega=s["omega"], power=s["speed"] / s["efficiency"] if s["efficiency"] > 0 else np.nan,
                         efficiency=s["efficiency"]))
    for r in rows:
        r["phi2_deg"], r["phi3_deg"] = np.degrees(r["phi2"]) % 360, np.degrees(r["phi3"]) % 360
        r["efficiency_over_closed_form"] = r["efficiency"] / strokes["speed"]["value"]
    files.append(C.write_table(args.out, "optima", rows))
    grid_rows = [dict(r2=1.0, r3=1.0, phi2=P2.ravel()[i], phi3=P3.ravel()[i], speed=A["speed"].ravel()[i],
                      omega=A["omega"].ravel()[i], power=A["power"].ravel()[i],
                      efficiency=A["efficiency"].ravel()[i]) for i in range(P2.size)]
    files.append(C.write_table(args.out, "phase_plane", grid_rows))

    summary = dict(
        eps=eps, delta=args.delta, model=args.model, gaits_evaluated=count,
        closed_form_value=strokes["speed"]["value"],
        closed_form_zero_rotation_value=strokes.get("speed-zero-rotation", {}).get("value", np.nan),
        closed_form_theory_omega=strokes["speed"]["theory_omega"],
        closed_form_direction_deg=strokes["speed"]["direction_deg"],
        closed_form_sim_efficiency=strokes["speed"]["sim_efficiency"],
        ring_values_rel_spread=float(np.ptp(ring_values) / ring_values.mean()) if ring else np.nan,
        ring_sim_efficiency=ring_sim, ring_directions_deg=np.degrees(dirs),
        max_abs_omega_on_isosceles_lines=float(np.max(np.abs(iso["omega"]))),
        max_abs_omega_mirror_symmetric=float(np.max(np.abs(D["omega"]))),
        best_symmetric_efficiency=symmetric["efficiency"], best_grid_efficiency=best["efficiency"],
        max_abs_omega_phase_plane=float(om_max),
        optima=rows, seeds={g: {k: v for k, v in s.items() if k != "params"} for g, s in seeds.items()},
        files=files,
    )
    return C.write_summary(args, summary)


if __name__ == "__main__":
    s = C.run(main, NAME)
    print(f"{s['gaits_evaluated']} gaits; closed-form optimum (leading order) {s['closed_form_value']:.6g}")
    for r in s["optima"]:
        print(f"  {r['what']:62s} r=({r['r2']:.3f},{r['r3']:.3f}) phi=({r['phi2_deg']:.1f},{r['phi3_deg']:.1f}) "
              f"speed {r['speed']:.4e} Omega {r['omega']:+.3e} eff {r['efficiency']:.6g} "
              f"({r['efficiency_over_closed_form']:.4f} of closed form)")
    print("ring of optimal directions, simulated efficiency:", s["ring_sim_efficiency"])
    print("max |Omega| on the isosceles lines:", s["max_abs_omega_on_isosceles_lines"], "of", s["max_abs_omega_phase_plane"])
    print(f"wall time {s['wall_time_s']} s -> {s['out']}")
