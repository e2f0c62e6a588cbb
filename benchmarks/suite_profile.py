"""Where the test suite's time goes: per test file, wall time and the seconds JAX spent
tracing, lowering and compiling; per program, how often it was compiled.

    python benchmarks/suite_profile.py                   # runs the README's test command
    python benchmarks/suite_profile.py --read FOLDER     # tables of an earlier run's files

The suite runs as the README says, with `TRIJAX_TEST_PROFILE=FOLDER` (tests/conftest.py):
each xdist worker writes its `jax.monitoring` duration events per test. "other" is the
rest of a test's wall time: running programs, Python, and subprocesses (the command-line
tests), whose own compilations are not counted. Traces nest (a jitted function traced
inside another is counted in both), so "trace" is an upper bound.

The run is cold (`TRIJAX_TEST_CACHE=off`: nothing read from the lasting compilation cache
of earlier runs) unless `--warm`.
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

EVENTS = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower",
          "backend_compile_duration": "compile"}


def read(folder):
    per_test, programs = {}, []
    for path in glob.glob(os.path.join(folder, "*.json")):
        with open(path) as f:
            data = json.load(f)
        if path.endswith(".programs.json"):
            programs += data
        else:
            per_test.update(data)
    return per_test, programs


def tables(per_test, programs, top=25):
    files = collections.defaultdict(collections.Counter)
    for test, events in per_test.items():
        row = files[test.split("::")[0]]
        row["tests"] += test != "(collection)"
        for event, seconds in events.items():
            row[EVENTS.get(event.rsplit("/", 1)[-1], event)] += seconds
    total = collections.Counter()
    lines = [f"{'file':44s} {'tests':>5s} {'wall':>7s} {'trace':>7s} {'lower':>7s} {'compile':>7s} {'other':>7s}"]
    for name, row in sorted(files.items(), key=lambda kv: -kv[1]["wall"]):
        row["other"] = max(row["wall"] - row["trace"] - row["lower"] - row["compile"], 0.0)
        total.update(row)
        lines.append(f"{name:44s} {row['tests']:5d} " + " ".join(f"{row[k]:7.1f}" for k in
                                                                 ("wall", "trace", "lower", "compile", "other")))
    lines.append(f"{'total':44s} {total['tests']:5d} " + " ".join(f"{total[k]:7.1f}" for k in
                                                                 ("wall", "trace", "lower", "compile", "other")))
    compiled = collections.defaultdict(lambda: [0, 0.0])
    for _, event, name, seconds in programs:
        if event == "backend_compile_duration":
            compiled[name][0] += 1
            compiled[name][1] += seconds
    lines += ["", f"{'program':44s} {'compiled':>8s} {'seconds':>8s}"]
    for name, (count, seconds) in sorted(compiled.items(), key=lambda kv: -kv[1][1])[:top]:
        lines.append(f"{name[:44]:44s} {count:8d} {seconds:8.1f}")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--read", metavar="FOLDER", help="only print the tables of an earlier run's files")
    ap.add_argument("--out", metavar="FOLDER", help="where the run's files go (default: a new temporary folder)")
    ap.add_argument("--warm", action="store_true", help="read the lasting compilation cache of earlier runs")
    ap.add_argument("pytest_args", nargs="*", help="passed on to pytest (e.g. a test file)")
    args = ap.parse_args(argv)
    folder = args.read
    if folder is None:
        folder = args.out or tempfile.mkdtemp(prefix="trijax-suite-profile-")
        start = time.perf_counter()
        env = dict(os.environ, TRIJAX_TEST_PROFILE=folder)
        if not args.warm:
            env["TRIJAX_TEST_CACHE"] = "off"
        rc = subprocess.call([sys.executable, "-m", "pytest", *args.pytest_args], env=env)
        print(f"pytest exit status {rc}, {time.perf_counter() - start:.0f} s; files in {folder}")
    print(tables(*read(folder)))


if __name__ == "__main__":
    main()
