"""Compile times of the main entry points, each measured in a fresh Python process.

For each entry point a new interpreter imports trijax, builds its inputs (RPY, H = 2,
batch 10^4 of the benchmark set; `simulate`: one gait, default settings) and measures
`jax.jit(f).lower(*args)` (tracing) and `.compile()` (XLA) separately, so no in-process
cache can help. (JAX's persistent compilation cache is off unless configured.)

    python benchmarks/bench_compile.py [--entries net_motion,...]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import RESULTS, write_json  # noqa: E402

SETUP = """
import sys, time, json
sys.path.insert(0, {here!r})
import jax, jax.numpy as jnp
import trijax as tj
from _common import benchmark_gaits, take, RADIUS
robot = tj.Robot(RADIUS, "rpy")
g = benchmark_gaits(10_000)
def loss(c, s):
    net = tj.net_motion(tj.Gait(g.mean, c, s), robot)
    return jnp.sum(net[..., 0] ** 2 + net[..., 1] ** 2)
ENTRIES = dict(
    net_motion=(lambda g: tj.net_motion(g, robot), (g,)),
    grad_net_motion=(jax.grad(loss, argnums=(0, 1)), (g.cos, g.sin)),
    simulate=(lambda g: tj.simulate(g, robot), (take(g, 0),)),
    simulate_batch=(lambda g: tj.simulate_batch(g, robot, samples_per_period=1, rtol=1e-9), (g,)),
    paper_surrogate=(lambda g: tj.paper_surrogate(g, robot), (g,)),
    period_summary=(lambda g: tj.period_summary(g, robot), (g,)),
)
fn, args = ENTRIES[{entry!r}]
t0 = time.perf_counter()
lowered = jax.jit(fn).lower(*args)
t1 = time.perf_counter()
compiled = lowered.compile()
t2 = time.perf_counter()
jax.block_until_ready(compiled(*args))
print(json.dumps(dict(trace=t1 - t0, compile=t2 - t1)))
"""

ENTRIES = ("net_motion", "grad_net_motion", "simulate", "simulate_batch", "paper_surrogate", "period_summary")


def measure(entry):
    code = SETUP.format(here=os.path.dirname(os.path.abspath(__file__)), entry=entry)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    if run.returncode:
        raise RuntimeError(f"{entry}: {run.stderr[-2000:]}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--entries", default=",".join(ENTRIES))
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    rows = []
    print(f"compile times, fresh process each, load average {os.getloadavg()[0]:.2f}")
    print(f"{'entry point':18s} {'trace s':>8s} {'compile s':>10s} {'total s':>8s}")
    for entry in args.entries.split(","):
        r = dict(entry=entry, **measure(entry))
        r["total"] = r["trace"] + r["compile"]
        rows.append(r)
        print(f"{entry:18s} {r['trace']:8.2f} {r['compile']:10.2f} {r['total']:8.2f}", flush=True)
    write_json(args.out, "bench_compile.json", dict(rows=rows))
    return rows


if __name__ == "__main__":
    main()
