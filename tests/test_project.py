"""Project set-up: CI runs exactly the README's test command; the CLI works end to end."""

import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def readme_commands():
    text = open(os.path.join(ROOT, "README.md")).read()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```\n(.+?)\n```", quick)


def test_ci_runs_the_readme_test_command():
    main_job, tests = readme_commands()
    assert "pytest" in tests and "pip install" in main_job
    ci = [l.strip() for l in open(os.path.join(ROOT, ".ci", "run")) if l.strip() and not l.startswith("#")]
    assert tests in ci


def test_cli_simulate_end_to_end(tmp_path):
    out = tmp_path / "sim"
    proc = subprocess.run(
        [sys.executable, "-m", "trijax", "simulate", "--gait", "isosceles", "--periods", "2",
         "--model", "oseen-linear", "--delta", "0.05", "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "oseen-linear" and abs(summary["delta"] - 0.05) < 1e-12
    assert summary["net_motion"][0] > 0 and abs(summary["omega"]) < 1e-15  # isosceles: straight
    assert (out / "trajectory.png").stat().st_size > 1000


def test_cli_errors_are_one_line(tmp_path):
    for args in (["simulate", "--radius", "-1"], ["simulate", "--gait", "nope"],
                 ["simulate", "--eps", "0.9", "--out", str(tmp_path)], ["simulate", "--periods", "x"]):
        proc = subprocess.run([sys.executable, "-m", "trijax", *args], capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 2
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "error" in proc.stderr and "Traceback" not in proc.stderr
