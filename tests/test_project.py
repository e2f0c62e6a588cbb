"""Project set-up: CI runs exactly the README's test command; the CLI works end to end."""

import concurrent.futures
import json
import os
import re
import subprocess
import sys

import pytest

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


# Every command-line run of this module, started on first use, as many at a time as there
# are CPUs (most of each run is starting Python and importing JAX); each test waits for its own.
def _cli_runs(tmp):
    return {
        "simulate": ["simulate", "--gait", "isosceles", "--periods", "2", "--model", "oseen-linear",
                     "--delta", "0.05", "--out", str(tmp / "sim")],
        "bad radius": ["simulate", "--radius", "-1"],
        "bad gait": ["simulate", "--gait", "nope"],
        "bad eps": ["simulate", "--eps", "0.9", "--out", str(tmp / "eps")],  # an existing folder
        "bad periods": ["simulate", "--periods", "x"],
    }


@pytest.fixture(scope="module")
def cli(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "eps").mkdir()
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        runs = {
            name: pool.submit(subprocess.run, [sys.executable, "-m", "trijax", *args], capture_output=True,
                              text=True, cwd=ROOT, timeout=600)
            for name, args in _cli_runs(tmp).items()
        }
        yield tmp, lambda name: runs[name].result()


def test_cli_simulate_end_to_end(cli):
    tmp, result = cli
    out = tmp / "sim"
    proc = result("simulate")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "oseen-linear" and abs(summary["delta"] - 0.05) < 1e-12
    assert summary["net_motion"][0] > 0 and abs(summary["omega"]) < 1e-15  # isosceles: straight
    assert (out / "trajectory.png").stat().st_size > 1000


def test_cli_errors_are_one_line(cli):
    _, result = cli
    for name in ("bad radius", "bad gait", "bad eps", "bad periods"):
        proc = result(name)
        assert proc.returncode == 2
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "error" in proc.stderr and "Traceback" not in proc.stderr
