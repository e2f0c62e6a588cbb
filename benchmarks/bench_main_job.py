"""The main job's phases, cold and warm: `trijax optimize --zero-rotation` (issue 12).

Runs the command line twice in fresh interpreters (`python -m trijax optimize ...`), each
with the same options and its own output folder:

1. **cold**: JAX's persistent compilation cache in a new, empty folder
   (`TRIJAX_CACHE_DIR`), so everything is compiled;
2. **warm**: the same cache folder, now filled by the cold run.

Each run records its phases in `result.json` (`phases_s`: setup, optimise-compile,
optimise, polish, evaluate, certify, figures); the wall time is measured here around the
process. The warm run must reproduce the cold run's result (gait coefficients and
objective) to 1e-9. Targets: cold wall time at most 2x the optimisation steps themselves
(the `optimise` phase: steps after the first, which compiles), warm at most half the cold.

    python benchmarks/bench_main_job.py [--starts 256 --steps 300 --harmonics 2] [-- more flags]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from _common import RESULTS, write_json  # noqa: E402

PHASES = ("setup", "optimise-compile", "optimise", "polish", "evaluate", "certify", "figures")


def run(out, cache, flags):
    env = dict(os.environ, TRIJAX_CACHE_DIR=cache, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "trijax", "optimize", *flags, "--out", out],
                          capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    if proc.returncode not in (0, 1):
        raise SystemExit(f"trijax optimize failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    with open(os.path.join(out, "result.json")) as f:
        res = json.load(f)
    return wall, res, proc.stderr


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=256)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--harmonics", type=int, default=2)
    p.add_argument("extra", nargs="*", help="more flags for trijax optimize (after --)")
    args = p.parse_args(argv)
    flags = ["--zero-rotation", "--starts", str(args.starts), "--steps", str(args.steps),
             "--harmonics", str(args.harmonics), *args.extra]
    tmp = tempfile.mkdtemp(prefix="trijax-bench-main-")
    try:
        cache = os.path.join(tmp, "xla")
        cold_wall, cold, log = run(os.path.join(tmp, "cold"), cache, flags)
        warm_wall, warm, _ = run(os.path.join(tmp, "warm"), cache, flags)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    diff = max(abs(a - b) for key in ("cos", "sin") for ra, rb in zip(cold["gait"][key], warm["gait"][key])
               for a, b in zip(ra, rb))
    diff = max(diff, abs(cold["objective_value_normalised"] - warm["objective_value_normalised"]))
    steps = cold["phases_s"].get("optimise", float("nan"))
    rows = []
    print(f"trijax optimize {' '.join(flags)}  (load average {os.getloadavg()[0]:.2f} at the end)")
    print("| phase | cold (s) | warm (s) |")
    print("|---|---|---|")
    for name in PHASES:
        c, w = cold["phases_s"].get(name), warm["phases_s"].get(name)
        if c is None and w is None:
            continue
        rows.append({"phase": name, "cold_s": c, "warm_s": w})
        print(f"| {name} | {c if c is not None else '-'} | {w if w is not None else '-'} |")
    other = [w - sum(r["phases_s"].values()) for w, r in ((cold_wall, cold), (warm_wall, warm))]
    print(f"| other: interpreter, imports, exit | {other[0]:.1f} | {other[1]:.1f} |")
    print(f"| **wall (process)** | **{cold_wall:.1f}** | **{warm_wall:.1f}** |")
    ok_cold = cold_wall <= 2 * steps
    ok_warm = warm_wall <= 0.5 * cold_wall
    print(f"cold / optimisation steps = {cold_wall / steps:.2f} (target <= 2: {'met' if ok_cold else 'NOT met'}); "
          f"warm / cold = {warm_wall / cold_wall:.2f} (target <= 0.5: {'met' if ok_warm else 'NOT met'}); "
          f"largest difference warm vs cold {diff:.1e} (required <= 1e-9: {'ok' if diff <= 1e-9 else 'FAILED'})")
    write_json(RESULTS, "main_job.json", {
        "flags": flags, "phases": rows, "cold_wall_s": cold_wall, "warm_wall_s": warm_wall,
        "steps_s": steps, "cold_over_steps": cold_wall / steps, "warm_over_cold": warm_wall / cold_wall,
        "max_difference": diff, "load_average": os.getloadavg(), "status": cold["status"], "value": cold["efficiency_speed_per_power"],
    })
    return 0 if diff <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
