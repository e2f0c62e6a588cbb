"""Validity of a gait over its whole period, certified rather than sampled.

Every constraint on the shape is a trigonometric polynomial in `tau`: a side minus the
contact distance, `side_i - 2R >= 0`, and the triangle inequalities with margin,
`s_j + s_k - s_i - margin * (kbar + lbar + mbar) >= 0`. Each is certified for every `tau`
by `_fourier.certified_minimum` (a grid minimum above `h^2 max|p''| / 8` proves it; a
negative grid value disproves it; in between the grid is refined). A gait whose constraints
hold by more than their oscillations' amplitude bounds `sum_n |p_n|` is certified without
the grid (`_certain`): most gaits of a batch, so the grid's cost falls on the few near an
edge.

**Definiteness of the hydrodynamic matrix.** Models that are positive definite for every
configuration without overlap by a theorem (`RPY`, `Stokes`) need nothing more. For the
others (`Oseen`: no theorem; `OseenLinear`, the seed's `I - delta S`: indefinite when spheres
come close, e.g. touching spheres of an equilateral triangle) the model's block-Gershgorin
bound (`HydroModel.certifies_definite`) is applied to the certified minima of the three
sides: where it holds, definiteness is proven for every `tau`. Where it is inconclusive (the
spheres come within a few radii), the smallest eigenvalue is checked on a grid of
`max(256, 32 H)` times: sampled, not certified. Spheres with prescribed spins (`"body"`,
`"rod"`) solve with the 9x9 grand mobility: for such models it is checked the same way
(`validate` only; `is_valid` checks the translational block).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._compile import QUICK_CPU_COMPILE, cpu_jit
from . import _fourier
from ._gait import Gait, check_finite
from ._geometry import _body_positions as body_positions  # the sides are checked before
from ._linalg import is_positive_definite
from ._models import _grand_mobility_matrix, interaction_matrix
from ._robot import Robot
from ._shapes import NAMES, row_label, triangle_inequality
from ._sharding import over_batch, pad_rows

DEFAULT_TRIANGLE_MARGIN = 1e-3
_CHUNK = 2048


def is_traced(*trees) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(trees))


def _where(index, batch_shape):
    return row_label("gait", index, batch_shape)


certified_minimum = _fourier.certified_minimum


def validate(gait, robot, *, triangle_margin: float = DEFAULT_TRIANGLE_MARGIN) -> None:
    """Raise `ValueError` naming the problem unless `gait` is valid for `robot` at every `tau`.

    Checks: finite coefficients; positive mean sides; no two sphere centres closer than `2R`;
    the triangle inequalities with margin `triangle_margin * (kbar + lbar + mbar)`; a
    positive definite hydrodynamic matrix (module docstring). Works on batched gaits (the
    message names the first offending batch index).
    """
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError(f"validate(gait, robot) needs a trijax.Gait and a trijax.Robot, got "
                         f"{type(gait).__name__} and {type(robot).__name__}")
    triangle_margin = checks.number("triangle_margin", triangle_margin, ">= 0")
    mean = np.asarray(gait.mean, dtype=np.float64)
    cos = np.asarray(gait.cos, dtype=np.float64)
    sin = np.asarray(gait.sin, dtype=np.float64)
    radius = float(np.asarray(robot.radius))
    batch = mean.shape[:-1]
    h = cos.shape[-1]
    mean, cos, sin = mean.reshape(-1, 3), cos.reshape(-1, 3, h), sin.reshape(-1, 3, h)
    check_finite(gait)
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"robot.radius must be positive and finite, got {radius}")
    bad = ~(mean > 0).all(axis=-1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{_where(i, batch)}: mean sides must be positive, got {mean[i]}")
    if getattr(robot, "collinear", False):
        _check_collinear(mean, cos, sin, batch)
        triangle_margin = None  # a straight robot: no triangle inequalities to keep
    for start in range(0, mean.shape[0], _CHUNK):
        sl = slice(start, start + _CHUNK)
        rows = start + np.flatnonzero(~_certain(mean[sl], cos[sl], sin[sl], radius, robot.model, triangle_margin))
        if rows.size:
            _validate_chunk(mean[rows], cos[rows], sin[rows], radius, robot.model, triangle_margin, batch, rows)
        spin = getattr(robot, "spin", None)
        if spin is not None and spin.constrained and not robot.model.always_definite:
            _check_grand_definite(mean[sl], cos[sl], sin[sl], robot, batch, start)


def _check_collinear(mean, cos, sin, batch):
    """A collinear robot's gait has `k = l + m` at every instant: the coefficients agree."""
    scale = np.abs(mean).max(axis=-1)
    gap = np.maximum(np.abs(mean[:, 0] - mean[:, 1] - mean[:, 2]),
                     np.maximum(np.abs(cos[:, 0] - cos[:, 1] - cos[:, 2]).max(axis=-1),
                                np.abs(sin[:, 0] - sin[:, 1] - sin[:, 2]).max(axis=-1)))
    bad = ~(gap <= 1e-12 * scale)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{_where(i, batch)}: a collinear robot needs k = l + m at every tau (its arms l and m "
                         f"on one line), but the coefficients of k and l + m differ by {gap[i]:.3g}; "
                         "build the gait with trijax.collinear_gait")


def _triangle_polynomials(mean, cos, sin, margin):
    """For each side `i`, `s_j + s_k - s_i - margin * perimeter` as `(const, cos, sin)`:
    the sum of the three sides less twice side `i`."""
    # Sums written out: numpy reduces an axis of three slower than it adds the slices.
    perim = mean[:, 0] + mean[:, 1] + mean[:, 2]
    total_cos, total_sin = cos[:, 0] + cos[:, 1] + cos[:, 2], sin[:, 0] + sin[:, 1] + sin[:, 2]
    for i in range(3):
        yield i, perim - 2.0 * mean[:, i] - margin * perim, total_cos - 2.0 * cos[:, i], total_sin - 2.0 * sin[:, i]


def _certain(mean, cos, sin, radius, model, margin):
    """The rows valid for certain from their amplitude bounds alone, without evaluating a
    side anywhere (`_fourier.certified_by_amplitude`): each side above `2R`, each triangle
    inequality above its margin, and the model's definiteness certified from the sides'
    lower bounds `mean - B`. The other rows are checked on the grid (`_validate_chunk`),
    which names the problem where there is one."""
    sure = np.ones(mean.shape[0], dtype=bool)
    for i in range(3):
        sure &= _fourier.certified_by_amplitude(mean[:, i], cos[:, i], sin[:, i], threshold=2 * radius)
    for _, const, c, s in _triangle_polynomials(mean, cos, sin, margin) if margin is not None else ():
        sure &= _fourier.certified_by_amplitude(const, c, s)
    if not model.always_definite and sure.any():
        sure &= _definite_by_bound(mean - _fourier.amplitude_bound(cos, sin), radius, model)
    return sure


def _on_rows(fn):
    """`fn(rows, *args)` on the host's arrays as one compiled program per power of two of
    rows: `rows` padded with copies of its last row, the padding dropped from the result.
    Eagerly, the model's arithmetic would dispatch each of its operations, and compile each
    anew for every new number of rows (README, "Validation of the non-definite models")."""
    program = cpu_jit(fn, cpu_options=QUICK_CPU_COMPILE)

    def call(rows, *args):
        rows = np.asarray(rows, dtype=np.float64)
        n = rows.shape[0]
        padded = pad_rows(rows, 1 << max(n - 1, 0).bit_length()) if n else rows
        return jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], program(padded, *args))

    call._cache_size = program._cache_size  # compiled programs in memory (tests count them)
    return call


# The model's block-Gershgorin certificate of lower bounds `(B, 3)` of the sides, and its
# matrices on a grid of sides `(B, n, 3)`, for the host's checks below.
_definite_by_bound = _on_rows(lambda lower, radius, model: model.certifies_definite(lower, radius, xp=jnp))
_sampled_matrices = _on_rows(lambda sides, radius, model: interaction_matrix(body_positions(sides), radius, model))
_sampled_grand_matrices = _on_rows(lambda sides, robot: _grand_mobility_matrix(body_positions(sides, robot.collinear),
                                                                                robot))


def _validate_chunk(mean, cos, sin, radius, model, margin, batch, rows):
    """The grid's certificate of the gaits `rows` of the batch (their coefficients given)."""
    # The sides on the starting grid, once: every check below starts from them (the
    # triangle inequalities' values are sums of the sides' values).
    start = _fourier.default_grid(cos.shape[-1])
    sides = _fourier.on_grid(mean, cos, sin, start)  # (B, 3, start)
    # Contact: side_i - 2R >= 0.
    for i in range(3):
        ok, mn, tau = certified_minimum(mean[:, i], cos[:, i], sin[:, i], threshold=2 * radius, start_nodes=start,
                                        first=sides[:, i])
        if not ok.all():
            j = int(np.argmin(ok))
            raise ValueError(
                f"{_where(rows[j], batch)}: spheres overlap: side {NAMES[i]} reaches "
                f"{mn[j]:.6g} < 2R = {2 * radius:.6g} near tau = {tau[j]:.4f}"
            )
    # Triangle inequality with margin: s_j + s_k - s_i >= margin * perimeter.
    perim = mean.sum(axis=-1)
    total = sides.sum(axis=1)
    for i, const, c, s in _triangle_polynomials(mean, cos, sin, margin) if margin is not None else ():
        ok, mn, tau = certified_minimum(const, c, s, start_nodes=start,
                                        first=total - 2.0 * sides[:, i] - (margin * perim)[:, None])
        if not ok.all():
            j = int(np.argmin(ok))
            raise ValueError(
                f"{_where(rows[j], batch)}: not a valid triangle: {triangle_inequality(i)} reaches "
                f"{mn[j] + margin * perim[j]:.6g}, below the margin "
                f"{margin * perim[j]:.3g} (= {margin:g} x mean perimeter) near tau = {tau[j]:.4f}"
            )
    if not model.always_definite:
        unsure = ~_definite_by_bound(_lower_bound(sides, cos, sin), radius, model)
        if unsure.any():
            idx = np.nonzero(unsure)[0]
            _check_definite(mean[idx], cos[idx], sin[idx], radius, model, batch, rows[idx])


def _lower_bound(sides, cos, sin):
    """Certified lower bounds of the three sides over the period, `(B, 3)`: the minimum of
    `sides`, their values on the starting grid `(B, 3, n)`, minus its interpolation slack."""
    return sides.min(axis=-1) - _fourier.interpolation_slack(cos, sin, sides.shape[-1])


def _check_definite(mean, cos, sin, radius, model, batch, rows):
    h = cos.shape[-1]
    tau = _fourier.grid(h, _fourier.default_grid(h))[0]
    sides = np.swapaxes(_fourier.on_grid(mean, cos, sin, tau.size), -1, -2)  # (B, n, 3)
    mat = _sampled_matrices(sides, radius, model)
    lam = np.linalg.eigvalsh(mat).min(axis=-1)
    bad = ~(lam > 1e-12).all(axis=-1)
    if bad.any():
        j = int(np.argmax(bad))
        n = int(np.argmin(lam[j]))
        kind = "resistance" if model.resistance else "mobility"
        raise ValueError(
            f"{_where(int(rows[j]), batch)}: the {model.name!r} {kind} matrix is not positive definite "
            f"(smallest eigenvalue {lam[j, n]:.3g}) near tau = {tau[n]:.4f}: spheres too close "
            f"for this model; use model='rpy' or a smaller radius"
        )


def _check_grand_definite(mean, cos, sin, robot, batch, offset):
    """Spheres with prescribed spins solve with the 9x9 grand mobility (`_models`,
    "Rotational blocks"): for a model without a definiteness theorem its smallest eigenvalue
    is checked on the validation grid (sampled, as `_check_definite`), the rotational rows
    and columns scaled by `R sqrt(4/3)` (a congruence: the signs of the eigenvalues are kept,
    the self blocks become 1)."""
    h = cos.shape[-1]
    tau = _fourier.grid(h, _fourier.default_grid(h))[0]
    sides = np.swapaxes(_fourier.on_grid(mean, cos, sin, tau.size), -1, -2)  # (B, n, 3)
    mat = _sampled_grand_matrices(sides, robot)
    scale = np.concatenate([np.ones(6), np.full(3, float(robot.radius) * np.sqrt(4.0 / 3.0))])
    lam = np.linalg.eigvalsh(mat * scale[:, None] * scale[None, :]).min(axis=-1)
    bad = ~(lam > 1e-12).all(axis=-1)
    if bad.any():
        j = int(np.argmax(bad))
        n = int(np.argmin(lam[j]))
        raise ValueError(
            f"{_where(offset + j, batch)}: the {robot.model.name!r} grand mobility (spheres with spin "
            f"{robot.spin.name!r}) is not positive definite (smallest eigenvalue {lam[j, n]:.3g}) near "
            f"tau = {tau[n]:.4f}: spheres too close for this model; use model='rpy' or a smaller radius"
        )


def _constraint_polynomials(gait, margin):
    """The six constraints as trigonometric polynomials `(const, cos, sin)`, each `(..., 6)` /
    `(..., 6, H)`: three sides (to compare with `2R`), then the three triangle inequalities
    `s_j + s_k - s_i - margin * perimeter` (to compare with 0)."""
    signs = jnp.asarray(np.ones((3, 3)) - 2.0 * np.eye(3))  # row i: -1 at i, +1 elsewhere
    perim = jnp.sum(gait.mean, axis=-1, keepdims=True)
    const = jnp.concatenate([gait.mean, gait.mean @ signs.T - margin * perim], axis=-1)
    cos = jnp.concatenate([gait.cos, jnp.einsum("ij,...jh->...ih", signs, gait.cos)], axis=-2)
    sin = jnp.concatenate([gait.sin, jnp.einsum("ij,...jh->...ih", signs, gait.sin)], axis=-2)
    return const, cos, sin


# Gaits per chunk of `_mask`: a batch's grid values, `(B, 6, nodes)`, are never written
# whole (README, "Sampling and masks").
_MASK_CHUNK = 256


@functools.partial(jax.jit, static_argnames=("nodes",))
def _mask(gait, robot, margin, nodes: int):
    def chunk(g):  # of a whole chunk (leading axis): its `lax.cond` is the chunk's
        return _mask_one(g, robot, margin, nodes)

    return over_batch(chunk, gait, gait.batch_shape, _MASK_CHUNK, rows=chunk)


def _mask_one(gait, robot, margin, nodes: int):
    const, cos, sin = _constraint_polynomials(gait, margin)
    threshold = jnp.concatenate([jnp.full(3, 2.0 * robot.radius), jnp.zeros(3)])
    if robot.collinear:
        return _mask_on_grid(gait, robot, const, cos, sin, threshold, nodes)
    # As `validate` (`_certain`): a chunk whose every gait is certified by the amplitude
    # bounds alone skips the grid. Under `vmap` both branches run. A gait so certified is
    # valid also where the grid's slack would refuse it: its verdict does not depend on
    # the other gaits of its chunk.
    # (A certified side exceeds 2R > 0: its mean is positive.)
    certain = jnp.all(_fourier.certified_by_amplitude(const, cos, sin, threshold, jnp), axis=-1)
    if not robot.model.always_definite:
        lower = gait.mean - _fourier.amplitude_bound(gait.cos, gait.sin, jnp)
        certain = certain & robot.model.certifies_definite(lower, robot.radius, xp=jnp)
    return jax.lax.cond(jnp.all(certain), lambda: certain,
                        lambda: certain | _mask_on_grid(gait, robot, const, cos, sin, threshold, nodes))


def _mask_on_grid(gait, robot, const, cos, sin, threshold, nodes: int):
    vals = _fourier.on_grid(const, cos, sin, nodes, summed=True)  # (..., 6, nodes), per chunk
    lower = jnp.min(vals, axis=-1) - _fourier.interpolation_slack(cos, sin, nodes, jnp)
    if robot.collinear:  # the sides only (no triangle inequalities), and k = l + m
        ok = jnp.all(lower[..., :3] >= threshold[:3], axis=-1)
        gap = jnp.maximum(jnp.abs(gait.mean[..., 0] - gait.mean[..., 1] - gait.mean[..., 2]), jnp.maximum(
            jnp.max(jnp.abs(gait.cos[..., 0, :] - gait.cos[..., 1, :] - gait.cos[..., 2, :]), axis=-1),
            jnp.max(jnp.abs(gait.sin[..., 0, :] - gait.sin[..., 1, :] - gait.sin[..., 2, :]), axis=-1)))
        ok = ok & (gap <= 1e-12 * jnp.max(jnp.abs(gait.mean), axis=-1))
    else:
        ok = jnp.all(lower >= threshold, axis=-1)
    finite = jnp.all(jnp.isfinite(gait.mean), axis=-1) & jnp.all(jnp.isfinite(gait.cos), axis=(-2, -1)) & jnp.all(
        jnp.isfinite(gait.sin), axis=(-2, -1))
    ok = ok & finite & jnp.all(gait.mean > 0, axis=-1)
    model = robot.model
    if not model.always_definite:
        certified = model.certifies_definite(lower[..., :3], robot.radius, xp=jnp)
        # Where the bound is inconclusive: the smallest eigenvalue on the validation grid
        # (sampled, as `validate` does), by the signs of the LDL^T pivots.
        def sampled():
            h = gait.harmonics
            sides = jnp.swapaxes(_fourier.on_grid(gait.mean, gait.cos, gait.sin, _fourier.default_grid(h)), -1, -2)
            sides = jnp.where(ok[..., None, None], sides, 1.0)  # keep the geometry defined (invalid rows)
            mat = interaction_matrix(body_positions(sides), robot.radius, model)
            return jnp.all(is_positive_definite(mat, 1e-12), axis=-1)  # min eigenvalue > 1e-12

        # Sampled only where some gait of the chunk needs it (under `vmap`: always).
        ok = ok & (certified | jax.lax.cond(jnp.all(certified | ~ok), lambda: certified, sampled))
    return ok


def is_valid(gait, robot, *, triangle_margin=DEFAULT_TRIANGLE_MARGIN, nodes: int | None = None):
    """A boolean mask over the batch of `gait`: True where the gait is valid for `robot` at
    every `tau` (the checks of `validate`), without raising. Jittable and vmappable.

    Certified on a fixed grid of `nodes` points (default `max(1024, 64 H)`): a constraint
    counts as met when its grid minimum minus `h^2 max|p''| / 8` clears the bound, so True
    proves validity; a valid gait is refused only if it comes within that slack (about
    `1e-5 L` at the default grid for amplitude 0.2, `H = 2`) of a bound, where `validate`
    would refine the grid. Definiteness of the `"oseen"` and `"oseen-linear"` matrices as
    in `validate` (block-Gershgorin certificate, sampled eigenvalues where inconclusive).
    The batch is checked 256 gaits at a time, and a chunk whose every gait `validate`'s
    amplitude certificate passes (module docstring) skips the grid.
    `triangle_margin` is a leaf: changing it does not recompile.
    """
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError(f"is_valid(gait, robot) needs a trijax.Gait and a trijax.Robot, got "
                         f"{type(gait).__name__} and {type(robot).__name__}")
    h = gait.harmonics
    nodes = checks.integer("nodes", nodes, minimum=8, optional=True)
    nodes = int(max(1024, 64 * h)) if nodes is None else nodes
    margin = checks.leaf("triangle_margin", triangle_margin, lambda v: v >= 0, "finite and >= 0")
    return _mask(gait, robot, margin, nodes)
