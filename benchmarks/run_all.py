"""The whole issue-5 performance benchmark in one run (under 10 minutes on 2 CPU cores).

In order, in this process (compile times in fresh ones): the scipy baseline
(`baseline_scipy.py`), the per-period map per model and batch (`bench_period.py`), its
gradient (`bench_gradient.py`), the diffrax path (`bench_simulate.py`), the surrogate
(`bench_surrogate.py`), compile times (`bench_compile.py`), the per-stage profile of the
map (`profile_period.py`), the map's measured roofline (`roofline.py`) and, where
SoftMobility is importable, the peer comparison (`bench_peer.py`; skipped with one line
otherwise, `--no-peer` skips it). Every trijax rate is also given as a multiple of the
baseline measured here. Ends with the table of the issue's targets, met or missed, and
writes everything to `benchmarks/results/run_all.json`.

    python benchmarks/run_all.py [--quick]

`--quick` (about 2 minutes) drops the 10^5 batches and the non-RPY diffrax rows; its
numbers are not the benchmark.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline_scipy  # noqa: E402
import bench_compile  # noqa: E402
import bench_gradient  # noqa: E402
import bench_peer  # noqa: E402
import bench_period  # noqa: E402
import bench_simulate  # noqa: E402
import bench_surrogate  # noqa: E402
import profile_period  # noqa: E402
import roofline  # noqa: E402
from _common import RESULTS, machine, write_json  # noqa: E402

TARGET_ACCURACY = 1e-9


def _pick(rows, **want):
    found = [r for r in rows if all(r.get(k) == v for k, v in want.items())]
    return found[0] if found else None


def targets(base, period, gradient, simulate, surrogate, compile_rows, peer=None, bound=None):
    """`[(target, measured, met)]` for the issue's targets (RPY, 1e-9, batch 10^4)."""
    out = []
    m = _pick(period, model="rpy", variant="default N=96", batch=10_000)
    if m:
        ok = m["max_rel_err"] <= TARGET_ACCURACY
        out.append(("per-period map >= 1e5 gait-periods/s (rpy, batch 1e4, default N)",
                    f"{m['rate']:.3g}/s, err {m['max_rel_err']:.0e}", m["rate"] >= 1e5 and ok))
        out.append(("per-period map >= 2000x the scipy baseline",
                    f"{m['vs_scipy']:.3g}x (scipy {base['rpy']:.3g} gaits/s)", m["vs_scipy"] >= 2000 and ok))
        out.append(("per-period map >= 1e6 gait-periods/s (issue 16; rpy, H = 2, batch 1e4, default N)",
                    f"{m['rate']:.3g}/s, err {m['max_rel_err']:.0e}", m["rate"] >= 1e6 and ok))
    if bound:  # the alternative the issue allows: the measured roofline (roofline.py)
        out.append(("  or the measured roofline of its arithmetic (roofline.py; reached: >= 0.9 of it)",
                    f"roofline {bound['roofline_rate']:.3g}/s; the map {bound['rate']:.3g}/s in that stage, "
                    f"{bound['fraction_of_roofline']:.2f} of it", bound["fraction_of_roofline"] >= 0.9))
        eager = bound.get("eager")
        if eager:  # a concrete batch, split over one host thread per core (trijax/_core/_streams.py)
            out.append((f"  the eager map, split over {eager['streams']} host threads (refine=False; same roofline)",
                        f"{eager['rate']:.3g}/s, {eager['fraction_of_roofline']:.2f} of it; validated "
                        f"{eager['rate_validated']:.3g}/s, {eager['fraction_validated']:.2f}",
                        eager["fraction_of_roofline"] >= 0.9))
        cores = bound.get("per_core")
        if cores:  # the same arithmetic at one core's rates, every core busy (roofline.py, step 4)
            fraction = bound["rate"] / cores["roofline_rate"]
            out.append(("  or the per-core bound (roofline.py, step 4; reached: >= 0.9 of it)",
                        f"per-core bound {cores['roofline_rate']:.3g}/s; the map {fraction:.2f} of it, one "
                        f"single-CPU process per core {cores['streams_rate'] / cores['roofline_rate']:.2f}"
                        + (f", the eager map {eager['rate'] / cores['roofline_rate']:.2f}" if eager else ""),
                        fraction >= 0.9 or bool(eager and eager["rate"] >= 0.9 * cores["roofline_rate"])))
    for batch in (256, 10_000):
        g = _pick(gradient, batch=batch)
        if g:
            lo, hi = g["ratio_range"]
            out.append((f"gradient <= 3x the forward pass (batch {batch})",
                        f"{g['ratio']:.2f}x (median of paired rounds, {lo:.2f}-{hi:.2f})", g["ratio"] <= 3.0))
            if "sum_ratio" in g:  # the same scalar, a sum over gaits, by tj.value_and_grad_of_sum
                lo, hi = g["sum_ratio_range"]
                out.append((f"  the same by tj.value_and_grad_of_sum (a sum over gaits; batch {batch})",
                            f"{g['sum_ratio']:.2f}x (median of paired rounds, {lo:.2f}-{hi:.2f})",
                            g["sum_ratio"] <= 3.0))
    out.append((f"surrogate >= 1e7 gaits/s (batch 1e6; this run {surrogate['batch']:.0e})", f"{surrogate['rate']:.3g}/s",
                surrogate["rate"] >= 1e7))
    fast = [r for r in simulate if r["model"] == "rpy" and r["batch"] == 10_000 and r["max_rel_err"] <= TARGET_ACCURACY]
    if fast:
        best = max(fast, key=lambda r: r["rate"])
        out.append(("diffrax path >= 1e4 gait-periods/s (rpy, batch 1e4, err <= 1e-9)",
                    f"{best['rate']:.3g}/s ({best['path']}, rtol {best['rtol']:.0e}, atol {best['atol']:.0e}, err {best['max_rel_err']:.0e})",
                    best["rate"] >= 1e4))
        vm = [r for r in fast if r["path"] == "vmap(simulate)"]
        if vm:
            out.append(("  the same through jax.vmap(tj.simulate)", f"{vm[0]['rate']:.3g}/s", vm[0]["rate"] >= 1e4))
    c = _pick(compile_rows, entry="net_motion")
    if c:
        out.append(("compile of net_motion < 10 s (fresh process)", f"{c['total']:.2f} s", c["total"] < 10.0))
    first = _pick(peer["rows"], target=1e-6) if peer and not peer.get("skipped") else None
    if first:  # the peer's throughput at its 1e-6 setting (bench_peer.py)
        out.append((f"map >= 4000x SoftMobility at its 1e-6 setting ({first['steps']} RK4 steps)",
                    f"{first['ratio']:.3g}x (peer {first['peer_rate']:.3g}/s, err {first['max_rel_err']:.0e})",
                    first["ratio"] >= 4000))
        if "eager_ratio" in first:  # trijax's eager call: validated, split over host threads
            out.append(("  trijax's eager call (validated; one host thread per core)", f"{first['eager_ratio']:.3g}x",
                        first["eager_ratio"] >= 4000))
        out.append(("gradients >= 3000x SoftMobility's (same setting; its forward mode)",
                    f"{first['grad_ratio']:.3g}x (peer {first['peer_grad_rate']:.3g}/s)", first["grad_ratio"] >= 3000))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--no-peer", action="store_true", help="skip the SoftMobility comparison")
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    info = machine()
    print(f"trijax issue-5 benchmark: {info['cpus']} CPUs, jax {info['jax']}, devices {info['devices']}, "
          f"load average {info['load_average'][0]:.2f}\n")
    out = ["--out", args.out]
    base_rows = baseline_scipy.main(["--gaits", "8"] + out)
    base = {r["model"]: r["gaits_per_s"] for r in base_rows}
    print()
    big = "1,100,10000" if args.quick else "1,100,10000,100000"
    period = bench_period.main(["--batches", big] + out, base=base)
    print()
    gradient = bench_gradient.main(["--batches", "256,10000"] + out, base=base)
    print()
    simulate = bench_simulate.main(
        ["--batches", "1,100,10000" if args.quick else "1,100,10000,100000"]
        + (["--models", "rpy"] if args.quick else []) + out, base=base)
    print()
    surrogate = bench_surrogate.main(["--batch", "100000" if args.quick else "1000000"] + out, base=base)
    print()
    compile_rows = bench_compile.main(out)
    print()
    profile = profile_period.main(out)
    print()
    bound = roofline.main(out)
    print()
    peer = None
    if args.no_peer:
        print("peer benchmark skipped (--no-peer)")
    else:
        peer = bench_peer.main(["--batch", "8" if args.quick else "16"] + out)  # one line if not installed
    elapsed = time.perf_counter() - t0
    table = targets(base, period, gradient, simulate, surrogate, compile_rows, peer, bound)
    print(f"\ntargets (RPY model, 1e-9 relative accuracy, {info['cpus']} CPU cores; load average now "
          f"{os.getloadavg()[0]:.2f}, at start {info['load_average'][0]:.2f}):")
    for name, measured, met in table:
        print(f"  {'MET   ' if met else 'MISSED'} {name:68s} {measured}")
    print(f"\nwhole benchmark: {elapsed:.0f} s{' (--quick)' if args.quick else ''}")
    write_json(args.out, "run_all.json", dict(
        quick=args.quick, seconds=elapsed, baseline=base_rows, period=period, gradient=gradient,
        simulate=simulate, surrogate=surrogate, compile=compile_rows,
        profile={k: v["stages_s"] for k, v in profile.items()}, roofline=bound, peer=peer,
        targets=[dict(target=n, measured=m, met=bool(ok)) for n, m, ok in table]))


if __name__ == "__main__":
    main()
