"""`trijax simulate --gait FILE` (`_app/_cli.py`): gaits in from files, results back out."""

import json

import numpy as np

import trijax as tj
from trijax._app._cli import main


def test_simulate_a_gait_file_and_its_own_summary(tmp_path, capsys):
    gait, robot = tj.generic_gait(0.12), tj.Robot(0.06, "oseen")
    path = tj.save_gait(tmp_path / "g.json", gait, robot)
    assert main(["--no-compile-cache", "simulate", "--gait", str(path), "--out", str(tmp_path / "a"), "--no-plot"]) == 0
    first = json.loads((tmp_path / "a" / "summary.json").read_text())
    # The file's robot is used (no --model/--radius given), and the numbers are the map's.
    assert first["robot"]["model"] == "oseen" and first["robot"]["radius"] == 0.06
    np.testing.assert_allclose(first["net_motion"], np.asarray(tj.net_motion(gait, robot)), rtol=1e-12)
    # The summary is itself a gait file: simulating it again gives the same motion.
    assert main(["--no-compile-cache", "simulate", "--gait", str(tmp_path / "a" / "summary.json"), "--out", str(tmp_path / "b"),
                 "--no-plot"]) == 0
    second = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert second["net_motion"] == first["net_motion"]
    # An explicit robot overrides the file's; --eps rescales the file's gait.
    assert main(["--no-compile-cache", "simulate", "--gait", str(path), "--model", "rpy", "--eps", "0.06", "--out", str(tmp_path / "c"),
                 "--no-plot"]) == 0
    third = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert third["robot"]["model"] == "rpy" and abs(third["eps"] - 0.06) < 1e-12
    out = capsys.readouterr().out
    assert "swimming direction" in out and "g.json" in out


def test_straight_swimmer_summary_has_no_infinite_centre(tmp_path, capsys):
    assert main(["--no-compile-cache", "simulate", "--gait", "isosceles", "--out", str(tmp_path), "--no-plot"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["circle_centre"] is None and summary["radius_of_circle"] is None
    assert "none (straight)" in capsys.readouterr().out


def test_bad_gait_argument_is_one_line(tmp_path, capsys):
    assert main(["--no-compile-cache", "simulate", "--gait", str(tmp_path / "missing.json"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "neither a seed gait" in err[0]


def test_units_give_si_values(tmp_path, capsys):
    """`--units 10um,30Hz`: the sphere radius fixes L = R / (R/L), the frequency omega =
    2 pi f; speeds, rates and power convert by L omega, omega, 6 pi eta R L^2 omega^2
    (water at 20 C), computed here from the definitions."""
    import math

    gait, robot = tj.generic_gait(0.12), tj.Robot(0.06, "oseen")  # the first test's: compiled already
    path = tj.save_gait(tmp_path / "g.json", gait, robot)
    assert main(["--no-compile-cache", "simulate", "--gait", str(path), "--units", "10um,30Hz", "--out", str(tmp_path),
                 "--no-plot"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    length, omega, eta = 10e-6 / 0.06, 2 * math.pi * 30.0, 1.0016e-3
    phys = s["physical"]
    assert abs(phys["units"]["length_m"] / length - 1) < 1e-12
    assert abs(phys["speed_m_per_s"] / (s["speed"] * length * omega) - 1) < 1e-12
    assert abs(phys["omega_rad_per_s"] / (s["omega"] * omega) - 1) < 1e-12
    assert abs(phys["mean_power_w"] / (s["mean_power"] * 6 * math.pi * eta * 10e-6 * length**2 * omega**2) - 1) < 1e-12
    vx, vy = s["mean_velocity_body"]
    assert abs(s["swimming_direction_body_rad"] - math.atan2(vy, vx)) < 1e-15
    out = capsys.readouterr().out
    assert "um/s" in out and "rad/s" in out and " W" in out
