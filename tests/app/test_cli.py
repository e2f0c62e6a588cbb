"""`trijax optimize` end to end: files, resume, refusal, one-line errors.

Everything runs in-process (the end-to-end run with the starts and problem of tests/optim,
so that it shares their compiled step), except one check of the real entry point
`python -m trijax` in a fresh interpreter."""

import json
import os
import re
import subprocess
import sys

import pytest

from trijax._app._cli import main

from helpers import cli_exit_code

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    # No persistent compilation cache: the test process compiles for itself and writes
    # nothing outside its temporary folders.
    base = ["--no-compile-cache", "optimize", "--zero-rotation", "--harmonics", "1", "--starts", "16",
            "--eps-max", "0.1", "--out", str(out), "--quiet"]
    common = [*base, "--seed", "2"]
    assert main([*common, "--steps", "12"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["feasible"] and res["steps"] == 12
    assert set(res["gait"]) == {"mean", "cos", "sin"} and len(res["net_motion"]) == 3
    assert res["margins"]["amplitude"] > 0 and res["margins"]["contact"] > 0 and res["margins"]["triangle"] > 0
    assert res["config"]["seed"] == 2 and "jax" in res["versions"] and res["robot"]["model"] == "rpy"
    assert res["problem"]["constraints"] == [{"name": "zero-rotation"}]
    assert abs(res["omega"]) <= 1e-6 * 0.1**2
    hist = (out / "history.csv").read_text().splitlines()
    assert hist[0].startswith("step,") and len(hist) == 13
    for name in ("sides", "shape_loop", "trajectory", "convergence"):
        assert (out / f"{name}.png").stat().st_size > 1000 and (out / f"{name}.pdf").exists()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "optimize" and manifest["options"]["space"]["eps_max"] == 0.1
    # The summary says why it stopped, each constraint's value reached and the swimming
    # direction (also in result.json, with the phases' times and the options it used).
    assert res["status"] in ("converged", "max_steps") and res["status_text"].startswith(
        "converged" if res["status"] == "converged" else "not converged")
    assert res["constraints_reached"] == [{"constraint": {"name": "zero-rotation"}, "reached": res["omega"]}]
    vx, vy = res["mean_velocity_body"]
    assert abs(res["swimming_direction_body_rad"] - __import__("math").atan2(vy, vx)) < 1e-12
    assert {"setup", "optimise-compile", "evaluate", "certify", "figures"} <= set(res["phases_s"])
    config = json.loads((out / "config.json").read_text())
    assert config["starts"] == 16 and config["zero_rotation"] is True and config["learning_rate"] == 0.05
    table = capsys.readouterr().out
    assert "efficiency |V|/<P>" in table and "small-amplitude optimum" in table
    assert "constraint zero rotation" in table and "swimming direction" in table
    # The same folder again needs --resume; with it, a longer run continues from step 12.
    assert main([*common, "--steps", "12"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--resume" in err[-1] and "Traceback" not in "".join(err)
    # ... this time with the progress and phase lines.
    capsys.readouterr()
    assert main([c for c in common if c != "--quiet"] + ["--steps", "20", "--resume", "--no-plot"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["steps"] == 20
    err = capsys.readouterr().err
    for phase in ("setup:", "optimise-compile:", "optimise:", "polish:", "evaluate:", "certify:"):
        assert f"] {phase}" in err
    best = [float(x) for x in re.findall(r"best so far efficiency ([-+0-9.e]+) \(seed units\)", err)]
    assert best and all(b >= a for a, b in zip(best, best[1:]))  # monotone
    assert f"feasible {res['starts']['feasible']}/16" in err.split("] evaluate:")[1].splitlines()[0]
    # A warm start from the result: mean and harmonics follow the file; the run folder
    # records the gait it started from.
    warm = tmp_path / "warm"
    assert main(["--no-compile-cache", "optimize", "--zero-rotation", "--starts", "16", "--eps-max", "0.1", "--quiet",
                 "--init", str(out / "result.json"), "--steps", "2", "--no-plot", "--out", str(warm)]) == 0
    again = json.loads((warm / "result.json").read_text())
    assert again["config"]["harmonics"] == 1 and again["config"]["mean"] == res["gait"]["mean"]
    started = json.loads((warm / "manifest.json").read_text())["options"]["init"]
    assert started == res["gait"]
    # Other options in the same folder are refused, naming the difference.
    assert main([*base, "--seed", "3", "--resume"]) == 2
    assert "optimizer.seed: 2 there, 3 here" in capsys.readouterr().err


BAD_OPTIONS = [
    (["--eps-max", "0.5"], "largest feasible eps_max"),
    (["--objective", "fastest"], "invalid choice"),
    (["--zero-rotation", "--target-omega", "0.01"], "contradicts"),
    (["--starts", "0"], "--starts: expected an integer in [1,"),
    (["--mean", "1,1"], "three comma-separated"),
    (["--direction", "1.0"], "speed-along"),
]


def check_one_line(code, stderr, message):
    assert code == 2
    lines = stderr.strip().splitlines()
    assert lines and message in lines[-1] and "Traceback" not in stderr
    assert len([l for l in lines if "error" in l]) == 1


@pytest.mark.parametrize("args, message", BAD_OPTIONS)
def test_cli_bad_options_one_line(tmp_path, capsys, args, message):
    code = cli_exit_code(["--no-compile-cache", "optimize", *args, "--out", str(tmp_path / "x"), "--quiet"])
    check_one_line(code, capsys.readouterr().err, message)
    assert not (tmp_path / "x").exists()  # refused before anything is written


def test_cli_entry_point_bad_option(tmp_path):
    # The real entry point, in a fresh interpreter.
    args, message = BAD_OPTIONS[0]
    proc = subprocess.run([sys.executable, "-m", "trijax", "optimize", *args, "--out", str(tmp_path / "x"), "--quiet"],
                          capture_output=True, text=True, cwd=ROOT)
    check_one_line(proc.returncode, proc.stderr, message)
