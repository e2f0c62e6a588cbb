"""Work done ahead on the background thread (`trijax._io._ahead`): never breaks the job, runs
in order, and never outlives it."""

import threading
import time

import jax
import jax.numpy as jnp
from helpers import jax_events
from trijax._io import _ahead


def test_a_failing_task_is_dropped_and_tasks_run_in_order():
    order = []
    gate = threading.Event()
    first = _ahead.submit(lambda: (gate.wait(5), order.append("first"))[1])
    failing = _ahead.submit(lambda: 1 / 0)
    last = _ahead.submit(lambda: order.append("last") or "done")
    gate.set()
    assert _ahead.wait(failing) is None  # the error is swallowed, not raised in the job
    assert _ahead.wait(last) == "done" and _ahead.wait(first) is None
    assert order == ["first", "last"]
    assert _ahead.wait(None) is None


def test_settle_drops_a_task_not_started_and_waits_for_a_running_one():
    started, gate, ran = threading.Event(), threading.Event(), []
    running = _ahead.submit(lambda: (started.set(), gate.wait(5), time.sleep(0.05), ran.append("running")))
    queued = _ahead.submit(lambda: ran.append("queued"))
    assert started.wait(5)
    _ahead.settle(queued)  # not started (the worker is busy): dropped
    gate.set()
    _ahead.settle(running)  # started: waited for
    assert ran == ["running"] and queued.cancelled()


def test_shutdown_waits_for_the_running_and_queued_tasks_and_the_pool_comes_back():
    # The console script calls `shutdown` before `os._exit` (trijax/_app/_cli.py, `run`):
    # a compilation still running then would be cut off in the middle of its cache write.
    started, gate, ran = threading.Event(), threading.Event(), []
    _ahead.submit(lambda: (started.set(), gate.wait(5), time.sleep(0.05), ran.append("running")))
    _ahead.submit(lambda: ran.append("queued"))
    assert started.wait(5)
    threading.Timer(0.05, gate.set).start()
    _ahead.shutdown()
    assert ran == ["running", "queued"]
    assert _ahead.wait(_ahead.submit(lambda: "again")) == "again"  # a later job gets a new thread


def test_a_program_compiled_ahead_is_the_one_the_call_runs():
    f = jax.jit(lambda x: jnp.sin(x) * 2.0 + x)
    x = jnp.linspace(0.0, 1.0, 5)
    with jax_events() as events:
        _ahead.wait(_ahead.submit(lambda: f.lower(jax.ShapeDtypeStruct(x.shape, x.dtype)).compile()))
        ahead = sum(event == "/jax/core/compile/backend_compile_duration" for event, _ in events)
        y = f(x)
    compiled = [name for event, name in events if event == "/jax/core/compile/backend_compile_duration"]
    assert ahead <= 1 and len(compiled) == ahead  # found compiled: no second program
    assert jnp.allclose(y, jnp.sin(x) * 2.0 + x)
