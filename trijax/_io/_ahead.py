"""Work done ahead: compiling, on a background thread, the programs a job will need next.

A job such as `trijax optimize` knows the shapes of its later programs (the optimiser's
step, the certification of the result, the figures' few array programs) long before it
runs them. XLA compiles in C++ without holding Python's lock, so a program compiled on
another thread while the job draws its starts, or while it runs its optimisation steps,
costs the job no wall time on a machine with a core to spare; and `jax.jit` keeps what was
compiled, so the later call with the same shapes runs at once.

Ahead-of-time work is only an optimisation: a task that fails (an unforeseen shape, a bug
in a warm-up) is dropped silently, and the real call then compiles, or raises, as it would
have. Tasks run one after another in the order they were given (one worker thread), so the
program needed first is compiled first. `wait(ticket)` before the real call keeps the job
from compiling the same program a second time in parallel.
"""

from __future__ import annotations

import concurrent.futures
import threading

_LOCK = threading.Lock()
_POOL: concurrent.futures.ThreadPoolExecutor | None = None


def _pool() -> concurrent.futures.ThreadPoolExecutor:
    global _POOL
    with _LOCK:
        if _POOL is None:
            _POOL = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="trijax-ahead")
        return _POOL


def submit(fn, *args, **kwargs) -> concurrent.futures.Future:
    """Run `fn(*args, **kwargs)` on the background thread; its result (or `None`, if it
    raised) is the ticket's."""

    def guarded():
        try:
            return fn(*args, **kwargs)
        except Exception:  # noqa: BLE001 -- ahead-of-time work must never break the job
            return None

    return _pool().submit(guarded)


def wait(ticket: concurrent.futures.Future | None):
    """The ticket's result, once its task has run (`None` for no ticket or a failed task)."""
    return None if ticket is None else ticket.result()


def settle(ticket: concurrent.futures.Future | None) -> None:
    """Drop the ticket's task if it has not started, else wait for it: nothing of a job's
    ahead-of-time work outlives the job."""
    if ticket is not None and not ticket.cancel():
        ticket.result()


def shutdown() -> None:
    """Wait until the background thread has finished its tasks, then stop it (before a
    process exits without the interpreter's teardown, which would otherwise join it)."""
    global _POOL
    with _LOCK:
        pool, _POOL = _POOL, None
    if pool is not None:
        pool.shutdown(wait=True)
