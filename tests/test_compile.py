"""`trijax._compile`: `cpu_jit`, the same function at the top level and under every
transformation (JAX refuses compiler options on a nested jit); `user_cache_dir`, the folder
of the lasting compilation caches (the command line's and the test suite's); `stored_jit`,
programs kept across processes: loaded, not traced; the same results; never a stale or
unknowable program."""

import json
import os
import pickle
import subprocess
import sys
from unittest import mock

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trijax as tj
from helpers import jax_events
from trijax import _compile
from trijax._compile import (CLASSIC_CPU_EMITTERS, QUICK_CPU_COMPILE, RUN_ONCE_CPU, StoredJit, compile_cache_dir,
                             cpu_jit, keep_programs, stored_jit, user_cache_dir)


@pytest.mark.parametrize("options", [CLASSIC_CPU_EMITTERS, QUICK_CPU_COMPILE, RUN_ONCE_CPU],
                         ids=["classic", "quick", "once"])
def test_cpu_jit_at_top_level_and_nested(options):
    def f(x, k):
        return jnp.sin(x) * k + x**3

    g = cpu_jit(f, options)
    x = jnp.linspace(0.1, 1.0, 7)
    np.testing.assert_allclose(g(x, 2.0), f(x, 2.0), rtol=1e-15)
    np.testing.assert_allclose(jax.jit(lambda y: g(y, 2.0))(x), f(x, 2.0), rtol=1e-15)
    np.testing.assert_allclose(jax.vmap(lambda y: g(y, 2.0))(x), f(x, 2.0), rtol=1e-15)
    dg = jax.grad(lambda y: jnp.sum(g(y, 2.0)))(x)
    np.testing.assert_allclose(dg, 2.0 * jnp.cos(x) + 3 * x**2, rtol=1e-14)
    closure = jax.jit(lambda: g(x, 3.0))  # traced with concrete arguments: still nested
    np.testing.assert_allclose(closure(), f(x, 3.0), rtol=1e-15)


def test_options_set_in_xla_flags_are_the_callers(monkeypatch):
    # The suite sets both of QUICK_CPU_COMPILE's options for every program (tests/conftest.py):
    # a program's own options then leave them as they are.
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false --xla_backend_optimization_level=0")
    assert _compile._unless_flagged(QUICK_CPU_COMPILE) is None
    monkeypatch.setenv("XLA_FLAGS", "--xla_backend_optimization_level=3 --xla_dump_to=/tmp/x")
    assert _compile._unless_flagged(RUN_ONCE_CPU) == CLASSIC_CPU_EMITTERS
    monkeypatch.setenv("XLA_FLAGS", "--xla_backend_optimization_level_extra=1")  # another flag's name
    assert _compile._unless_flagged(QUICK_CPU_COMPILE) == QUICK_CPU_COMPILE
    monkeypatch.delenv("XLA_FLAGS")
    assert _compile._unless_flagged(QUICK_CPU_COMPILE) == QUICK_CPU_COMPILE and _compile._unless_flagged(None) is None


def test_cache_folders(monkeypatch, tmp_path):
    monkeypatch.delenv("TRIJAX_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert user_cache_dir("tests-xla") == str(tmp_path / "xdg" / "trijax" / "tests-xla")
    assert compile_cache_dir() == str(tmp_path / "xdg" / "trijax" / "xla")
    monkeypatch.setenv("XDG_CACHE_HOME", "")  # set but empty: the XDG default, ~/.cache
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert compile_cache_dir() == os.path.join(str(tmp_path / "home"), ".cache", "trijax", "xla")
    monkeypatch.setenv("TRIJAX_CACHE_DIR", str(tmp_path / "mine"))  # the command line's own choice
    assert compile_cache_dir() == str(tmp_path / "mine")
    assert not (tmp_path / "xdg").exists() and not (tmp_path / "home").exists()  # nothing created


_CACHED_RUN = """
import json, os, sys
import jax, jax.numpy as jnp
import trijax as tj
from trijax import _compile
events = []
jax.monitoring.register_event_duration_secs_listener(
    lambda event, duration, **kw: events.append((event, kw.get("fun_name"))))
jax.monitoring.register_event_listener(lambda event, **kw: events.append((event, None)))
folder = tj.enable_compile_cache()
again = tj.enable_compile_cache()  # JAX's cache folder is set now: nothing changes
gait = tj.Gait(jnp.ones(3), 0.05 * jnp.eye(3)[:, :2], jnp.zeros((3, 2)))
net = tj.net_motion(gait, tj.Robot(0.1, "rpy"), validate=False, refine=False)
print(json.dumps(dict(folder=folder, again=again, programs=_compile._KEEP["folder"],
                      jax_folder=jax.config.jax_compilation_cache_dir, net=[float(x) for x in net],
                      traced=[n for e, n in events if e.endswith("jaxpr_trace_duration")],
                      requests=len([e for e, _ in events if e.endswith("compile_requests_use_cache")]),
                      hits=len([e for e, _ in events if e.endswith("/cache_hits")]))))
"""


def test_enable_compile_cache_keeps_programs_for_the_next_process(tmp_path):
    # `tj.enable_compile_cache()` in a process with no cache folder set: the folder of
    # `compile_cache_dir()`, created; a second process with it reads every program from the
    # cache, compiles none, traces no kept program (the per-period kernel), and gets the
    # same numbers.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT_CACHE"))}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), TRIJAX_CACHE_DIR="")

    def run():
        out = subprocess.run([sys.executable, "-c", _CACHED_RUN], env=env, capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr[-3000:]
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, second = run(), run()
    folder = str(tmp_path / "xdg" / "trijax" / "xla")
    assert first["folder"] == first["jax_folder"] == folder and first["again"] is None
    assert first["programs"] == os.path.join(folder, "programs") and os.listdir(first["programs"])
    assert "_evaluate_summary" in first["traced"] and first["requests"] > 0 and first["hits"] == 0
    assert "_evaluate_summary" not in second["traced"] and second["hits"] == second["requests"] == first["requests"]
    assert second["net"] == first["net"]


def test_enable_compile_cache_leaves_a_configured_cache_alone():
    # The suite's own cache folder is set (tests/conftest.py): nothing changes.
    before = (jax.config.jax_compilation_cache_dir, _compile._KEEP["folder"])
    assert before[0] and tj.enable_compile_cache() is None
    assert (jax.config.jax_compilation_cache_dir, _compile._KEEP["folder"]) == before
    with pytest.raises(ValueError, match="folder must be a path"):
        tj.enable_compile_cache(3)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs a folder nobody can write to, even as root")
def test_enable_compile_cache_refuses_a_folder_it_cannot_write_to(tmp_path, monkeypatch):
    # Before 2026-12-25 a folder that existed but could not be written to was taken, and
    # JAX then warned at every program it could not keep (an error under `-W error`).
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    suites = jax.config.jax_compilation_cache_dir
    before = _compile._KEEP["folder"]
    (tmp_path / "file").write_text("")
    jax.config.update("jax_compilation_cache_dir", None)
    try:  # nothing compiles in between
        taken = [tj.enable_compile_cache(folder) for folder in ("/proc", tmp_path / "file", tmp_path / "file" / "sub")]
        now = jax.config.jax_compilation_cache_dir
    finally:
        jax.config.update("jax_compilation_cache_dir", suites)
    assert taken == [None, None, None] and now is None and _compile._KEEP["folder"] == before


# ----------------------------------------------------------------------------------------
# Programs kept across processes (`stored_jit`, `keep_programs`). A new `StoredJit` of the
# same function is what a new process sees: nothing in memory, only the folder.
# ----------------------------------------------------------------------------------------


def _scaled(x, robot, power=2):
    return robot.radius * x**power + jnp.sin(x)


def _apply(x, fn):
    return fn(x) * 2.0


class _Mine(eqx.Module):  # a type whose code the store's key cannot see
    radius: jax.Array


def _traced(events, name):
    return [n for event, n in events if event == "/jax/core/compile/jaxpr_trace_duration" and n == name]


def _compiled(events):
    return [n for event, n in events if event == "/jax/core/compile/backend_compile_duration"]


@pytest.fixture
def store(tmp_path):
    folder = tmp_path / "programs"
    keep_programs(folder)
    yield folder
    keep_programs(None)


def _files(folder):
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def test_a_stored_program_is_loaded_not_traced(store):
    robot = tj.Robot(0.1, "rpy")
    x = jnp.linspace(0.1, 1.0, 5)
    with jax_events() as first:
        y = StoredJit(_scaled, static_argnames=("power",))(x, robot, power=3)
    np.testing.assert_allclose(y, 0.1 * x**3 + jnp.sin(x), rtol=1e-15)
    assert _traced(first, "_scaled") and len(_files(store)) == 1
    with jax_events() as again:
        f = StoredJit(_scaled, static_argnames=("power",))
        y2 = f(x, robot, power=3)
    assert not _traced(again, "_scaled")  # loaded from the folder, not traced
    np.testing.assert_array_equal(y2, y)
    # Other numbers (leaves), the same structure: the same program, nothing traced.
    x1, robot2 = x + 1.0, tj.Robot(0.2, "rpy")
    with jax_events() as numbers:
        y3 = f(x1, robot2, power=3)
    assert not _traced(numbers, "_scaled") and not _compiled(numbers)
    np.testing.assert_allclose(y3, 0.2 * x1**3 + jnp.sin(x1), rtol=1e-15)
    # Another static argument, another model class, another shape: other programs.
    f(x, robot, power=2)
    f(x, tj.Robot(0.1, "stokes"), power=3)
    f(x[:3], robot, power=3)
    assert len(_files(store)) == 4
    # Another environment (trijax's source, a library's version, JAX's configuration):
    # another file, never the old program.
    with mock.patch.object(_compile, "_environment", return_value="another trijax"):
        StoredJit(_scaled, static_argnames=("power",))(x, robot, power=3)
    assert len(_files(store)) == 5


def test_a_damaged_stored_program_is_replaced(store):
    x = jnp.linspace(0.1, 1.0, 4)
    robot = tj.Robot(0.1, "rpy")
    expected = StoredJit(_scaled)(x, robot)
    (path,) = store.iterdir()
    for damage in (b"", path.read_bytes()[: path.stat().st_size // 2], b"not a program"):
        path.write_bytes(damage)
        np.testing.assert_array_equal(StoredJit(_scaled)(x, robot), expected)
        with jax_events() as events:  # rewritten whole: the next process loads it
            np.testing.assert_array_equal(StoredJit(_scaled)(x, robot), expected)
        assert not _traced(events, "_scaled")


def test_what_cannot_be_known_by_its_name_is_never_stored(store):
    x = jnp.linspace(0.1, 1.0, 4)
    robot = tj.Robot(0.1, "rpy")

    def make(k):
        def closure(x):
            return x * k

        return closure

    np.testing.assert_allclose(StoredJit(make(3.0))(x), 3.0 * x, rtol=1e-15)
    np.testing.assert_allclose(stored_jit(lambda x: x + 1.0)(x), x + 1.0, rtol=1e-15)
    mine = _Mine(jnp.asarray(0.5))
    np.testing.assert_allclose(StoredJit(_scaled)(x, mine), 0.5 * x**2 + jnp.sin(x), rtol=1e-15)
    np.testing.assert_allclose(StoredJit(_apply, static_argnames=("fn",))(x, lambda v: v**2), 2 * x**2, rtol=1e-15)
    nested = jax.jit(lambda v: StoredJit(_scaled)(v, robot))  # under a transformation: inlined
    np.testing.assert_allclose(nested(x), 0.1 * x**2 + jnp.sin(x), rtol=1e-15)
    np.testing.assert_allclose(jax.grad(lambda v: StoredJit(_scaled)(v, robot).sum())(x),
                               0.2 * x + jnp.cos(x), rtol=1e-15)
    assert _files(store) == []
    # A static module-level function of a trusted library is known by its name.
    np.testing.assert_allclose(StoredJit(_apply, static_argnames=("fn",))(x, jnp.tanh), 2 * jnp.tanh(x), rtol=1e-15)
    assert len(_files(store)) == 1
    keep_programs(None)  # and nothing is kept unless asked
    StoredJit(_scaled)(x, robot)
    assert len(_files(store)) == 1


def _with_callback(x):
    return jax.pure_callback(lambda v: np.cos(v), jax.ShapeDtypeStruct(x.shape, x.dtype), x) + x


def _refusing(x):
    if x.shape[0] != 3:
        raise ValueError("three sides, please")
    return x * 2.0


def test_what_cannot_be_exported_runs_plain_and_is_not_tried_again(store):
    x = jnp.linspace(0.1, 1.0, 4)
    with jax_events() as first:
        np.testing.assert_allclose(StoredJit(_with_callback)(x), np.cos(x) + x, rtol=1e-15)
    assert len(_files(store)) == 1  # a note: this program is not exportable
    with jax_events() as again:
        np.testing.assert_allclose(StoredJit(_with_callback)(x), np.cos(x) + x, rtol=1e-15)
    assert len(_traced(again, "_with_callback")) < len(_traced(first, "_with_callback"))
    # An error of the function itself is raised as by `jax.jit`, and nothing is noted.
    with pytest.raises(ValueError, match="three sides"):
        StoredJit(_refusing)(x)
    assert len(_files(store)) == 1
    np.testing.assert_allclose(StoredJit(_refusing)(x[:3]), 2 * x[:3], rtol=1e-15)
    assert len(_files(store)) == 2


def test_a_stored_program_compiled_ahead_is_the_one_committed_arrays_run(store):
    f = StoredJit(_scaled)
    robot = tj.Robot(0.1, "rpy")
    x = jax.device_put(jnp.linspace(0.1, 1.0, 6), jax.devices()[0])  # committed to the device
    f.lower(jax.ShapeDtypeStruct(x.shape, x.dtype), robot).compile()
    with jax_events() as events:
        y = f(x, robot)
    assert not _compiled(events)
    np.testing.assert_allclose(y, 0.1 * x**2 + jnp.sin(x), rtol=1e-15)


def test_stored_outputs_and_warm_ups_are_placed_alike(store):
    # JAX compiles committed and uncommitted arguments apart: work done ahead places its
    # arrays as a stored program's outputs are, so it compiles what later calls run.
    y = StoredJit(_scaled)(jnp.linspace(0.1, 1.0, 4), tj.Robot(0.1, "rpy"))
    assert y.committed
    assert _compile.placed_like_outputs({"a": jnp.zeros(3)})["a"].committed
    keep_programs(None)
    assert not _compile.placed_like_outputs({"a": jnp.zeros(3)})["a"].committed
    assert not StoredJit(_scaled)(jnp.linspace(0.1, 1.0, 4), tj.Robot(0.1, "rpy")).committed  # the plain jit


def test_stored_theory_programs_reproduce_the_plain_ones(store):
    """The closed-form optimum (`_connection`, compiled with the classic emitters, and
    `_optimal_stroke`, with a static objective): stored, loaded again, plain."""
    from trijax._theory._small_amplitude import _connection
    from trijax._theory._strokes import _optimal_stroke

    robot = tj.Robot(0.12, "rpy")
    mean = jnp.array([1.0, 0.9, 1.1])
    keep_programs(None)
    plain = tj.optimal_stroke(mean, robot, "speed-zero-rotation", amplitude=0.05)
    keep_programs(store)
    stored = tj.optimal_stroke(mean, robot, "speed-zero-rotation", amplitude=0.05)
    # Where equinox's trees do not survive pickling (equinox 0.13.0), nothing is kept.
    kept = {"_connection", "_optimal_stroke"} if _equinox_trees_survive_pickle() else set()
    assert {name.split("-")[0] for name in _files(store)} == kept
    for fn in (_connection, _optimal_stroke):
        fn._programs.clear()  # a new process
    with jax_events() as events:
        again = tj.optimal_stroke(mean, robot, "speed-zero-rotation", amplitude=0.05)
    if kept:
        assert not _traced(events, "_connection") and not _traced(events, "_optimal_stroke")
    for a, b in ((stored, plain), (again, stored)):
        for field in ("value", "twist", "mean_power"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(a.gait.cos, b.gait.cos, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(a.gait.sin, b.gait.sin, rtol=1e-13, atol=1e-16)
    assert float(plain.value) > 0


def _equinox_trees_survive_pickle():
    leaves, treedef = jax.tree_util.tree_flatten(tj.Gait(jnp.ones(3), jnp.zeros((3, 1))))
    return _compile._survives_pickle(treedef, leaves)


def test_equinox_trees_are_kept_only_where_they_survive_pickle(store):
    # The stored output trees hold equinox's per-node data (a sentinel for fields without a
    # value); loaded again they must rebuild the same modules, or not be kept. An equinox
    # with the module-level sentinel that trijax pickles as itself: kept.
    for tree in (tj.Robot(0.1, "rpy"), tj.Gait(jnp.ones(3), jnp.zeros((3, 1)))):
        leaves, treedef = jax.tree_util.tree_flatten(tree)
        rebuilt = jax.tree_util.tree_unflatten(pickle.loads(pickle.dumps(treedef)), leaves)
        same = jax.tree_util.tree_structure(rebuilt) == treedef and bool(rebuilt == tree)
        assert _compile._survives_pickle(treedef, leaves) == same
    try:
        from equinox._module._flatten import MISSING  # noqa: F401
    except ImportError:
        return
    assert _equinox_trees_survive_pickle()


def test_least_recently_used_programs_are_pruned(tmp_path):
    for i in range(6):
        p = tmp_path / f"f-{i}.jaxprog"
        p.write_bytes(b"x")
        os.utime(p, (1000.0 + i, 1000.0 + i))
    (tmp_path / "other.txt").write_text("kept")
    _compile._prune(str(tmp_path), most=6, keep=3)
    assert len(list(tmp_path.iterdir())) == 7  # not above `most`: nothing
    _compile._prune(str(tmp_path), most=5, keep=3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f-3.jaxprog", "f-4.jaxprog", "f-5.jaxprog", "other.txt"]
