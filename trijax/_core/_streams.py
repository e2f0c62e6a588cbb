"""One stream of work per CPU core: a large batch split over host threads.

On the CPU, XLA splits a kernel over its threads only where its cost model rates the kernel
large enough; in the per-period map that is about a third of the kernels, and the others
run on one core while the rest wait (README, "One stream per core"). A program compiled
without that splitting (`_compile.SERIAL_CPU`: XLA's `cpu-parallel-task-assigner` pass off) runs
wholly on the thread that calls it, and JAX releases Python's lock while it runs, so
`split_rows` hands equal parts of a batch to as many host threads as the process has cores,
each running the same compiled program on its part. The results are those of the program
on the whole batch to rounding (bit for bit where the parts are cut in the same chunks as
the whole batch: the per-period map's chunk size follows the batch's).

`streams()` is how many: `TRIJAX_STREAMS` where set (1 turns this off), else the CPUs this
process may run on, when JAX's default backend is the CPU and there is one JAX process.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import os
import threading

import jax
import numpy as np

from ._sharding import batch_size, pad_rows

# Rows per stream below which splitting does not pay for the threads' hand-over (batches
# of 1000, 2000 and 4000 gaits in two parts: 0.93x, 1.05x and 1.2x the one program).
MIN_ROWS_PER_STREAM = 1024

_lock = threading.Lock()
_pool: concurrent.futures.ThreadPoolExecutor | None = None
_workers = 0


def streams() -> int:
    """The number of host threads a large batch is split over (module docstring)."""
    value = os.environ.get("TRIJAX_STREAMS", "").strip()
    if value:
        try:
            count = int(value)
        except ValueError:
            raise ValueError(f"TRIJAX_STREAMS must be a positive integer, got {value!r}") from None
        if count < 1:
            raise ValueError(f"TRIJAX_STREAMS must be a positive integer, got {value!r}")
        return count
    if jax.default_backend() != "cpu" or jax.process_count() != 1:
        return 1
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def parts_for(rows: int) -> int:
    """How many streams a batch of `rows` rows is split into (1: not split)."""
    return max(1, min(streams(), rows // MIN_ROWS_PER_STREAM))


def _executor(workers: int) -> concurrent.futures.ThreadPoolExecutor:
    global _pool, _workers
    with _lock:
        if _pool is None or _workers < workers:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="trijax-stream")
            _workers = workers
        return _pool


def split_rows(kernel, tree, *args, parts: int, wait: bool = True):
    """`kernel(tree, *args)` for a `tree` of host arrays with a leading axis of rows,
    computed as `parts` equal parts (the rows padded with copies of the last one) in
    `parts` threads. Every output leaf has the rows as its leading axis; they come back
    concatenated in order, as numpy arrays, the padding dropped. An error raised for any
    part is raised here. With `wait=False` the parts run while the caller goes on, and the
    return value is a function that waits for them and returns the result."""
    switches = _callers_switches()
    if parts == 1:
        out = _run(kernel, tree, args, switches)
        return out if wait else (lambda: out)
    size = batch_size(tree)
    per = -(-size // parts)
    padded = pad_rows(tree, parts * per)
    pieces = [jax.tree_util.tree_map(lambda x, i=i: x[i * per:(i + 1) * per], padded) for i in range(parts)]
    # Waiting, the calling thread runs the first part itself.
    pool = _executor(parts - 1 if wait else parts)
    futures = [pool.submit(_run, kernel, piece, args, switches) for piece in pieces[1 if wait else 0:]]

    def finish():
        try:
            outs = [_run(kernel, pieces[0], args, switches)] if wait else []
        finally:  # every part finished (or failed) before this returns or raises
            concurrent.futures.wait(futures)
        outs += [f.result() for f in futures]
        for leaf in jax.tree_util.tree_leaves(outs[0]):
            if np.shape(leaf)[:1] != (per,):
                raise ValueError(f"an output of shape {np.shape(leaf)} for a part of {per} rows: every output's "
                                 "leading axis must be the rows")
        return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0)[:size], *outs)

    return finish() if wait else finish


def _run(kernel, piece, args, switches):
    with _switched(switches):
        return jax.tree_util.tree_map(np.asarray, kernel(piece, *args))  # waits for this part


# JAX's switches that a caller may set for its own thread alone (`with jax.debug_nans(True):`)
# and that change what a program computes or checks; the parts' threads take them over.
# (Before, only the float64 switch was carried: a `jax.debug_nans` context did not reach a
# part run by another thread.)
_THREAD_SWITCHES = {
    "jax_enable_x64": lambda: jax.enable_x64 if hasattr(jax, "enable_x64") else _experimental_x64(),
    "jax_debug_nans": lambda: jax.debug_nans,
    "jax_debug_infs": lambda: jax.debug_infs,
    "jax_default_matmul_precision": lambda: jax.default_matmul_precision,
    "jax_numpy_rank_promotion": lambda: jax.numpy_rank_promotion,
    "jax_numpy_dtype_promotion": lambda: jax.numpy_dtype_promotion,
}


def _experimental_x64():  # pragma: no cover - JAX before the public `jax.enable_x64`
    from jax.experimental import enable_x64

    return enable_x64


def _callers_switches() -> dict:
    """The calling thread's values of `_THREAD_SWITCHES` (its own where it set them)."""
    return {name: getattr(jax.config, name) for name in _THREAD_SWITCHES if hasattr(jax.config, name)}


def _switched(switches: dict):
    """A context that sets this thread's switches to `switches` where they differ."""
    stack = contextlib.ExitStack()
    for name, value in switches.items():
        if getattr(jax.config, name) != value:
            stack.enter_context(_THREAD_SWITCHES[name]()(value))
    return stack
