"""The checks at trijax's doors: one rule per kind of argument, one wording for its error.

Every public function checks its options with these before anything is compiled, so that a
wrong count, a NaN tolerance or a negative temperature is a `ValueError` naming the argument,
never a silent NaN, an empty result or a `TypeError` from inside a compiled function:

- `integer`: a count (periods, iterations, samples): an integer, not a bool, `>= minimum`;
- `number`: a numeric option given as a plain number (a tolerance, a gain): real, finite,
  and positive or non-negative where the rule says so;
- `leaf`: a number that becomes a float64 array leaf of a compiled function (so that
  changing it never recompiles): checked when concrete, passed through when traced;
- `values`: arrays of values (amplitudes, diffusivities), checked eagerly and elementwise.

The rules are `"> 0"`, `">= 0"` and `None` (finite only).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np

_WORDS = {"> 0": "a positive number", ">= 0": "a non-negative number", None: "a finite number"}
_ELEMENTWISE = {"> 0": "finite and positive", ">= 0": "finite and >= 0", None: "finite"}


def _holds(v, rule) -> bool:
    try:
        v = np.asarray(v, dtype=np.float64)
    except (OverflowError, TypeError, ValueError):  # 10**400, "abc", a ragged list
        return False
    if not np.isfinite(v).all():
        return False
    return bool((v > 0).all()) if rule == "> 0" else bool((v >= 0).all()) if rule == ">= 0" else True


def _rule(rule):
    if rule not in _WORDS:
        raise ValueError(f"unknown rule {rule!r}; one of {list(_WORDS)}")  # a bug of the caller
    return rule


def integer(name: str, value, *, minimum: int = 1, optional: bool = False) -> int | None:
    """`value` as an `int`: an integer (Python or numpy, not a bool) `>= minimum` (1: "a
    positive integer", 0: "a non-negative integer"), or `None` where `optional`."""
    if optional and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        need = {1: "a positive integer", 0: "a non-negative integer"}.get(minimum, f"an integer >= {minimum}")
        raise ValueError(f"{name} must be {need}{' or None' if optional else ''}, got {value!r}")
    return int(value)


def number(name: str, value, rule="> 0", *, hint: str = "") -> float:
    """`value` as a `float`: a real number (Python or numpy scalar, not a bool, not traced),
    finite, and `> 0` or `>= 0` by `rule` (`None`: finite only). `hint` follows the wording
    in brackets ("units of L")."""
    ok = (isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
          and _holds(value, _rule(rule)))
    if not ok:
        raise ValueError(f"{name} must be {_WORDS[rule]}{f' ({hint})' if hint else ''}, got {value!r}")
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


def values(where: str | None, rule=None, **arrays) -> None:
    """Eagerly, elementwise: `ValueError` "{where}: {name} must be finite[ and positive | and
    >= 0], got [...]" (without "{where}: " for `None`) for the first of `arrays` that breaks
    `rule`. `None` and traced values are skipped (checked where they become concrete, or
    guarded in the compiled program)."""
    _rule(rule)
    for name, x in arrays.items():
        if x is None or isinstance(x, jax.core.Tracer):
            continue
        if not _holds(x, rule):
            got = x.tolist() if hasattr(x, "tolist") else x
            raise ValueError(f"{where + ': ' if where else ''}{name} must be {_ELEMENTWISE[rule]}, got {got}")
