"""Project set-up: CI runs exactly the README's test command; the CLI works end to end."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from helpers import cli_exit_code
from trijax._core._period import CHUNK

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def readme_commands():
    text = open(os.path.join(ROOT, "README.md")).read()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```\n(.+?)\n```", quick)


def test_ci_runs_the_readme_test_command():
    main_job, tests = readme_commands()
    assert "pytest" in tests and "pip install" in main_job
    ci = [l.strip() for l in open(os.path.join(ROOT, ".ci", "run")) if l.strip() and not l.startswith("#")]
    assert tests in ci


def test_every_benchmark_loads_and_none_imports_from_tests():
    """Each script of `benchmarks/` imports (a name gone from the library fails here, not on
    the day someone runs the script) and stands on trijax and its own `_common`, not on
    `tests/`."""
    import importlib.util

    bench = os.path.join(ROOT, "benchmarks")
    before = set(sys.modules)
    sys.path.insert(0, bench)
    try:
        for name in sorted(f for f in os.listdir(bench) if f.endswith(".py")):
            path = os.path.join(bench, name)
            text = open(path).read()
            assert not re.search(r"^\s*(from|import)\s+(conftest|helpers)\b|sys\.path.*[\"']tests[\"']", text, re.M), name
            spec = importlib.util.spec_from_file_location(f"benchmark_{name[:-3]}", path)
            spec.loader.exec_module(importlib.util.module_from_spec(spec))
    finally:
        sys.path.remove(bench)
        for mod in set(sys.modules) - before:  # the scripts' own modules (their `_common`) only
            if (getattr(sys.modules[mod], "__file__", None) or "").startswith(bench):
                del sys.modules[mod]


# The command line in this process (as tests/app does: the programs compile once for the
# worker); tests/app/test_cli.py starts the real entry point `python -m trijax` once.
def _cli(args, capsys):
    code = cli_exit_code(["--no-compile-cache", *args])
    return code, capsys.readouterr().err


def test_import_and_the_optimiser_leave_diffrax_unloaded():
    # The integrators' names are imported on first use (trijax/__init__.py): importing trijax,
    # building an optimisation task and recording a run's versions load no diffrax; the first
    # use of `tj.simulate` does, and gives the integrator itself.
    script = (
        "import sys\n"
        "import trijax as tj\n"
        "from trijax._io._runfolder import software_versions\n"
        "space = tj.GaitSpace(tj.Robot(0.1, 'rpy'), harmonics=1, eps_max=0.1)\n"
        "versions = software_versions()\n"
        "assert 'diffrax' not in sys.modules and 'optimistix' not in sys.modules, 'diffrax loaded'\n"
        "assert {'simulate', 'Trajectory', 'brownian_trajectories'} <= set(dir(tj))\n"
        "sim = tj.simulate\n"
        "assert 'diffrax' in sys.modules\n"
        "from trijax._core._integrate import simulate\n"
        "assert sim is simulate\n"
        "import diffrax\n"
        "assert versions['diffrax'] == diffrax.__version__\n"
        "names = {}\n"
        "exec('from trijax import *', names)\n"
        "assert names['simulate'] is simulate and names['brownian_trajectories'] is tj.brownian_trajectories\n"
        "assert names['net_motion'] is tj.net_motion\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_cli_simulate_end_to_end(tmp_path, capsys):
    out = tmp_path / "sim"
    code, err = _cli(["simulate", "--gait", "isosceles", "--periods", "2", "--model", "oseen-linear", "--delta", "0.05",
                      "--out", str(out)], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "oseen-linear" and abs(summary["delta"] - 0.05) < 1e-12
    assert summary["net_motion"][0] > 0 and abs(summary["omega"]) < 1e-15  # isosceles: straight
    assert (out / "trajectory.png").stat().st_size > 1000


def test_cli_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "eps").mkdir()
    for args in (["simulate", "--radius", "-1"], ["simulate", "--gait", "nope"],
                 ["simulate", "--eps", "0.9", "--out", str(tmp_path / "eps")],  # an existing folder
                 ["simulate", "--periods", "x"]):
        code, err = _cli(args, capsys)
        assert code == 2, args
        assert len(err.strip().splitlines()) == 1, err
        assert "error" in err and "Traceback" not in err


# The suite compiles with XLA's classic CPU emitters and LLVM at level 0 (tests/conftest.py);
# users run XLA's defaults. The same gaits, spin modes and gradients in a process with the
# defaults. CHUNK gaits: eager calls of fewer rows are compiled quickly, with the suite's
# options (trijax/_compile.py), and this batch runs the optimised program.
_DEFAULT_EMITTERS = """
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp, numpy as np
import trijax as tj
rng = np.random.default_rng(5)
mean = jnp.asarray(1 + 0.05 * rng.standard_normal((ROWS, 3)))
cos, sin = (jnp.asarray(0.04 * rng.standard_normal((ROWS, 3, 2))) for _ in range(2))
out = {}
for spin in ("free", "body"):
    robot = tj.Robot(0.1, "rpy", spin=spin)
    out[spin] = np.asarray(tj.net_motion(tj.Gait(mean, cos, sin), robot, validate=False)).tolist()
robot = tj.Robot(0.1, "rpy")
loss = lambda c: jnp.sum(tj.net_motion(tj.Gait(mean, c, sin), robot, validate=False) ** 2)
out["grad"] = np.asarray(jax.jit(jax.grad(loss))(cos)).tolist()
# The theory strokes the navigation library starts from (its seven twist directions): the
# rotor's has a degenerate phase, once broken by rounding, hence by the emitters.
model = tj.StrokeModel(tj.Family(tj.Robot.from_delta(0.1, "rpy"), eps=0.15))
twists = 10.0 * jnp.array([[1, 0, 0], [1, 0, 20], [1, 0, -20], [0, 0, 1], [0, 0, -1], [0, 1, 0], [1, 1, 1.0]])
c, s, _ = model.stroke(twists, jnp.full((7, 1), 0.7))
out["stroke"] = np.concatenate([np.asarray(c), np.asarray(s)]).tolist()
print(json.dumps(out))
""".replace("ROWS", str(CHUNK))


def test_default_xla_emitters_compute_the_same_numbers():
    flags = os.environ.get("XLA_FLAGS", "")
    if "--xla_cpu_use_fusion_emitters=false" not in flags:  # the caller chose the emitters
        pytest.skip("this process does not run the classic emitters (XLA_FLAGS given by the caller)")
    # The other process runs XLA's defaults: the suite's two flags (tests/conftest.py) removed.
    suite = ("--xla_cpu_use_fusion_emitters", "--xla_backend_optimization_level")
    env = dict(os.environ, XLA_FLAGS=" ".join(f for f in flags.split() if not f.startswith(suite)))
    # It shares the suite's compilation cache: the flags are part of every entry's key, so it
    # reads only programs compiled with XLA's defaults (by an earlier run), never the suite's.
    proc = subprocess.Popen([sys.executable, "-c", _DEFAULT_EMITTERS], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    ns = {}  # the same script here, while the other process compiles
    exec(_DEFAULT_EMITTERS.replace("print(json.dumps(out))", ""), ns)
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    theirs = json.loads(stdout.strip().splitlines()[-1])
    assert set(theirs) == {"free", "body", "grad", "stroke"}
    for key, ours in ns["out"].items():
        np.testing.assert_allclose(ours, theirs[key], rtol=1e-12 if key in ("free", "body") else 1e-10,
                                   atol=1e-16 if key != "stroke" else 1e-14)


@pytest.mark.optimised
def test_the_optimised_mark_compiles_at_level_2():
    # The mark (tests/compile_level.py) reaches the compiler's options, only in a marked test,
    # and a program compiled under it computes the same numbers up to rounding.
    import jax
    import jax.numpy as jnp
    from jax._src import compiler

    import compile_level

    assert compile_level.INSTALLED, "jax._src.compiler.get_compile_options changed: the mark does nothing"
    levels = lambda: [v for k, v in compiler.get_compile_options(1, 1).env_option_overrides  # noqa: E731
                      if k == "xla_backend_optimization_level"]
    assert [int(v) for v in levels()] == [2]
    f = lambda x: jnp.sum(jnp.sin(x) * jnp.exp(-x))  # noqa: E731
    x = jnp.linspace(0.0, 3.0, 1001)
    marked = jax.jit(f).lower(x).compile()
    compile_level.OPTIMISED["on"] = False
    try:
        assert levels() == []
        plain = jax.jit(f).lower(x).compile()
    finally:
        compile_level.OPTIMISED["on"] = True
    np.testing.assert_allclose(float(marked(x)), float(plain(x)), rtol=1e-14)


def test_cache_entries_are_written_whole(tmp_path, monkeypatch):
    # tests/xla_cache.py: JAX's cache writes each entry to a temporary file and renames it,
    # so the other worker never reads half an entry; nothing else is left in the folder.
    from jax._src import lru_cache
    from jax._src.compilation_cache import compress_executable

    import xla_cache

    assert xla_cache.write_entries_whole() and lru_cache.LRUCache.put._trijax_whole
    cache = lru_cache.LRUCache(str(tmp_path), max_size=-1)
    data = compress_executable(np.random.default_rng(1).bytes(50000))
    cache.put("k", data)
    cache.put("k", b"other")  # an existing entry is kept, as by JAX's own put
    assert cache.get("k") == data
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k-cache"]
    # A writer stopped before its rename (killed) leaves no entry to misread, only its
    # temporary file, which the next session's clean-up removes.
    def killed(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        cache.put("j", data)
    monkeypatch.undo()
    assert cache.get("j") is None
    assert xla_cache.drop_unreadable(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k-cache"]


def test_unreadable_cache_entries_are_dropped(tmp_path):
    # The lasting compilation cache (tests/xla_cache.py): an entry truncated by a killed
    # writer is deleted before a session; whole entries stay.
    from jax._src.compilation_cache import compress_executable

    import xla_cache

    data = compress_executable(np.random.default_rng(0).bytes(20000))
    (tmp_path / "whole-cache").write_bytes(data)
    (tmp_path / "cut-cache").write_bytes(data[: len(data) // 2])
    (tmp_path / "empty-cache").write_bytes(b"")
    assert xla_cache.drop_unreadable(tmp_path) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["whole-cache"]
    assert xla_cache.folder_bytes(tmp_path) == len(data)
