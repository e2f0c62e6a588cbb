"""Shared pieces of the benchmarks: the benchmark gait set, timing, accuracy, JSON output.

**The benchmark gait set** (`benchmark_gaits`): random gaits around the equilateral mean
triangle `(1, 1, 1)`, `H` harmonics (default 2) with independent standard-normal
coefficients, each gait scaled to a peak relative side amplitude of exactly 0.2
(`Gait.with_amplitude` on 1024 samples). With `R = 0.1` every such gait is valid: the sides stay
in `[0.8, 1.2]`, far from contact (`2R = 0.2`), and every triangle inequality keeps a margin
of at least `0.4` (13% of the perimeter); `check_valid` certifies this with
`trijax.validate`. Seeded, so every run uses the same gaits.
"""

from __future__ import annotations

import json
import os
import platform
import time

import jax
import numpy as np

import trijax as tj

RADIUS = 0.1
AMPLITUDE = 0.2
SEED = 2012
RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def benchmark_gaits(count: int, harmonics: int = 2, seed: int = SEED) -> tj.Gait:
    """`count` gaits of the benchmark set (see module docstring), batched, `(count, 3, H)`."""
    rng = np.random.default_rng(seed + 1000 * harmonics)
    cos = rng.standard_normal((count, 3, harmonics))
    sin = rng.standard_normal((count, 3, harmonics))
    parts = []
    for start in range(0, count, 16384):  # bounded memory for the amplitude samples
        raw = tj.Gait(np.ones((min(16384, count - start), 3)), cos[start:start + 16384], sin[start:start + 16384])
        scaled = raw.with_amplitude(AMPLITUDE, samples=1024)
        parts.append((np.asarray(scaled.cos), np.asarray(scaled.sin)))
    return tj.Gait(np.ones((count, 3)), np.concatenate([c for c, _ in parts]), np.concatenate([s for _, s in parts]))


def check_valid(gait: tj.Gait, robot: tj.Robot) -> None:
    tj.validate(gait, robot)


def take(gait: tj.Gait, idx) -> tj.Gait:
    return jax.tree_util.tree_map(lambda x: x[idx], gait)


def best_time(fn, *args, repeats: int = 5, min_time: float = 0.0):
    """Best wall time of `fn(*args)` (blocked) over `repeats` runs after one warm-up call.

    With `min_time`, each run repeats the call until it has taken at least that long and
    reports the mean over the run (for calls of microseconds)."""
    jax.block_until_ready(fn(*args))
    return min(mean_call_time(fn, *args, min_time=min_time) for _ in range(repeats))


def mean_call_time(fn, *args, min_time: float = 0.0):
    """Wall time per blocked call of `fn(*args)`, the call repeated until at least
    `min_time` has passed (once when 0)."""
    calls, t0 = 0, time.perf_counter()
    while True:
        jax.block_until_ready(fn(*args))
        calls += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= min_time:
            return elapsed / calls


def relative_error(net, ref, floor: float = 1e-6):
    """Per gait `max(|dZ - dZ_ref| / max(|dZ_ref|, floor), |dth - dth_ref| / max(|dth_ref|, floor))`.

    `floor` (units of `L`, resp. radians) keeps the measure finite where a component vanishes
    exactly (no net translation in the `"stokes"` model)."""
    net, ref = np.asarray(net), np.asarray(ref)
    trans = np.linalg.norm(net[..., :2] - ref[..., :2], axis=-1) / np.maximum(
        np.linalg.norm(ref[..., :2], axis=-1), floor)
    rot = np.abs(net[..., 2] - ref[..., 2]) / np.maximum(np.abs(ref[..., 2]), floor)
    return np.maximum(trans, rot)


def machine():
    return dict(platform=platform.platform(), processor=platform.processor(), cpus=os.cpu_count(),
                jax=jax.__version__, devices=[str(d) for d in jax.devices()],
                load_average=os.getloadavg())


def write_json(folder, name, payload):
    os.makedirs(folder, exist_ok=True)
    payload = dict(payload, machine=machine(), time=time.strftime("%Y-%m-%d %H:%M:%S"))
    path = os.path.join(folder, name)
    with open(path + ".tmp", "w") as f:
        json.dump(payload, f, indent=1, default=float)
    os.replace(path + ".tmp", path)
    return path


def baseline(path=None):
    """The scipy baseline's rates per model: `{model: gaits/s}`, from the JSON that
    `baseline_scipy.py` (or `run_all.py`) wrote; `None` if there is none."""
    path = path or os.path.join(RESULTS, "baseline_scipy.json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        data = json.load(f)
    return {row["model"]: row["gaits_per_s"] for row in data["rows"]}


def ratio(rate, model, base):
    """`rate` as a multiple of the scipy baseline of the same model (`nan` without one)."""
    if not base or model not in base:
        return float("nan")
    return rate / base[model]


def fmt_ratio(x):
    return "   n/a" if x != x else f"{x:8.3g}x"
