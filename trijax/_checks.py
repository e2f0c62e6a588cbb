"""The checks at trijax's doors: one rule per kind of argument, one wording for its error.

Every public function checks its options with these before anything is compiled, so that a
wrong count, a NaN tolerance or a negative temperature is a `ValueError` naming the argument,
never a silent NaN, an empty result or a `TypeError` from inside a compiled function:

- `integer`: a count (periods, iterations, samples): an integer, not a bool, `>= minimum`;
- `number`: a numeric option given as a plain number (a tolerance, a gain): real, finite,
  and positive, non-negative or within an interval where the rule says so;
- `leaf`: a number that becomes a float64 array leaf of a compiled function (so that
  changing it never recompiles): checked when concrete, passed through when traced;
- `values`: arrays of values (amplitudes, diffusivities), checked eagerly and elementwise;
- `real`: a real number or array passed through as it is (a unit conversion's input): not a
  text, `None`, a bool or a complex value;
- `flag`: an option that is `True` or `False` (a `None` or a text is not read as either);
- `key`: a PRNG key, from an integer seed or a JAX key.

The rules are `"> 0"`, `">= 0"`, `None` (finite only) and intervals written as in
mathematics, `"(0, 1]"` (a bracket: the end belongs to it).
"""

import math
import os
import re

import jax
import jax.numpy as jnp
import numpy as np

_WORDS = {"> 0": "a positive number", ">= 0": "a non-negative number", None: "a finite number"}
_ELEMENTWISE = {"> 0": "finite and positive", ">= 0": "finite and >= 0", None: "finite"}
_INTERVAL = re.compile(r"^([\[(])([^,\s]+), ([^,\s]+)([\])])$")


def _rule(rule):
    """The rule, checked (a caller's bug otherwise): one of `_WORDS`' keys or an interval."""
    if rule in _WORDS:
        return rule
    m = _INTERVAL.match(rule) if isinstance(rule, str) else None
    try:
        if m and float(m[2]) < float(m[3]):
            return rule
    except ValueError:
        pass
    raise ValueError(f"unknown rule {rule!r}; one of {list(_WORDS)} or an interval such as '(0, 1]'")


def _words(rule, elementwise=False) -> str:
    if rule in _WORDS:
        return (_ELEMENTWISE if elementwise else _WORDS)[rule]
    return f"finite and in {rule}" if elementwise else f"a number in {rule}"


def _holds(v, rule) -> bool:
    try:
        v = np.asarray(v, dtype=np.float64)
    except (OverflowError, TypeError, ValueError):  # 10**400, "abc", a ragged list
        return False
    if not np.isfinite(v).all():
        return False
    if rule is None:
        return True
    if rule in ("> 0", ">= 0"):
        return bool((v > 0).all()) if rule == "> 0" else bool((v >= 0).all())
    m = _INTERVAL.match(rule)
    lo, hi = float(m[2]), float(m[3])
    return bool(((v > lo) if m[1] == "(" else (v >= lo)).all() and ((v < hi) if m[4] == ")" else (v <= hi)).all())


def _show(value) -> str:
    if isinstance(value, jax.core.Tracer):
        return f"a traced value ({value.aval.str_short()})"
    return str(value.tolist()) if isinstance(value, (np.ndarray, np.generic, jax.Array)) else repr(value)


def _real_dtype(dtype) -> bool:
    return np.issubdtype(dtype, np.integer) or np.issubdtype(dtype, np.floating)


def _real_scalar(value) -> bool:
    """A concrete real number: a Python or numpy scalar or a 0-d array, not a bool."""
    if isinstance(value, (bool, np.bool_, jax.core.Tracer)):
        return False
    if isinstance(value, (int, float, np.integer, np.floating)):
        return True
    return isinstance(value, (np.ndarray, jax.Array)) and value.shape == () and _real_dtype(value.dtype)


def integer(name: str, value, *, minimum: int | None = 1, optional: bool = False) -> int | None:
    """`value` as an `int`: an integer (Python or numpy, not a bool) `>= minimum` (1: "a
    positive integer", 0: "a non-negative integer", `None`: any integer), or `None` where
    `optional`."""
    if optional and value is None:
        return None
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
            or (minimum is not None and value < minimum)):
        need = {1: "a positive integer", 0: "a non-negative integer", None: "an integer"}.get(
            minimum, f"an integer >= {minimum}")
        raise ValueError(f"{name} must be {need}{' or None' if optional else ''}, got {value!r}")
    return int(value)


def real(name: str, x):
    """`x` as it is, if it is a real number or an array of them (a list or tuple becomes a
    numpy array); a text, `None`, a bool or a complex value is a `ValueError` ("{name} needs
    a real number or array"), where arithmetic would raise Python's `TypeError` or read
    `True` as 1. NaN entries pass: a conversion of a result that holds NaN keeps it."""
    if isinstance(x, (str, bytes, bool, np.bool_, complex)) or x is None:
        raise ValueError(f"{name} needs a real number or array, got {x!r}")
    if isinstance(x, (int, float)):
        return x
    if isinstance(x, (list, tuple)):
        try:
            x = np.asarray(x)
        except ValueError:  # ragged
            x = np.asarray(x, dtype=object)
    dtype = getattr(x, "dtype", None)
    if dtype is None or not _real_dtype(dtype):
        raise ValueError(f"{name} needs a real number or array, got {type(x).__name__}"
                         + (f" of dtype {dtype}" if dtype is not None else ""))
    return x


def flag(name: str, value, *, optional: bool = False) -> bool | None:
    """`value` as a `bool`: `True` or `False` (numpy's too), or `None` where `optional` (the
    default chosen by the caller). `check=None` or `validate="no"` would otherwise switch a
    check off, or on, by Python's truthiness."""
    if optional and value is None:
        return None
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False{' or None' if optional else ''}, got {_show(value)}")
    return bool(value)


def number(name: str, value, rule="> 0", *, hint: str = "") -> float:
    """`value` as a `float`: a concrete real number (a Python or numpy scalar or a 0-d array;
    not a bool, not traced), finite, and within `rule` (`"> 0"`, `">= 0"`, `None`: finite
    only, or an interval such as `"(0, 1]"`). `hint` follows the wording in brackets ("units
    of L")."""
    if not (_real_scalar(value) and _holds(value, _rule(rule))):
        raise ValueError(f"{name} must be {_words(rule)}{f' ({hint})' if hint else ''}, got {_show(value)}")
    return float(value)


def leaf(name: str, x, ok=lambda v: True, what: str = "finite") -> jax.Array:
    """`x` as a float64 array of shape `()`, a leaf of a compiled function; when concrete, a
    real number, finite and `ok(v)` ("{name} must be {what}")."""
    if isinstance(x, (bool, np.bool_, str, bytes, complex)) or x is None:
        raise ValueError(f"{name} must be a real number, got {x!r}")
    try:
        arr = jnp.asarray(x, jnp.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {x!r}") from None
    if arr.shape != ():
        raise ValueError(f"{name} must be a number, got shape {arr.shape}")
    if not isinstance(arr, jax.core.Tracer):
        v = float(arr)
        if not (math.isfinite(v) and ok(v)):
            raise ValueError(f"{name} must be {what}, got {v!r}")
    return arr


def path(name: str, value) -> str:
    """`value` as a path string (`os.fspath`): a `str` or an `os.PathLike`, else a
    `ValueError` naming `name` (Python's own is a `TypeError` from deep inside `open`)."""
    if not isinstance(value, (str, os.PathLike)):
        raise ValueError(f"{name} must be a path (str or os.PathLike), got {_show(value)}")
    return os.fspath(value)


def values(where: str | None, rule=None, **arrays) -> None:
    """Eagerly, elementwise: `ValueError` "{where}: {name} must be finite[ and positive | and
    >= 0 | and in (a, b)], got [...]" (without "{where}: " for `None`) for the first of
    `arrays` that breaks `rule`. `None` and traced values are skipped (checked where they
    become concrete, or guarded in the compiled program)."""
    _rule(rule)
    for name, x in arrays.items():
        if x is None or isinstance(x, jax.core.Tracer):
            continue
        if not _holds(x, rule):
            got = x.tolist() if hasattr(x, "tolist") else x
            raise ValueError(f"{where + ': ' if where else ''}{name} must be {_words(rule, True)}, got {got}")


def key(value, name: str = "key"):
    """A PRNG key from an integer seed or a JAX key (`jax.random.key` or the legacy `uint32`
    pair `jax.random.PRNGKey`), as given; anything else is a `ValueError` naming `name`
    (JAX's own error is a `TypeError` from inside a compiled function)."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        return jax.random.PRNGKey(int(value))
    if isinstance(value, jax.core.Tracer):
        return value
    dtype = getattr(value, "dtype", None)
    if dtype is not None and jnp.issubdtype(dtype, jax.dtypes.prng_key):
        return value
    if dtype == jnp.uint32 and getattr(value, "shape", None) == (2,):
        return value
    raise ValueError(f"{name} must be an integer seed or a jax.random key, got {type(value).__name__}"
                     + (f" of dtype {dtype} and shape {getattr(value, 'shape', None)}" if dtype is not None else ""))
