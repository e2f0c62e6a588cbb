"""The door checks of `trijax/_checks.py`: each rule refuses what it must, accepts what it
must, and skips traced values (checked where they become concrete)."""

import math
import os
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax import _checks as checks


@pytest.mark.parametrize("bad", [0, -3, 1.0, 2.5, True, "3", None, np.float64(2.0)])
def test_integer_refuses_what_is_not_a_positive_integer(bad):
    with pytest.raises(ValueError, match=rf"^n must be a positive integer, got {re.escape(repr(bad))}$"):
        checks.integer("n", bad)


def test_integer_accepts_python_and_numpy_integers_and_the_minimum():
    assert checks.integer("n", 1) == 1 and type(checks.integer("n", np.int64(7))) is int
    assert checks.integer("polish", 0, minimum=0) == 0
    with pytest.raises(ValueError, match=r"^polish must be a non-negative integer, got -1$"):
        checks.integer("polish", -1, minimum=0)
    assert checks.integer("count", None, optional=True) is None
    with pytest.raises(ValueError, match=r"^count must be a positive integer or None, got 0$"):
        checks.integer("count", 0, optional=True)
    with pytest.raises(ValueError, match=r"^n must be a positive integer, got None$"):
        checks.integer("n", None)


@pytest.mark.parametrize("rule, ok, bad", [
    ("> 0", [1e-300, 3, np.float32(0.5)], [0.0, -1.0]),
    (">= 0", [0.0, 0, 2.0], [-1e-300]),
    (None, [-5.0, 0.0, np.int32(-2)], []),
])
def test_number_rule_boundaries(rule, ok, bad):
    for v in ok:
        assert checks.number("x", v, rule) == float(v)
    for v in bad + [math.nan, math.inf, -math.inf, True, "1", None, np.array([1.0]), 1j]:
        with pytest.raises(ValueError, match=r"^x must be a (positive|non-negative|finite) number, got "):
            checks.number("x", v, rule)


def test_number_hint_and_traced_values():
    with pytest.raises(ValueError, match=r"^kT must be a non-negative number \(0: no noise\), got -1\.0$"):
        checks.number("kT", -1.0, ">= 0", hint="0: no noise")
    # an option must be concrete: under `jit` it is refused by name, not turned into a NaN
    with pytest.raises(ValueError, match=r"^tol must be a positive number, got a traced value \(float64\[\]\)"):
        jax.jit(lambda t: checks.number("tol", t))(1.0)
    with pytest.raises(ValueError, match="unknown rule"):
        checks.number("x", 1.0, "> 1")
    with pytest.raises(ValueError, match="unknown rule"):
        checks.number("x", 0.5, "(1, 0)")


@pytest.mark.parametrize("rule, inside, outside", [
    ("(0, 1)", [1e-12, 0.5, 1 - 1e-12], [0.0, 1.0, -0.1, 1.1]),
    ("(0, 1]", [1e-12, 1.0], [0.0, 1.0 + 1e-12]),
    ("[0, 0.5)", [0.0, 0.25], [-1e-12, 0.5]),
    ("[-1, 1]", [-1.0, 0.0, 1.0], [-1.0 - 1e-12, 1.0 + 1e-12]),
])
def test_interval_rules_include_exactly_their_closed_ends(rule, inside, outside):
    for v in inside:
        assert checks.number("x", v, rule) == v
        checks.values("f", rule, x=np.array([v, v]))
        assert checks.number("x", np.asarray(v), rule) == v  # a 0-d array is a number too
    for v in outside + [math.nan, math.inf]:
        with pytest.raises(ValueError, match=rf"^x must be a number in {re.escape(rule)}, got "):
            checks.number("x", v, rule)
        with pytest.raises(ValueError, match=rf"^f: x must be finite and in {re.escape(rule)}, got "):
            checks.values("f", rule, x=[inside[0], v])


def test_leaf_is_a_float64_scalar_checked_when_concrete():
    out = checks.leaf("tol", 3, lambda v: v > 0, "positive and finite")
    assert out.dtype == jnp.float64 and out.shape == () and float(out) == 3.0
    for bad, message in ((0.0, r"^tol must be positive and finite, got 0\.0$"),
                         (math.nan, r"^tol must be positive and finite, got nan$"),
                         (True, r"^tol must be a real number, got True$"),
                         ("x", r"^tol must be a real number, got 'x'$"),
                         (np.ones(2), r"^tol must be a number, got shape \(2,\)$")):
        with pytest.raises(ValueError, match=message):
            checks.leaf("tol", bad, lambda v: v > 0, "positive and finite")
    # traced: passed through (a NaN under `jit` is the caller's guard's business), shape checked
    assert float(jax.jit(lambda t: checks.leaf("tol", t, lambda v: v > 0) * 2)(-1.0)) == -2.0
    with pytest.raises(ValueError, match=r"^tol must be a number, got shape \(3,\)"):
        jax.jit(lambda t: checks.leaf("tol", t))(jnp.ones(3))


def test_values_elementwise_names_the_argument_and_skips_none_and_tracers():
    checks.values("f", ">= 0", a=np.array([0.0, 1.0]), b=None)
    checks.values("f", "> 0", a=[[1.0, 2.0]])
    checks.values("f", None, a=-np.ones(3))
    for rule, arr, need in (("> 0", [1.0, 0.0], "finite and positive"), (">= 0", [[1.0], [-2.0]], "finite and >= 0"),
                            (None, [1.0, np.nan], "finite"), ("> 0", [np.inf], "finite and positive")):
        with pytest.raises(ValueError, match=rf"^f: b must be {need}, got "):
            checks.values("f", rule, a=1.0, b=arr)
    # the first failing argument is named
    with pytest.raises(ValueError, match=r"^f: a must be finite and >= 0, got \[-1\.0\]$"):
        checks.values("f", ">= 0", a=[-1.0], b=[-2.0])
    assert float(jax.jit(lambda x: (checks.values("f", "> 0", a=x), x)[1])(-1.0)) == -1.0



def test_flag_is_true_or_false_only():
    assert checks.flag("check", True) is True and checks.flag("check", np.bool_(False)) is False
    assert checks.flag("refine", None, optional=True) is None
    for bad in (None, 0, 1, "yes", 1.0, np.array([True])):
        with pytest.raises(ValueError, match=r"^check must be True or False, got "):
            checks.flag("check", bad)
    with pytest.raises(ValueError, match=r"^refine must be True or False or None, got 'a'$"):
        checks.flag("refine", "a", optional=True)


def test_real_passes_real_numbers_and_arrays_as_they_are():
    x = jnp.arange(3.0)
    assert checks.real("f", 2) == 2 and checks.real("f", x) is x and np.isnan(checks.real("f", float("nan")))
    np.testing.assert_array_equal(checks.real("f", [1, 2.5]), [1.0, 2.5])
    assert float(jax.jit(lambda v: checks.real("f", v) * 2.0)(1.5)) == 3.0  # tracers pass
    for bad in ("2", None, True, np.bool_(False), 1j, np.array([1j]), [1, "a"], [[1], [1, 2]], object()):
        with pytest.raises(ValueError, match=r"^f needs a real number or array, got "):
            checks.real("f", bad)


def test_path_is_a_str_or_a_path_like_and_its_callers_say_so(tmp_path):
    import pathlib

    assert checks.path("p", pathlib.Path("a") / "b") == os.path.join("a", "b")
    for bad in (None, 3, b"bytes"):
        with pytest.raises(ValueError, match=r"^p must be a path \(str or os.PathLike\), got "):
            checks.path("p", bad)
    # Python's own error was a TypeError from inside `os.fspath`, naming no argument.
    gait = tj.generic_gait(0.1)
    with pytest.raises(ValueError, match="^save_gait: path must be a path"):
        tj.save_gait(None, gait)
    with pytest.raises(ValueError, match="^load_gait: path must be a path"):
        tj.load_gait(None)
    with pytest.raises(ValueError, match="^a run folder must be a path"):
        tj.sweep(lambda s: {"x": s.net}, tj.stack_gaits([gait, gait]), tj.Robot(0.1), None, name="x", progress=False)
