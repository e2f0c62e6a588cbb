"""The measured roofline of the per-period map on this machine: how fast could it run?

Issue 16 asks for 1e6 gait-periods/s at batch 10^4 (RPY, H = 2, default accuracy) "or the
measured roofline with the reason it cannot go further". This script measures that bound
for the program trijax runs, in three steps, and compares it with the program's speed:

1. **The work of one gait-period.** `jax.jit(tj.net_motion)` (default nodes and checks) is
   compiled for one chunk (`CHUNK` = 256 gaits: one vmapped kernel, no loop), and every
   instruction of its optimised HLO, fused computations included, is counted by its output
   elements and sorted into classes: simple elementwise arithmetic (add, multiply, compare,
   select, ...; a complex add counts 2, a complex multiply 6), divisions, square roots,
   transcendentals, reductions (their input elements), the antiderivative's matrix product
   and the FFTs. Index and layout operations (broadcast, slice, concatenate, bitcast, copies)
   are not counted: the bound is one of arithmetic, and memory traffic is free in it.
2. **What one element-operation of each class costs here**, measured in XLA on arrays of
   the kernel's chunk shape (`256 x 96`), with eight independent dependency chains per
   element so that throughput, not latency, is measured. Before timing, the compiled
   microkernels are checked to hold every operation written (XLA's simplifier must not
   have folded any away). A division and a square root are costed as the time of
   `y / (v + c)` or `sqrt(v + c)` less that of the add. The matrix product and the FFT
   are timed on their own, at the kernel's shapes.
3. **The bound**: the time of one gait-period is at least `sum_class count x cost`;
   its inverse is the roofline rate. It is optimistic: perfect fusion, no memory
   traffic, every arithmetic unit busy on both cores. The costs add if XLA's code does
   not run divisions alongside multiplies and adds; a kernel holding both checks that
   (`overlap`).

4. **Per core** (Linux, two or more CPUs): the costs of step 2 measured again in a process
   started on one CPU (`os.sched_setaffinity` before JAX starts, so XLA's thread pool has one
   thread and no kernel is split), which gives the arithmetic's time on one core, divided
   by the number of CPUs: the **per-core bound**, with every core busy on its share of every
   operation, the matrix product's and the FFTs' included (XLA splits those little or not
   at all over its threads, so the bound of step 3 counts them at about one thread's
   cost). Then the same map in one such single-CPU process per CPU, each on its share of
   the batch, all timed at once (**one stream per core**).
   Their rate against the per-core bound says whether the program's kernels reach the
   arithmetic's speed; the map in one process against it says what XLA's threading within
   one process leaves of it. Each stream's result is checked against this process's map of
   the same gaits.

The map is timed twice: under `jax.jit` (as inside a caller's jitted program) and as the
eager call of a concrete batch, which trijax splits over one host thread per core, each
running a program compiled without XLA's own splitting (`trijax/_core/_streams.py`),
with and without its certified validation.

The count is checked against XLA's own cost analysis (within 30%: XLA also counts the FFT),
the map's result at batch 10^4 against the chunk alone and against twice the nodes; then
the map is timed at batch 10^4, in alternation with the costs.
The ratio of the two says how far from the bound trijax runs, and the per-class times
say what the bound is made of (the reason a faster map needs less arithmetic, not better
kernels, once the ratio is near 1).

    python benchmarks/roofline.py [--batch 10000] [--model rpy] [--nodes N] [--no-per-core]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time

# A per-core worker (`_start`) is confined to its CPU before JAX starts its thread pool.
if os.environ.get("TRIJAX_ROOFLINE_CPU"):
    os.sched_setaffinity(0, {int(os.environ["TRIJAX_ROOFLINE_CPU"])})

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import RADIUS, RESULTS, benchmark_gaits, mean_call_time, take, write_json  # noqa: E402
from trijax._core._streams import streams as tj_streams  # noqa: E402  (how many host threads)

CHUNK = 256  # gaits per chunk of the map (README, "Many gaits"): one kernel, no loop

SIMPLE = {"add", "subtract", "multiply", "negate", "select", "compare", "maximum", "minimum", "abs",
          "floor", "ceil", "round-nearest-even", "round-nearest-afz", "and", "or", "not", "xor",
          "convert", "is-finite", "sign", "clamp"}
DIVIDE = {"divide", "remainder"}
SQRT = {"sqrt", "rsqrt", "cbrt"}
TRANSCENDENTAL = {"exponential", "log", "sine", "cosine", "tanh", "power", "atan2",
                  "exponential-minus-one", "log-plus-one", "logistic"}
# weights of a complex operation in real ones of its class (divide: one real division, plus
# simple ones)
COMPLEX_SIMPLE = {"add": 2, "subtract": 2, "negate": 2, "multiply": 6, "select": 2}

_INSTR = re.compile(r"^\s*(?:ROOT )?%([\w.\-]+) = (\(?[\w\[\]{},:\s/]*?\)?) ([\w\-]+)\((.*)$")
_ARRAY = re.compile(r"(\w+)\[([\d,]*)\]")


def _elements(shape: str) -> int:
    return int(np.prod([int(x) for x in shape.split(",") if x])) if shape else 1


def count_work(hlo: str, batch: int) -> dict:
    """Per gait: element-operations by class, from the optimised HLO text (module docstring)."""
    shapes = {}  # instruction name -> (dtype, elements, dims) of its (first) output
    instrs = []
    for line in hlo.splitlines():
        m = _INSTR.match(line)
        if not m:
            continue
        name, out, op, rest = m.groups()
        arrays = _ARRAY.findall(out)
        if not arrays:
            continue
        dtype, shape = arrays[0]
        shapes[name] = (dtype, _elements(shape), [int(x) for x in shape.split(",") if x])
        instrs.append((name, op, rest))
    work = collections.Counter()
    for name, op, rest in instrs:
        dtype, n, dims = shapes[name]
        operands = re.findall(r"%([\w.\-]+)", rest.split("),")[0])
        if op in SIMPLE:
            work["simple"] += n * (COMPLEX_SIMPLE.get(op, 1) if dtype.startswith("c") else 1)
        elif op in DIVIDE:
            work["divide"] += n
            if dtype.startswith("c"):
                work["simple"] += 8 * n
        elif op in SQRT:
            work["sqrt"] += n
        elif op in TRANSCENDENTAL:
            work["transcendental"] += n
        elif op == "reduce":
            work["simple"] += shapes[operands[0]][1] if operands and operands[0] in shapes else n
        elif op == "dot":
            lhs = shapes[operands[0]][2]
            contract = re.search(r"lhs_contracting_dims=\{([\d,]*)\}", rest)
            k = math.prod(lhs[int(d)] for d in contract.group(1).split(",") if d) if contract else 1
            work["dot_flops"] += 2 * n * k
            work.setdefault("dot_shapes", set()).add((tuple(lhs), tuple(shapes[operands[1]][2])))
        elif op == "fft":
            length = int(re.search(r"fft_length=\{(\d+)", rest).group(1))
            kind = re.search(r"fft_type=(\w+)", rest).group(1)
            work.setdefault("fft_calls", []).append((kind, tuple(shapes[operands[0]][2]), length))
    out = {k: v / batch for k, v in work.items() if isinstance(v, (int, float))}
    out["dot_shapes"] = sorted(work.get("dot_shapes", ()))
    out["fft_calls"] = work.get("fft_calls", [])
    return out


# One step of a dependency chain per kind of microkernel, and the HLO opcode it must keep.
STEPS = {
    "mul+add": (lambda v, y: v * y + 0.5, " multiply("),
    "add": (lambda v, y: v + y, " add("),
    "div+add": (lambda v, y: y / (v + 0.5), " divide("),
    "sqrt+add": (lambda v, y: jnp.sqrt(v + 0.5), " sqrt("),
    "exp+mul": (lambda v, y: jnp.exp(-v * y), " exponential("),
}


def _kernel(kinds, shape, length: int = 32, rounds: int = 20):
    """`(timer, operations)`: a compiled kernel of one dependency chain per entry of `kinds`
    (`STEPS`; eight entries of a kind give eight independent chains), each `length` steps
    long, summed at the end of each of `rounds` loop iterations; checked to keep every
    operation written and to be finite. The timer gives seconds per call."""
    def body(i, c):
        x, y = c
        s = 0.0
        for j, kind in enumerate(kinds):
            v = x + 0.01 * j
            for _ in range(length):
                v = STEPS[kind][0](v, y)
            s = s + v
        return s * (1.0 / len(kinds)), y

    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.uniform(0.5, 1.0, shape))
    # a factor near 1 keeps products and quotients bounded over the chains
    y = jnp.asarray(rng.uniform(0.5, 1.0, shape) if "exp+mul" in kinds else rng.uniform(1 - 1e-6, 1 + 1e-6, shape))
    f = jax.jit(lambda x, y: jax.lax.fori_loop(0, rounds, body, (x, y))[0]).lower(x, y).compile()
    hlo = f.as_text()
    for kind in set(kinds):
        written = kinds.count(kind) * length
        if hlo.count(STEPS[kind][1]) < written:
            raise RuntimeError(f"microkernel {kind}: {hlo.count(STEPS[kind][1])} of {written} operations left after XLA")
    if not bool(jnp.all(jnp.isfinite(f(x, y)))):
        raise RuntimeError(f"microkernel {kinds}: non-finite result")
    return (lambda: mean_call_time(f, x, y, min_time=0.05)), math.prod(shape) * len(kinds) * length * rounds


def _micro(kind: str, shape, chains: int = 8):
    """A timer: `() -> seconds per element-operation of kind` (module docstring, step 2)."""
    timer, ops = _kernel([kind] * chains, shape)
    return lambda: timer() / ops


def overlap(shape):
    """`(t_div, t_muladd, t_both)`: eight chains of divisions, eight of multiply-adds, and
    both in one kernel. Adding the classes' costs assumes that XLA's code does not overlap
    the divider with the multiply and add pipes: `t_both` near `t_div + t_muladd` says so,
    near `max` would say the bound should be a maximum instead."""
    timers = [_kernel(kinds, shape)[0] for kinds in (["div+add"] * 8, ["mul+add"] * 8, ["div+add", "mul+add"] * 8)]
    return tuple(min(t() for _ in range(3)) for t in timers)


def cost_timers(shape) -> dict:
    """Timers of seconds per element-operation by class (module docstring): a division, a
    square root, an exponential each less the simple operation it comes with."""
    t = {k: _micro(k, shape) for k in ("mul+add", "add", "div+add", "sqrt+add", "exp+mul")}

    def measure():
        pair = t["mul+add"]()  # a multiply and an add, in parallel pipes
        return {"simple": pair / 2, "add_alone": t["add"](), "divide": max(t["div+add"]() - pair / 2, 0.0),
                "sqrt": max(t["sqrt+add"]() - pair / 2, 0.0),
                "transcendental": max(t["exp+mul"]() - pair / 2, 0.0)}

    return measure


def library_timers(work: dict, batch: int) -> dict:
    """Timers of seconds per gait of the kernel's matrix products and FFTs, each alone at
    its shape (one chunk of `batch` gaits)."""
    rng = np.random.default_rng(1)
    calls = {"dot": [], "fft": []}
    for lhs, rhs in work["dot_shapes"]:
        a, b = jnp.asarray(rng.standard_normal(lhs)), jnp.asarray(rng.standard_normal(rhs))
        calls["dot"].append((jax.jit(lambda a, b: jnp.tensordot(a, b, axes=((a.ndim - 1,), (0,)))), (a, b)))
    for kind, shape, length in work["fft_calls"]:
        if kind == "RFFT":
            args, f = (jnp.asarray(rng.standard_normal(shape)),), jax.jit(lambda x: jnp.fft.rfft(x, axis=-1))
        else:
            args = (jnp.asarray(rng.standard_normal(shape) + 1j * rng.standard_normal(shape)),)
            f = {"FFT": jax.jit(lambda x: jnp.fft.fft(x, axis=-1)), "IFFT": jax.jit(lambda x: jnp.fft.ifft(x, axis=-1)),
                 "IRFFT": jax.jit(lambda x, n=length: jnp.fft.irfft(x, n=n, axis=-1))}[kind]
        calls["fft"].append((f, args))
    for fns in calls.values():
        for f, args in fns:
            jax.block_until_ready(f(*args))
    return lambda: {k: sum(mean_call_time(f, *args, min_time=0.05) for f, args in fns) / batch
                    for k, fns in calls.items()}


def _bound_parts(work: dict, unit: dict, lib: dict) -> dict:
    """Seconds per gait-period by class: the work at the measured costs (step 3)."""
    return {
        "simple arithmetic": work.get("simple", 0.0) * unit["simple"],
        "divisions": work.get("divide", 0.0) * unit["divide"],
        "square roots": work.get("sqrt", 0.0) * unit["sqrt"],
        "transcendentals": work.get("transcendental", 0.0) * unit["transcendental"],
        "matrix product (antiderivative)": lib["dot"],
        "FFT": lib["fft"],
    }


def _best_costs(shape, work, rounds):
    unit_timer, lib_timer = cost_timers(shape), library_timers(work, shape[0])
    units, libs = [unit_timer() for _ in range(rounds)], [lib_timer() for _ in range(rounds)]
    return {k: min(u[k] for u in units) for k in units[0]}, {k: min(v[k] for v in libs) for k in libs[0]}


def _worker(spec: dict) -> None:
    """A per-core worker (module docstring, step 4), started on one CPU by `_start`: `costs`
    prints the costs of step 2 on that core; `stream` compiles the map for its share of the
    batch, saves its result, prints `ready`, waits for a line on stdin, then times the map for
    `seconds` and prints the seconds per call."""
    if spec["mode"] == "costs":
        work = dict(spec["work"], dot_shapes=[tuple(map(tuple, d)) for d in spec["work"]["dot_shapes"]],
                    fft_calls=[(k, tuple(s), n) for k, s, n in spec["work"]["fft_calls"]])
        unit, lib = _best_costs(tuple(spec["shape"]), work, spec["rounds"])
        print(json.dumps(dict(unit=unit, lib=lib)), flush=True)
        return
    robot = tj.Robot(RADIUS, spec["model"])
    gaits = take(benchmark_gaits(spec["batch"]), slice(spec["start"], spec["stop"]))
    net = jax.jit(lambda g: tj.net_motion(g, robot, nodes=spec["nodes"]))
    np.save(spec["result"], np.asarray(net(gaits)))
    print("ready", flush=True)
    sys.stdin.readline()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < spec["seconds"]:
        jax.block_until_ready(net(gaits))
        calls += 1
    print(json.dumps(dict(per_call=(time.perf_counter() - start) / calls, calls=calls)), flush=True)


def _start(cpu: int, spec: dict) -> subprocess.Popen:
    """This script as a `_worker` in a new process confined to `cpu` from its start."""
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", json.dumps(spec)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, TRIJAX_ROOFLINE_CPU=str(cpu)))


def _last_json(proc: subprocess.Popen) -> dict:
    out, _ = proc.communicate(timeout=900)
    if proc.returncode:
        raise RuntimeError(f"per-core worker failed (exit status {proc.returncode})")
    return json.loads(out.strip().splitlines()[-1])


def per_core(args, work, reference, rounds: int = 2, seconds: float = 2.0):
    """Step 4 (module docstring): `None` where the CPUs cannot be pinned or there is one."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cpus) < 2:
        return None
    plain = {k: work[k] for k in work if k not in ("dot_shapes", "fft_calls")}
    spec = dict(mode="costs", shape=[CHUNK, args.nodes], rounds=args.rounds,
                work=dict(plain, dot_shapes=[list(map(list, d)) for d in work["dot_shapes"]],
                          fft_calls=[[k, list(s), n] for k, s, n in work["fft_calls"]]))
    one = _last_json(_start(cpus[0], spec))
    parts = _bound_parts(work, one["unit"], one["lib"])
    one_core = sum(parts.values())
    shares = np.linspace(0, args.batch, len(cpus) + 1).round().astype(int)
    rates, agree = [], 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(rounds):
            procs = []
            for j, cpu in enumerate(cpus):
                procs.append(_start(cpu, dict(mode="stream", model=args.model, batch=args.batch, nodes=args.nodes,
                                              start=int(shares[j]), stop=int(shares[j + 1]), seconds=seconds,
                                              result=os.path.join(tmp, f"net{j}.npy"))))
            for proc in procs:  # every stream compiled before any is timed
                if proc.stdout.readline().strip() != "ready":
                    raise RuntimeError("per-core worker failed before timing")
            for proc in procs:
                proc.stdin.write("go\n")
                proc.stdin.flush()
            times = [_last_json(proc)["per_call"] for proc in procs]
            rates.append(sum(int(shares[j + 1] - shares[j]) / t for j, t in enumerate(times)))
            for j in range(len(cpus)):
                got, want = np.load(os.path.join(tmp, f"net{j}.npy")), reference[shares[j]:shares[j + 1]]
                agree = max(agree, float(np.max(np.abs(got - want)) / np.max(np.abs(want))))
    if not agree < 1e-12:
        raise RuntimeError(f"a stream's map differs from this process's by {agree:.1e}")
    return dict(cpus=len(cpus), cost_per_op_one_core_s=one["unit"], library_one_core_s=one["lib"],
                bound_parts_one_core_s=parts, bound_one_core_s=one_core, bound_s=one_core / len(cpus),
                roofline_rate=len(cpus) / one_core, streams_rate=max(rates), streams_rates=rates,
                streams_vs_process=agree)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=10000)
    p.add_argument("--model", default="rpy")
    p.add_argument("--nodes", type=int, default=None, help="quadrature nodes (default: trijax's default)")
    p.add_argument("--rounds", type=int, default=5, help="alternating timing rounds (the best of each is kept)")
    p.add_argument("--no-per-core", action="store_true", help="skip step 4 (module docstring)")
    p.add_argument("--out", default=RESULTS)
    p.add_argument("--worker", help=argparse.SUPPRESS)  # step 4's processes (`_worker`)
    args = p.parse_args(argv)
    if args.worker:
        return _worker(json.loads(args.worker))
    robot = tj.Robot(RADIUS, args.model)
    gaits = benchmark_gaits(args.batch)
    nodes = args.nodes if args.nodes is not None else tj.default_nodes(gaits.harmonics)
    args.nodes = nodes
    net = jax.jit(lambda g: tj.net_motion(g, robot, nodes=nodes))
    chunk = take(gaits, slice(0, CHUNK))

    # Correctness first: the batch's first chunk equals the chunk alone, and the map is
    # converged (against twice the nodes).
    small, big = net(chunk), net(gaits)
    fine = tj.net_motion(chunk, robot, nodes=2 * nodes, refine=False)
    agree = float(jnp.max(jnp.abs(big[:CHUNK] - small)) / jnp.max(jnp.abs(small)))
    error = float(jnp.max(jnp.abs(small - fine)) / jnp.max(jnp.abs(fine)))
    if not (agree < 1e-12 and error < 1e-9):
        raise RuntimeError(f"map check failed: batch vs chunk {agree:.1e}, vs {2 * nodes} nodes {error:.1e}")

    compiled = net.lower(chunk).compile()
    if " while(" in compiled.as_text():  # counting assumes every instruction runs once
        raise RuntimeError(f"a batch of {CHUNK} gaits is not one chunk of the map any more: set CHUNK")
    work = count_work(compiled.as_text(), CHUNK)
    analysis = compiled.cost_analysis()
    analysis = analysis[0] if isinstance(analysis, (list, tuple)) else analysis
    xla_flops = float(analysis.get("flops", float("nan"))) / CHUNK  # XLA's own count, for comparison
    ours = sum(work.get(k, 0.0) for k in ("simple", "divide", "sqrt", "transcendental", "dot_flops"))
    if not 0.7 < ours / xla_flops < 1.3:  # the HLO text's format changed, or the classes miss an opcode
        raise RuntimeError(f"operation count {ours:.0f} per gait against XLA's cost analysis {xla_flops:.0f}")
    unit_timer, lib_timer = cost_timers((CHUNK, nodes)), library_timers(work, CHUNK)
    # The machine's speed drifts (up to 2x within a minute here): the costs and the map are
    # timed in alternation, and each quantity's best round kept (the least disturbed).
    # The eager call of a concrete batch as well: split over one host thread per core
    # (trijax/_core/_streams.py), which a map inside a caller's `jit` cannot be.
    def eager(g, validate):
        return jax.block_until_ready(tj.net_motion(g, robot, nodes=nodes, refine=False, validate=validate))

    streamed = eager(gaits, False)
    agree_eager = float(jnp.max(jnp.abs(streamed - big)) / jnp.max(jnp.abs(big)))
    if not agree_eager < 1e-12:
        raise RuntimeError(f"map check failed: eager (split over threads) vs jitted {agree_eager:.1e}")
    units, libs, t_chunk, t_batch = [], [], math.inf, math.inf
    t_eager = {False: math.inf, True: math.inf}
    for _ in range(args.rounds):
        units.append(unit_timer())
        libs.append(lib_timer())
        t_chunk = min(t_chunk, mean_call_time(net, chunk, min_time=0.1) / CHUNK)
        t_batch = min(t_batch, mean_call_time(net, gaits, min_time=0.2) / args.batch)
        for validate in t_eager:
            t_eager[validate] = min(t_eager[validate], mean_call_time(
                lambda g, v=validate: eager(g, v), gaits, min_time=0.2) / args.batch)
    unit = {k: min(u[k] for u in units) for k in units[0]}
    lib = {k: min(v[k] for v in libs) for k in libs[0]}
    parts = _bound_parts(work, unit, lib)
    bound = sum(parts.values())
    t_div, t_muladd, t_both = overlap((CHUNK, nodes))
    cores = None if args.no_per_core else per_core(args, work, np.asarray(big))

    print(f"per-period map, {args.model}, H = {gaits.harmonics}, {nodes} nodes (checked: batch vs chunk "
          f"{agree:.0e}, error vs {2 * nodes} nodes {error:.0e}); load average {os.getloadavg()[0]:.2f}")
    print("work per gait-period (element-operations):")
    for k in ("simple", "divide", "sqrt", "transcendental", "dot_flops"):
        print(f"  {k:16s} {work.get(k, 0.0):10.0f}")
    print(f"  (their sum {ours:.0f}; XLA's cost analysis counts {xla_flops:.0f} flops, the FFT's included)")
    print("measured cost per element-operation here (ns): " + ", ".join(
        f"{k} {v * 1e9:.4f}" for k, v in unit.items()))
    print(f"divisions and multiply-adds in one kernel: {t_both * 1e3:.2f} ms, against {t_div * 1e3:.2f} + "
          f"{t_muladd * 1e3:.2f} = {(t_div + t_muladd) * 1e3:.2f} ms alone (no overlap: the costs add)"
          if t_both >= 0.9 * (t_div + t_muladd) else
          f"divisions and multiply-adds in one kernel: {t_both * 1e3:.2f} ms, against {t_div * 1e3:.2f} + "
          f"{t_muladd * 1e3:.2f} ms alone: they overlap, and the sum below overestimates the bound")
    print("the bound, per gait-period:")
    for k, v in parts.items():
        print(f"  {k:34s} {v * 1e6:7.3f} us  ({100 * v / bound:4.1f}%)")
    print(f"  {'total':34s} {bound * 1e6:7.3f} us  -> roofline {1 / bound:.3g} gait-periods/s")
    print(f"trijax: {1 / t_batch:.3g} gait-periods/s at batch {args.batch} ({bound / t_batch:.2f} "
          f"of the roofline), {1 / t_chunk:.3g} at batch {CHUNK}")
    print(f"trijax eagerly, split over {tj_streams()} host threads (`net_motion(..., refine=False)`): "
          f"{1 / t_eager[False]:.3g} gait-periods/s ({bound / t_eager[False]:.2f} of the roofline), "
          f"{1 / t_eager[True]:.3g} with its certified validation ({bound / t_eager[True]:.2f}); "
          f"results as the jitted map's to {agree_eager:.0e}")
    if cores is not None:
        print(f"per core ({cores['cpus']} CPUs; step 4): the same arithmetic on one core "
              f"{cores['bound_one_core_s'] * 1e6:.3f} us per gait-period, of which matrix product and FFT "
              f"{(cores['library_one_core_s']['dot'] + cores['library_one_core_s']['fft']) * 1e6:.3f} us; "
              f"per-core bound {cores['bound_s'] * 1e6:.3f} us -> {cores['roofline_rate']:.3g} gait-periods/s")
        rounds = ", ".join(f"{r:.3g}" for r in cores["streams_rates"])
        print(f"  one stream per core: {cores['streams_rate']:.3g} gait-periods/s "
              f"({cores['streams_rate'] / cores['roofline_rate']:.2f} of the per-core bound; rounds {rounds}; "
              f"results as this process's to {cores['streams_vs_process']:.0e}); the map in this process "
              f"{1 / t_batch / cores['roofline_rate']:.2f} of it")
    result = dict(model=args.model, harmonics=gaits.harmonics, nodes=nodes, batch=args.batch,
                  work_per_gait={k: v for k, v in work.items() if isinstance(v, float)}, xla_flops_per_gait=xla_flops,
                  cost_per_op_s=unit, bound_parts_s=parts, bound_s=bound, roofline_rate=1 / bound,
                  rate=1 / t_batch, rate_chunk=1 / t_chunk, fraction_of_roofline=bound / t_batch,
                  eager=dict(streams=tj_streams(), rate=1 / t_eager[False], fraction_of_roofline=bound / t_eager[False],
                             rate_validated=1 / t_eager[True], fraction_validated=bound / t_eager[True],
                             vs_jitted=agree_eager),
                  overlap_s=dict(divisions=t_div, multiply_adds=t_muladd, both=t_both),
                  check=dict(batch_vs_chunk=agree, error_vs_double_nodes=error), per_core=cores)
    write_json(args.out, "roofline.json", result)
    return result


if __name__ == "__main__":
    main()
