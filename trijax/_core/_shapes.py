"""Validity of an instantaneous shape, for the functions that take one instead of a gait.

`solve_shape`, `local_connection`, `dissipation_metric`, `rigid_mobility` and `towing_drag`
take sides `(..., 3)`; `mobility_matrix`, `resistance_matrix` and `grand_mobility_matrix`
take sphere positions `(..., 3, 2)`. Called eagerly (`validate=True`, their default), each
checks its shapes on the host first, with numpy (nothing is compiled), and raises a
`ValueError` naming the row and the side: finite values, the spheres apart (every side, or
every distance between two centres, at least `2R`: the models' pair laws are those of
separate spheres) and, for sides, the triangle inequalities (strict; not for a collinear
robot, whose sides obey `k = l + m`). The array shapes are checked always, traced or not and
with `validate=False` too: an index past a short last axis would otherwise be clamped by
JAX and give numbers. Traced values (under `jit`, `vmap`, `grad`) are not checked: the
gait-level functions check their shapes at run time (`_guard`).
"""

from __future__ import annotations

import jax
import numpy as np

from .. import _checks as checks
from .._precision import as_float64

NAMES = ("k (spheres 1-3)", "l (spheres 1-2)", "m (spheres 2-3)")


def triangle_inequality(side: int) -> str:
    """The triangle inequality broken at `side` written out, e.g. `"l + m - k"` for `k`."""
    short = [n.split()[0] for n in NAMES]
    others = [short[o] for o in range(3) if o != side]
    return f"{others[0]} + {others[1]} - {short[side]}"


def _traced(*xs) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(xs))


def row_label(name: str, index, batch) -> str:
    """`name` for an unbatched argument, else `name[i, j]` for the flat `index` of `batch`."""
    if not batch:
        return name
    return name + "[" + ", ".join(str(int(i)) for i in np.unravel_index(index, batch)) + "]"


def _row(what: str, name: str, index, batch) -> str:
    return f"{what}: {row_label(name, index, batch)}"


def _radius(robot):
    r = np.asarray(robot.radius, dtype=np.float64)
    return float(r.max()) if r.size else 0.0


def _shape(x) -> tuple:
    return tuple(np.shape(x)) if not isinstance(x, jax.core.Tracer) else tuple(x.shape)


def check_robot(robot, what: str) -> None:
    """`ValueError` unless `robot` is a `trijax.Robot`."""
    from ._robot import Robot  # local: the robot module imports the models, which import this one

    if not isinstance(robot, Robot):
        raise ValueError(f"{what}: expected a trijax.Robot, got {type(robot).__name__}")


def broadcast_batches(what: str, **named) -> tuple:
    """The common batch shape of arrays whose last `ndim` axes are the item (`named`:
    `name=(array, ndim)`), or a `ValueError` naming the shapes that do not broadcast."""
    batches = {name: _shape(x)[: len(_shape(x)) - nd] for name, (x, nd) in named.items()}
    try:
        return np.broadcast_shapes(*batches.values())
    except ValueError:
        shapes = ", ".join(f"{name} {_shape(x)}" for name, (x, _) in named.items())
        raise ValueError(f"{what}: batch shapes do not broadcast: {shapes}") from None


def check_sides(sides, robot, what: str, name: str = "sides", values: bool = True):
    """`sides` as an array (`as_float64`); `ValueError` for a `robot` that is not a `Robot`,
    and for sides that are not `(..., 3)`; with `values`, eagerly, also for sides that are
    not a shape of `robot` (module docstring)."""
    check_robot(robot, what)
    sides = as_float64(sides, f"{what}: {name}")
    shape = _shape(sides)
    if len(shape) < 1 or shape[-1] != 3:
        raise ValueError(f"{what}: {name} must have shape (..., 3) (k, l, m), got {shape}")
    if not checks.flag("validate", values) or _traced(sides, robot.radius):
        return sides
    s = np.asarray(sides, dtype=np.float64)
    batch = s.shape[:-1]
    flat = s.reshape(-1, 3)
    finite = np.isfinite(flat).all(axis=-1)
    if not finite.all():
        raise ValueError(f"{_row(what, name, int(np.argmin(finite)), batch)}: non-finite side length")
    _check_apart(flat, robot, what, name, batch)
    if not robot.collinear:
        _check_triangle(flat, what, name, batch, flat_ok=False)
    return sides


def check_geometry(sides, what: str, collinear: bool = False):
    """For the geometry alone (no spheres, `body_positions`): `ValueError` for sides that
    are not `(..., 3)`; eagerly, also for non-finite or non-positive sides and, unless
    `collinear` (whose `k` is not read), for sides that break a triangle inequality by more
    than rounding (a flat triangle is a shape: the collinear limit). Returns `sides` as an
    array (`as_float64`)."""
    sides = as_float64(sides, f"{what}: sides")
    shape = _shape(sides)
    if len(shape) < 1 or shape[-1] != 3:
        raise ValueError(f"{what}: sides must have shape (..., 3) (k, l, m), got {shape}")
    if _traced(sides):
        return sides
    flat = np.asarray(sides, dtype=np.float64).reshape(-1, 3)
    used = flat[:, 1:] if collinear else flat
    ok = np.isfinite(used).all(axis=-1) & (used > 0).all(axis=-1)
    if not ok.all():
        i = int(np.argmin(ok))
        raise ValueError(f"{_row(what, 'sides', i, shape[:-1])}: side lengths must be finite and positive, "
                         f"got {flat[i].tolist()}")
    if not collinear:
        _check_triangle(flat, what, "sides", shape[:-1], flat_ok=True)
    return sides


def _check_triangle(flat, what: str, name: str, batch, flat_ok: bool) -> None:
    """`flat` `(rows, 3)`: every triangle inequality `s_j + s_k - s_i > 0`, or, with
    `flat_ok`, `>= 0` up to rounding (`1e-12` of the longest side)."""
    margin = flat.sum(axis=-1, keepdims=True) - 2.0 * flat  # s_j + s_k - s_i
    worst = margin.argmin(axis=-1)
    low = margin[np.arange(len(flat)), worst]
    broken = low < -1e-12 * flat.max(axis=-1) if flat_ok else low <= 0.0
    if broken.any():
        i = int(np.argmax(broken))
        raise ValueError(f"{_row(what, name, i, batch)}: not a triangle: {triangle_inequality(int(worst[i]))} is "
                         f"{low[i]:.6g} {'<' if flat_ok else '<='} 0")


def check_rates(rates, what: str, values: bool = True):
    """`rates` as an array (`as_float64`); `ValueError` for side rates that are not `(..., 3)`;
    with `values`, eagerly, also for non-finite ones."""
    rates = as_float64(rates, f"{what}: rates")
    shape = _shape(rates)
    if len(shape) < 1 or shape[-1] != 3:
        raise ValueError(f"{what}: rates must have shape (..., 3), got {shape}")
    if not checks.flag("validate", values) or _traced(rates):
        return rates
    q = np.asarray(rates, dtype=np.float64)
    finite = np.isfinite(q.reshape(-1, 3)).all(axis=-1)
    if not finite.all():
        raise ValueError(f"{_row(what, 'rates', int(np.argmin(finite)), q.shape[:-1])}: non-finite rate")
    return rates


def check_positions(positions, robot, what: str, values: bool = True):
    """`positions` as an array (`as_float64`); `ValueError` for a `robot` that is not a
    `Robot`, and for sphere positions that are not `(..., 3, 2)`; with `values`, eagerly,
    also for positions that are not finite or put two spheres closer than `2R` (module
    docstring)."""
    check_robot(robot, what)
    positions = as_float64(positions, f"{what}: positions")
    shape = _shape(positions)
    if len(shape) < 2 or shape[-2:] != (3, 2):
        raise ValueError(f"{what}: positions must have shape (..., 3, 2), got {shape}")
    if not checks.flag("validate", values) or _traced(positions, robot.radius):
        return positions
    from ._models import SIDE_ENDS  # local: the models module uses this one

    p = np.asarray(positions, dtype=np.float64)
    batch = p.shape[:-2]
    flat = p.reshape(-1, 3, 2)
    finite = np.isfinite(flat).all(axis=(-2, -1))
    if not finite.all():
        raise ValueError(f"{_row(what, 'positions', int(np.argmin(finite)), batch)}: non-finite position")
    dist = np.stack([np.hypot(*(flat[:, a] - flat[:, b]).T) for a, b in SIDE_ENDS], axis=-1)
    _check_apart(dist, robot, what, "positions", batch)
    return positions


def _check_apart(lengths, robot, what: str, name: str, batch) -> None:
    """`lengths` `(rows, 3)`: the distances between sphere centres (sides k, l, m), each at
    least `2R`."""
    two_r = 2.0 * _radius(robot)
    low = lengths.argmin(axis=-1)
    overlap = lengths[np.arange(len(lengths)), low] < two_r
    if overlap.any():
        i = int(np.argmax(overlap))
        raise ValueError(f"{_row(what, name, i, batch)}: spheres overlap: side {NAMES[low[i]]} is "
                         f"{lengths[i, low[i]]:.6g} < 2R = {two_r:.6g}")
