"""Test set-up: float64 before anything else, one compilation cache for the session, shared
fixtures."""

import os
import shutil
import tempfile

# Compilation is most of the suite's time, so every program of the suite (and of the
# subprocesses it starts, through the environment) is compiled cheaply:
# - XLA's classic CPU loop emitters, not its newer fusion emitters: the same optimised HLO,
#   emitted differently. The large elementwise fusions of the constrained-spin solves and
#   of gradients through diffrax compile several times faster (the spin connection
#   30 s -> 9 s).
# - LLVM at optimisation level 0 (XLA's HLO passes still run): compilation a third to a half
#   shorter, the programs up to 2.5x slower, the whole suite about a sixth shorter.
#   Programs of different shapes (a batch against its rows, two chunkings of one sweep) then
#   round differently in the last bits, so tests that compare two such programs allow
#   rounding, not bit equality.
# Users keep XLA's defaults, which run faster; tests/test_project.py checks that a process
# with the defaults computes the same numbers. Set before JAX starts its backend; a value
# the caller gives for either flag is kept.
SUITE_XLA_FLAGS = {"--xla_cpu_use_fusion_emitters": "false", "--xla_backend_optimization_level": "0"}
for _flag, _value in SUITE_XLA_FLAGS.items():
    if _flag not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" {_flag}={_value}").strip()

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np
import pytest

# JAX's persistent compilation cache: a program compiled once is not compiled again, also
# when traced anew from another function (a fresh `jax.jit(lambda ...)`) or in a subprocess
# this session starts (the CLI, the sharded run), which inherit the settings through the
# environment. The pytest-xdist workers are such subprocesses: started after this module
# ran in the controller, they share its folder, so a program one worker compiled is read,
# not compiled, by the others. Every program is kept, however small or quick to compile.
#
# The folder outlives the session (tests/xla_cache.py), so a later run on the same machine
# reads what an earlier one compiled (README, "Tests"). `TRIJAX_TEST_CACHE=off`: a folder of
# this session only, removed at its end (a cold run, as on CI's fresh machine). A folder the
# caller names in `JAX_COMPILATION_CACHE_DIR` is used as it is.
import xla_cache  # noqa: E402  (after the XLA flags and x64 above)

# The controller decides; its choice reaches the workers through JAX_COMPILATION_CACHE_DIR.
CACHE_DIR = os.environ.get("JAX_COMPILATION_CACHE_DIR")
_OWN_CACHE = False  # a folder of this session, removed at its end
if not CACHE_DIR:
    CACHE_DIR = None if os.environ.get("TRIJAX_TEST_CACHE", "on") == "off" else xla_cache.kept_folder()
    _OWN_CACHE = CACHE_DIR is None
    CACHE_DIR = CACHE_DIR or tempfile.mkdtemp(prefix="trijax-tests-xla-")
os.environ.update(
    JAX_COMPILATION_CACHE_DIR=CACHE_DIR,
    JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
    JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="-1",
)
jax.config.update("jax_compilation_cache_dir", CACHE_DIR)
xla_cache.write_entries_whole()  # the workers read each other's entries as they are written
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)


def pytest_unconfigure(config):
    if _OWN_CACHE:
        shutil.rmtree(CACHE_DIR, ignore_errors=True)


# Tests marked `optimised` compile their programs with LLVM at level 2 (tests/compile_level.py).
import compile_level  # noqa: E402  (after the XLA flags above)


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "optimised: compile this test's programs with LLVM at level 2 (it runs more than it compiles)")


_RUN_HOOKS = []  # (before(item), after(item)) around each test, its fixtures' set-up included
_AFTER_MARKED = {"on": False}  # the previous test of this process was marked `optimised`


def _drop_compiled_programs():
    """Drop JAX's compiled programs held in memory, and keep its traces and lowered
    modules: what follows then reads each program from the persistent cache, compiled at
    its own level (the compiler's options are in that key), without tracing it again
    (`jax.clear_caches()`, which also drops the traces, cost the suite about 14 s of
    tracing and lowering). Where these private names are missing (another jax), all of
    JAX's caches are cleared."""
    try:
        from jax._src import pjit
        from jax._src.interpreters import pxla
        from jax._src.lib import _jax

        pxla.clear_in_memory_compilation_cache()  # executables, by lowered module
        pjit._pjit_lower.cache_clear()  # lowerings that hold their compiled executable
        pjit._cpp_pjit_cache_fun_only.clear()  # the C++ dispatch paths' executables
        pjit._cpp_pjit_cache_explicit_attributes.clear()
        _jax.PjitFunctionCache.clear_all()
    except (ImportError, AttributeError):
        jax.clear_caches()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    marked = item.get_closest_marker("optimised") is not None
    if _AFTER_MARKED["on"] and not marked:
        # JAX's in-memory caches key a program on its function and arguments, not on the
        # compiler options: a program a marked test compiled at level 2 would otherwise run,
        # as it is, in every later test of this worker that calls it. Its last bits of
        # rounding then depend on which files the worker ran before (a resumed optimisation
        # run, compared bit for bit with one in a subprocess, differed by 2e-15).
        _drop_compiled_programs()
    _AFTER_MARKED["on"] = marked
    compile_level.OPTIMISED["on"] = marked
    for before, _ in _RUN_HOOKS:
        before(item)
    yield
    for _, after in _RUN_HOOKS:
        after(item)
    compile_level.OPTIMISED["on"] = False


@pytest.fixture
def rng():
    return np.random.default_rng(20121002)


# The files that take longest go first, so that with one file per xdist worker no worker is
# left with a long file at the end while the others idle. (Order only: every test runs.)
_LONG_FIRST = (
    "test_experiments.py", "core/test_integrate.py", "core/test_period.py", "app/test_cli.py",
    "optim/test_compiles.py", "optim/test_optimize.py", "test_project.py", "core/test_sharding.py",
    "app/test_cli_navigate.py", "nav/test_feedback.py", "nav/test_plan.py",
)


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        path = item.nodeid.split("::")[0]
        for i, name in enumerate(_LONG_FIRST):
            if path.endswith(name):
                return i
        return len(_LONG_FIRST)

    # Within a file, tests marked `optimised` go last, so that the caches are cleared once
    # after them (`pytest_runtest_protocol`), not between the file's other tests.
    first = {}  # each file's place in the collection: files stay whole
    for i, item in enumerate(items):
        first.setdefault(item.nodeid.split("::")[0], i)
    items[:] = sorted(items, key=lambda item: (rank(item), first[item.nodeid.split("::")[0]],
                                               item.get_closest_marker("optimised") is not None))


# TRIJAX_TEST_PROFILE=FOLDER: each worker writes, per test, the seconds JAX spent tracing,
# lowering and compiling (its `jax.monitoring` duration events) to FOLDER/<worker>.json;
# benchmarks/suite_profile.py sums them per file. Off by default.
_PROFILE_DIR = os.environ.get("TRIJAX_TEST_PROFILE")
if _PROFILE_DIR:
    import collections
    import json
    import time

    _profile = {}
    _current = ["(collection)", 0.0]  # the test running, and when it started
    _programs = []  # (test, event, program, seconds) of every trace, lowering and compilation

    def _profile_listener(event, duration, **kwargs):
        _profile.setdefault(_current[0], collections.Counter())[event] += duration
        if event.startswith("/jax/core/compile/"):
            _programs.append((_current[0], event.rsplit("/", 1)[-1], kwargs.get("fun_name", "?"), duration))

    jax.monitoring.register_event_duration_secs_listener(_profile_listener)

    def _before(item):
        _current[:] = [item.nodeid, time.perf_counter()]

    def _after(item):
        _profile.setdefault(item.nodeid, collections.Counter())["wall"] += time.perf_counter() - _current[1]

    _RUN_HOOKS.append((_before, _after))

    def pytest_sessionfinish(session, exitstatus):
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        os.makedirs(_PROFILE_DIR, exist_ok=True)
        with open(os.path.join(_PROFILE_DIR, f"{worker}.json"), "w") as f:
            json.dump(_profile, f)
        with open(os.path.join(_PROFILE_DIR, f"{worker}.programs.json"), "w") as f:
            json.dump(_programs, f)
