"""Every experiment in `experiments/` runs in `--quick` mode, writes its files, and its table
holds the physics it claims. All run in this one process (they share compiled kernels)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import trijax as tj

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


def _module(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# Loaded by path, under its own name: another `_common` (benchmarks/ has one) must not clash.
C = _module("experiments_common", EXPERIMENTS / "_common.py")


def _load(name):
    """An experiment script, its `import _common` bound to experiments/_common.py."""
    saved = sys.modules.get("_common")
    sys.modules["_common"] = C
    try:
        return _module(f"experiment_{name}", EXPERIMENTS / f"{name}.py")
    finally:
        if saved is None:
            sys.modules.pop("_common", None)
        else:
            sys.modules["_common"] = saved


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    done = {}

    def go(name, *extra):
        if name not in done:
            out = tmp_path_factory.mktemp(name)
            summary = _load(name).main(["--quick", "--out", str(out), *extra])
            for f in summary["files"]:
                assert (out / f).is_file() and (out / f).stat().st_size > 0, f"{name}: missing {f}"
            assert (out / "summary.json").is_file()
            for f in summary["files"]:
                if f.endswith(".png"):
                    assert (out / f.replace(".png", ".pdf")).is_file(), f"{name}: {f} without its PDF"
            done[name] = (out, summary)
        return done[name]

    return go


def _rows(path, **where):
    return [r for r in C.read_table(path) if all(r[k] == v for k, v in where.items())]


def test_seed_reproduction(run):
    out, s = run("seed_reproduction")
    e0, d0 = s["headline_at"]["eps"], s["headline_at"]["delta"]
    table = out / "comparison.csv"
    # Small gaps at small eps and delta, for the seed's own model and for RPY.
    for g in ("isosceles", "fixed-angle"):
        for model, slope in (("oseen-linear", 6.0), ("rpy", 1.75)):
            r = _rows(table, gait=g, model=model, eps=e0, delta=d0)[0]
            assert r["gap_V"] < 0.01
            assert r["gap_V"] / d0 == pytest.approx(slope, rel=0.1)  # first order in delta
            if g == "fixed-angle":  # B is its only coefficient: the printed sign swims backwards
                assert r["gap_V_printed"] > 1.9
            else:  # isosceles: B = 0, D = 0, and A is printed right
                assert r["gap_V_printed"] == pytest.approx(r["gap_V"])
            big = _rows(table, gait=g, model=model, eps=e0, delta=max(s["delta"]))[0]
            assert big["gap_V"] > r["gap_V"]  # the gap grows with delta
    r = _rows(table, gait="generic", model="oseen-linear", eps=e0, delta=d0)[0]
    assert r["gap_V"] < 0.03 and r["gap_Omega"] < 0.01 and r["gap_radius"] < 0.05
    # Symmetric gaits: what the seed says is zero is zero (isosceles) or beyond its order.
    for r in _rows(table, gait="isosceles"):
        assert abs(r["Omega_sim_over_eps2"]) < 1e-10
    tw = _rows(table, gait="travelling-wave", model="oseen-linear", eps=e0, delta=d0)[0]
    assert tw["gap_Omega"] < 0.01 and tw["gap_Omega_printed"] > 1.9
    # Each correction: the simulation sides with the corrected value, not the printed one.
    for r in C.read_table(out / "corrections.csv"):
        assert abs(r["simulated"] - r["corrected"]) < 0.05 * abs(r["corrected"]), r
        assert abs(r["simulated"] - r["printed"]) > 0.4 * abs(r["corrected"]), r


def test_ptolemaic_orbits(run):
    out, s = run("ptolemaic_orbits")
    o = s["orbit"]
    assert o["Omega_exact"] != 0 and np.isfinite(o["radius_exact"])
    # The exact circle passes through the centroid at every period start, for the directly
    # integrated trajectory too (independent of the per-period map).
    assert o["max_period_start_off_circle"] < 1e-9 * o["radius_exact"]
    assert o["max_direct_period_start_off_circle"] < 1e-9 * o["radius_exact"]
    assert o["compose_vs_direct_max"] < 1e-8
    # Corrected seed sign of Omega; asymptotic theories approach the exact values as eps drops.
    rows = sorted(C.read_table(out / "eps_sweep.csv"), key=lambda r: r["eps"])
    for r in rows:
        assert np.sign(r["Omega_seed"]) == np.sign(r["Omega_exact"]) == np.sign(r["Omega_small_amplitude"])
    err = [r["err_Omega_small_amplitude"] for r in rows]
    assert err == sorted(err) and err[0] < 0.05
    assert all(r["err_radius_small_amplitude"] < r["err_radius_seed"] for r in rows)


def test_validity_map(run):
    out, s = run("validity_map")
    eps, delta = s["eps"], s["delta"]
    for g in ("isosceles", "generic"):
        for model in s["models"]:
            rows = _rows(out / "errors.csv", gait=g, model=model)
            seed = np.array([r["seed_error"] for r in rows]).reshape(len(eps), len(delta))
            theory = np.array([r["theory_error"] for r in rows]).reshape(len(eps), len(delta))
            assert seed[0, 0] < 0.05  # the seed is right in its limit ...
            assert seed[0, -1] > 10 * seed[0, 0]  # ... and wrong at large delta
            if model != "rpy":  # (RPY's error is not monotonic: its speed peaks near delta 0.05)
                assert np.all(np.diff(seed[0]) > 0)
            assert np.nanmax(theory[0]) < 0.05  # exact in delta: good at small eps for every delta
            assert theory[0, -1] < seed[0, -1]
            assert np.nanmin(seed) < 0.05 < np.nanmax(seed)  # a 5% contour exists


@pytest.mark.optimised  # dense evaluations: they run longer than they compile
def test_landscape(run):
    out, s = run("landscape")
    value = s["closed_form_value"]
    if s["closed_form_zero_rotation_value"] is not None:  # full runs only
        assert s["closed_form_zero_rotation_value"] == pytest.approx(value, rel=1e-9)
    assert abs(s["closed_form_theory_omega"]) < 1e-12  # equilateral: the optimum does not rotate
    assert s["max_abs_omega_on_isosceles_lines"] < 1e-12 * s["max_abs_omega_phase_plane"]
    assert s["max_abs_omega_mirror_symmetric"] < 1e-12 * s["max_abs_omega_phase_plane"]
    optima = {r["what"]: r for r in s["optima"]}
    best = optima["best efficiency, 4-D grid refined"]["efficiency"]
    cf = optima["closed-form optimal stroke 'speed' (simulated)"]["efficiency"]
    assert 0.9 * value < best < 1.02 * value  # no grid gait beats the leading-order optimum by much
    assert cf == pytest.approx(value, rel=0.02)
    for r in s["optima"]:
        assert r["efficiency"] is None or r["efficiency"] <= 1.02 * value
    assert optima["seed gait travelling-wave"]["omega"] > 0  # the wave k -> l -> m turns left
    rows = C.read_table(out / "phase_plane.csv")
    assert len(rows) == 16 * 16


def test_dimensional_estimate(run, tmp_path):
    path = tmp_path / "extra.json"
    tj.save_gait(path, C.seed_gait("isosceles", 0.1), provenance={"name": "iso-copy"})
    out, s = run("dimensional_estimate", "--gait-json", str(path))
    assert s["headline"]["seed_estimate_L_per_s"] == pytest.approx(30 * 0.2**2 * 0.2)
    rows = C.read_table(out / "speeds.csv")
    by = {(r["gait"], r["model"]): r for r in rows}
    opt = by["optimised (per model): fastest, zero rotation", "rpy"]
    # The optimiser's gait stays in the seed gaits' amplitude box and swims straight.
    assert opt["eps"] <= 0.2 * (1 + 1e-9) and opt["speed_L_per_s"] > 0
    assert abs(opt["Omega_rad_per_s"]) < 1e-3 * opt["speed_L_per_s"]
    iso = by["isosceles", "rpy"]
    # The JSON gait is rescaled to eps = 0.2: the same gait as the seed's isosceles one.
    assert by["json: iso-copy", "rpy"]["speed_L_per_s"] == pytest.approx(iso["speed_L_per_s"], rel=1e-9)
    assert iso["speed_L_per_s"] == pytest.approx(iso["speed_L_omega"] * 30)
    assert iso["speed_L_per_s"] < iso["seed_estimate_L_per_s"]
    assert iso["straight"] in (True, "True")


def test_animation(run):
    from PIL import Image

    out, s = run("animation")
    im = Image.open(out / "swimming.gif")
    assert im.n_frames == s["frames"] == 8
    assert s["max_error_vs_per_period_map"] < 1e-9
    # The default gait is the optimiser's zero-rotation swimmer: straight, up to its tolerance.
    assert s["mean_speed"] > 0 and abs(s["mean_omega"]) < 1e-3 * s["mean_speed"]
    # The optimised gait is written by `tj.save_gait`, with the robot it was found for.
    saved = tj.load_gait(out / "gait.json")
    assert saved.robot == C.robot(0.1, "rpy") and saved.provenance["optimised"]["problem"] == "fastest-zr"
    assert float(saved.gait.amplitude()) <= C.QUICK_EPS_MAX * (1 + 1e-9)
    assert C.read_gait(out / "gait.json")[0] == saved.provenance["name"]


def test_optimal_gaits(run):
    out, s = run("optimal_gaits")
    rows = {r["problem"]: r for r in C.read_table(out / "optima.csv")}
    assert set(rows) == {"efficient-zr", "rotor"}
    for r in rows.values():
        assert r["amplitude"] <= r["eps_max"] * (1 + 1e-9)  # the amplitude box holds
        # Near the closed-form small-amplitude optimum (quick runs take few steps).
        assert 0.8 < r["ratio_to_closed_form"] < 1.1
    assert rows["efficient-zr"]["abs_omega"] < 1e-3 * rows["efficient-zr"]["speed"]
    assert rows["rotor"]["speed"] < 1e-3 * rows["rotor"]["abs_omega"]
    worst = s["headline"]["worst_check"]
    assert worst["net_vs_resistance_route"] < 1e-6 and worst["power_vs_resistance_route"] < 1e-6
    assert worst["net_vs_simulate"] < 1e-9


def test_non_equilateral(run):
    out, s = run("non_equilateral")
    grid = C.read_table(out / "closed_form_grid.csv")
    equi = [r for r in grid if r["alpha1_deg"] == 60 and r["alpha2_deg"] == 60]
    assert len(equi) == 1
    for kind in ("speed", "speed-zero-rotation", "pure-rotation"):
        assert equi[0][f"{kind}_over_equilateral"] == pytest.approx(1.0, rel=1e-12)
    # Relabelling the spheres permutes the angles and leaves the optimal efficiency unchanged.
    by = {(r["alpha1_deg"], r["alpha2_deg"]): r for r in grid}
    for (a1, a2), r in by.items():
        a3 = 180 - a1 - a2
        if (a2, a3) in by:
            assert by[a2, a3]["speed_value"] == pytest.approx(r["speed_value"], rel=1e-9)
    # Near the equilateral triangle the optimal efficiency grows linearly in the distortion t
    # of the sides (1 - t, 1, 1 + t), equally for t and -t (the same triangle mirrored).
    near = {r["t"]: r for r in C.read_table(out / "near_equilateral.csv")}
    for t in (0.005, 0.01, 0.02):
        assert near[t]["speed_over_equilateral"] == pytest.approx(near[-t]["speed_over_equilateral"], rel=1e-9)
        assert near[t]["speed_over_equilateral"] > 1 + 2 * t
    slope = [(near[t]["speed_over_equilateral"] - 1) / t for t in (0.005, 0.01, 0.02)]
    assert max(slope) < 1.2 * min(slope)  # linear: a cone, not a quadratic minimum
    assert s["headline"]["worst_check"]["net_vs_resistance_route"] < 1e-8
    assert s["headline"]["worst_check"]["power_vs_resistance_route"] < 1e-10
    opt = {r["shape"]: r for r in C.read_table(out / "optimised.csv")}
    assert opt["equilateral"]["efficiency_over_closed_form"] == pytest.approx(1.0, abs=0.1)
    assert opt["isosceles 30"]["amplitude"] <= 0.1 * (1 + 1e-9)


@pytest.mark.optimised  # dense evaluations: they run longer than they compile
def test_thermal_noise(run):
    out, s = run("thermal_noise")
    h = s["headline"]
    rows = C.read_table(out / "size_sweep.csv")
    for name, c in h["crossovers"].items():
        r = [x for x in rows if x["gait"] == name]
        pe = np.array([x["Peclet"] for x in r])
        size = np.array([x["L_um"] for x in r])
        # Pe = V L / D with kT/(6 pi eta R L^2 omega) ~ L^-3 and V, M_b scale-free: Pe ~ L^3.
        np.testing.assert_allclose(pe / size**3, pe[0] / size[0] ** 3, rtol=1e-9)
        assert size[0] < c["L_Pe1_um"] < size[-1]
        assert c["rotation_variance_at_Pe1"] < 0.05  # the map is valid at the crossover
    # Map ensembles agree with the active Brownian particle at the same lag.
    assert h["max_abs_z_map_vs_abp"] < 4
    # A passive triangle never beats a swimmer at reaching by much (statistics of 200 robots).
    reach = {(r["gait"], r["L_um"]): r for r in C.read_table(out / "reach.csv")}
    for (g, L), r in reach.items():
        passive = reach["passive (no stroke)", L]
        assert r["fraction"] >= passive["fraction"] - 4 * max(r["se"], passive["se"], 0.01)


def test_collinear(run):
    out, s = run("collinear")
    rows = C.read_table(out / "radius_sweep.csv")
    for r in rows:
        # On a line: no rotation, no sideways motion.
        assert r["Omega_simulation"] == 0 and r["Vy_simulation"] == 0
    eq = {(r["model"], r["a_over_L"]): r for r in rows if r["arms"] == "equal arms"}
    for model in s["models"]:  # quick: rpy
        small = min(a for m, a in eq if m == model)
        # The classical (7/24) a d1 d2 omega / L^2 at leading order, the correction ~ a/L.
        assert abs(eq[model, small]["ratio_theory"] - 1) < 1.5 * small
        assert 0.5 < eq[model, small]["first_correction"] < 1.0
        # The theory (second order in d) and the per-period map agree to O(d^2).
        assert eq[model, small]["ratio_simulation"] == pytest.approx(eq[model, small]["ratio_theory"], abs=3e-4)
    h = s["headline"]
    assert h["flat_slope_dX"] == pytest.approx(1.0, abs=0.05)
    assert h["flat_slope_dtheta"] == pytest.approx(0.5, abs=0.05)


def test_spin_modes(run):
    out, s = run("spin_modes")
    assert s["max_error"] < 1e-9
    rows = C.read_table(out / "spin_effect.csv")
    for r in rows:
        if r["gait"] == "isosceles" and r["spin"] in ("body", "body-mean"):
            assert abs(r["abs_dOmega"]) < 1e-15  # mirror symmetry (sphere 1 on the axis): no rotation
    # The fixed-angle gait hardly turns; glued to the frame that follows sphere 1 its spheres
    # make it turn, glued to the rods' mean orientation (the same for every labelling) hardly.
    turn = {(r["spin"], r["delta"]): abs(r["abs_dOmega"]) for r in rows if r["gait"] == "fixed-angle"}
    for d in s["deltas"]:
        assert turn["body-mean", d] < 0.01 * turn["body", d]
    h = s["headline"]
    # The spheres' rotational drag is (64/27) delta^2: the rotation rate changes as delta^2.
    for key in ("generic/body", "generic/body-mean", "generic/rod", "travelling-wave/body",
                "travelling-wave/body-mean"):
        assert 1.6 < h[key]["slope_Omega"] < 2.2
    for key in ("isosceles/body", "isosceles/body-mean"):  # straight swimmer, body spin: delta^3
        assert 2.8 < h[key]["slope_speed"] < 3.4
def test_navigation(run):
    out, s = run("navigation")
    tol = 2e-4
    for r in C.read_table(out / "targets.csv"):
        # The plan reaches the target and, with the baseline among its starts, spends no more.
        assert r["plan_reached"] in (True, "True")
        assert r["plan_energy_over_baseline"] <= 1 + 1e-9
        # The theory's open-loop arc misses on the full model; feedback on the same theory
        # arrives (the mismatch corrected period by period).
        assert r["theory_arc_miss"] > tol
        assert r["feedback_reached"] in (True, "True")
    rows = C.read_table(out / "noise.csv")
    pe = np.array([r["Peclet"] for r in rows])
    size = np.array([r["L_um"] for r in rows])
    np.testing.assert_allclose(pe / size**3, pe[0] / size[0] ** 3, rtol=1e-9)  # kT ~ L^-3
    success = [r["feedback_success"] for r in rows]
    assert success[-1] >= 0.9 and success[-1] >= success[0]
    assert s["figure_eight"]["planned_reached_all"]


@pytest.mark.parametrize("name, argv, message", [
    ("animation", ["--eps", "-1"], "argument --eps: expected a peak relative amplitude in (0, 1), got '-1'"),
    ("animation", ["--frames", "0"], "argument --frames: expected a positive integer, got '0'"),
    ("collinear", ["--eps", "nan"], "argument --eps: expected a peak relative amplitude in (0, 1), got 'nan'"),
    ("dimensional_estimate", ["--omega", "-3"], "argument --omega: expected a positive number, got '-3'"),
    ("landscape", ["--delta", "0.4"], "argument --delta: expected delta = 3R/(4L) in (0, 0.375), got '0.4'"),
    ("navigation", ["--robots", "0"], "argument --robots: expected a positive integer, got '0'"),
    ("optimal_gaits", ["--compare-harmonics", "2", "0"], "argument --compare-harmonics: expected a positive integer"),
    ("ptolemaic_orbits", ["--turns", "inf"], "argument --turns: expected a positive number, got 'inf'"),
    ("thermal_noise", ["--seed", "-1"], "argument --seed: expected a non-negative integer, got '-1'"),
    ("landscape", ["--bogus"], "unrecognized arguments: --bogus"),
])
def test_a_bad_option_is_one_line_naming_it(name, argv, message, tmp_path, capsys):
    # Before: a negative --fps was an OverflowError from the GIF writer, --frames 0 and
    # --starts 0 ran, and argparse printed its whole usage before the error.
    with pytest.raises(SystemExit) as stop:
        _load(name).main(["--quick", "--out", str(tmp_path), *argv])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"python experiments/{name}.py: error: ") and message in err


def test_input_the_library_refuses_ends_in_its_one_line(tmp_path, capsys):
    # `run` (each script's entry point) turns the library's ValueError, or a file it cannot
    # read, into its first line and exit status 2, not a traceback.
    animation = _load("animation")
    with pytest.raises(SystemExit) as stop:
        C.run(lambda: animation.main(["--quick", "--out", str(tmp_path), "--gait-json", str(tmp_path / "none.json")]),
              "animation")
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "python experiments/animation.py: error: " in err and "none.json" in err

    def refused():
        raise ValueError("gait[0]: spheres overlap\n(more detail)")

    with pytest.raises(SystemExit):
        C.run(refused, "landscape")
    assert capsys.readouterr().err == "python experiments/landscape.py: error: gait[0]: spheres overlap\n"


def test_the_experiments_keep_their_compiled_programs_unless_told_not_to(tmp_path, monkeypatch):
    # `parse` (every script's first step) enables the compile cache before anything is
    # compiled, as the command line does; `--no-compile-cache` leaves JAX's configuration.
    calls = []
    monkeypatch.setattr(C.tj, "enable_compile_cache", lambda *a, **k: calls.append(a) or None)
    C.parse(C.parser("landscape", None), "landscape", ["--quick", "--out", str(tmp_path / "a")])
    assert calls == [()]
    args = C.parse(C.parser("landscape", None), "landscape", ["--no-compile-cache", "--out", str(tmp_path / "b")])
    assert calls == [()] and args.no_compile_cache
