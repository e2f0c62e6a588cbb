"""A 10^6-gait sweep to disk with `tj.sweep`: wall time, rate, peak memory, resumption.

The gaits are the benchmark set (`_common.benchmark_gaits`, H = 2, amplitude 0.2, RPY,
R = 0.1), generated chunk by chunk from the chunk index (`gaits=` a function), so the
million gaits never exist at once. Correctness first: two chunks are recomputed directly
with `tj.period_summary` and compared. Then the sweep is interrupted after a few chunks
(`on_chunk` raising) and resumed, and the resumed result is compared with an uninterrupted
one. Peak resident memory of this process (`ru_maxrss`) is reported before and after, to
show that it does not grow with the number of gaits.

Then the accuracy and speed of the refinement a sweep does inside its program: sweeps of
2 x 10^4 gaits (chunk 10^4) at amplitude 0.2 (the benchmark set) and 0.4 (`tj.random_gaits`,
flat spectrum, triangle margin 0.05), their worst error against 2048 nodes (translation
relative to the translation, rotation to the rotation) and their rate, best of three.

    python benchmarks/bench_sweep.py [--count 1000000] [--chunk 32768]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time

import jax
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import RADIUS, RESULTS, benchmark_gaits, relative_error, write_json  # noqa: E402


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


class Stop(Exception):
    pass


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=1_000_000)
    p.add_argument("--chunk", type=int, default=32_768)
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    robot = tj.Robot(RADIUS, "rpy")
    count, chunk = args.count, args.chunk

    def gaits(i):  # the gaits of chunk i, reproducible from i alone
        return benchmark_gaits(min(chunk, count - i * chunk), seed=10_000 + i)

    fields = tj.summary_fields("net", "mean_power", "mean.omega", "speed_per_power")
    folder = tempfile.mkdtemp(prefix="trijax-sweep-")
    try:
        start_mb = peak_mb()
        # Warm-up on a small sweep (compilation), then the timed one.
        tj.sweep(fields, gaits, robot, os.path.join(folder, "warm"), count=min(count, chunk), chunk=chunk,
                 progress=False, load=False)
        warm_mb = peak_mb()
        rss = []
        t0 = time.perf_counter()
        tj.sweep(fields, gaits, robot, os.path.join(folder, "full"), count=count, chunk=chunk, load=False,
                 progress=False, on_chunk=lambda i, r: rss.append(peak_mb()))
        wall = time.perf_counter() - t0
        t2 = time.perf_counter()
        for i in range(min(4, -(-count // chunk))):
            gaits(i)
        gen = (time.perf_counter() - t2) / min(4, -(-count // chunk)) * (-(-count // chunk))
        after_mb = peak_mb()
        out = tj.load_sweep(os.path.join(folder, "full"))
        size_mb = sum(os.path.getsize(os.path.join(folder, "full", f))
                      for f in os.listdir(os.path.join(folder, "full"))) / 2**20
        # Correctness: two chunks against a direct evaluation.
        diff = 0.0
        for i in (0, (count - 1) // chunk):
            direct = tj.period_summary(gaits(i), robot)
            got = out["net"][i * chunk:(i + 1) * chunk]
            diff = max(diff, float(np.max(np.abs(got - np.asarray(direct.net)))))
        # Interrupt after 3 chunks, resume, compare with the uninterrupted sweep.
        part = os.path.join(folder, "part")

        def stop(index, results):
            if index == 2:
                raise Stop

        small = min(count, 8 * chunk)
        try:
            tj.sweep(fields, gaits, robot, part, count=small, chunk=chunk, progress=False, on_chunk=stop, load=False)
        except Stop:
            pass
        t1 = time.perf_counter()
        resumed = tj.sweep(fields, gaits, robot, part, count=small, chunk=chunk, progress=False)
        resume_wall = time.perf_counter() - t1
        same = all(np.array_equal(resumed[k], out[k][:small]) for k in resumed)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    row = dict(count=count, chunk=chunk, wall_s=wall, rate=count / wall, max_abs_diff_vs_direct=diff,
               peak_rss_mb_start=start_mb, peak_rss_mb_after_warmup=warm_mb, peak_rss_mb_after_sweep=after_mb,
               disk_mb=size_mb, gait_generation_s=gen, peak_rss_mb_per_chunk=rss, resumed_equals_uninterrupted=same, resume_wall_s=resume_wall,
               resume_chunks=-(-small // chunk) - 3)
    print(f"sweep of {count} gaits (rpy, H=2), chunk {chunk}: {wall:.1f} s, {count / wall:.3g} gaits/s; "
          f"(of which about {gen:.1f} s generating the gaits); max |diff| to direct evaluation {diff:.1e}; "
          f"on disk {size_mb:.0f} MB")
    marks = sorted({0, 1, len(rss) // 4, len(rss) // 2, len(rss) - 1})
    print("peak RSS after chunk " + ", ".join(f"{i + 1}: {rss[i]:.0f} MB" for i in marks))
    print(f"peak RSS {start_mb:.0f} MB at start, {warm_mb:.0f} MB after the warm-up chunk, {after_mb:.0f} MB "
          f"after all {count} gaits; interrupted after 3 of {-(-small // chunk)} chunks and resumed in "
          f"{resume_wall:.1f} s: {'equal' if same else 'DIFFERENT'} to the uninterrupted sweep")
    if not (diff < 1e-12 and same):
        raise RuntimeError("sweep check failed")
    row["refinement"] = refinement(robot)
    write_json(args.out, "bench_sweep.json", row)
    return row


def refinement(robot, count=20_000, chunk=10_000):
    """Sweeps at amplitudes 0.2 and 0.4 (module docstring): worst error and rate."""
    sets = {0.2: benchmark_gaits(count),
            0.4: tj.random_gaits(jax.random.key(5), count, harmonics=2, eps=0.4, robot=robot, spectrum="flat",
                                 triangle_margin=0.05)}
    reference = jax.jit(lambda g: tj.net_motion(g, robot, nodes=2048))
    rows = []
    folder = tempfile.mkdtemp(prefix="trijax-sweep-")
    try:
        for amp, g in sets.items():
            times = []
            for i in range(3):
                t0 = time.perf_counter()
                out = tj.sweep(tj.summary_fields("net"), g, robot, os.path.join(folder, f"{amp}-{i}"), chunk=chunk,
                               name="net", progress=False)
                times.append(time.perf_counter() - t0)
            err = float(relative_error(out["net"], reference(g), floor=0.0).max())
            rows.append(dict(amplitude=amp, count=count, worst_error=err, rate=count / min(times[1:]),
                             first_call_s=times[0]))
            print(f"sweep of {count} gaits at amplitude {amp}: worst error {err:.1e} (per component, against 2048 "
                  f"nodes), {count / min(times[1:]):.3g} gaits/s (first call {times[0]:.2f} s)")
            if err >= 1e-9:
                raise RuntimeError(f"sweep at amplitude {amp} misses 1e-9")
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return rows


if __name__ == "__main__":
    main()
