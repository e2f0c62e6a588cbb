"""Validity of a gait over its whole period, certified rather than sampled.

Every constraint on the shape is a trigonometric polynomial in `tau`: a side minus the
contact distance, `side_i - 2R >= 0`, and the triangle inequalities with margin,
`s_j + s_k - s_i - margin * (kbar + lbar + mbar) >= 0`. For a trigonometric polynomial `p`
with harmonic amplitudes `|p_n|`, `|p''| <= M2 = sum_n n^2 |p_n|`, and between two grid
points (spacing `h`) `p` stays above the smaller end value minus `h^2 M2 / 8` (the error of
linear interpolation). So a grid minimum above `h^2 M2 / 8` proves the constraint for every
`tau`; a negative grid value disproves it; in between the grid is refined.

The seed's first-order resistance (`"oseen-linear"`, `I - delta S`) is indefinite when spheres
come close (e.g. touching spheres of an equilateral triangle), and positive definiteness of
the point-force `"oseen"` mobility is not guaranteed by a theorem; for these two models the
smallest eigenvalue is checked on a grid of `max(256, 32 H)` times (sampled, not
certified). The RPY mobility is positive definite for all non-overlapping spheres.
"""

from __future__ import annotations

import jax
import numpy as np

from ._models import interaction_matrix

SPHERES = {0: "k (spheres 1-3)", 1: "l (spheres 1-2)", 2: "m (spheres 2-3)"}
DEFAULT_TRIANGLE_MARGIN = 1e-3
_CHUNK = 2048
_MAX_NODES = 1 << 16


def is_traced(*trees) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(trees))


def _where(index, batch_shape):
    if not batch_shape:
        return "gait"
    return "gait[" + ", ".join(str(int(i)) for i in np.unravel_index(index, batch_shape)) + "]"


def _grid(h: int, n: int):
    tau = 2 * np.pi * np.arange(n) / n
    arg = np.outer(tau, np.arange(1, h + 1))
    return tau, np.cos(arg), np.sin(arg)


def certified_minimum(const, cos, sin, threshold=0.0, start_nodes=None):
    """Certify `p(tau) = const + sum cos_n cos(n tau) + sin_n sin(n tau) >= threshold` for all tau.

    Arrays `const` `(B,)`, `cos`/`sin` `(B, H)`. Returns `(ok, grid_min, argmin_tau)` with `ok`
    a boolean array; `ok` is False only where a grid point violates the bound or the bound
    could not be certified at `2^16` nodes (a minimum within ~1e-8 of the threshold).
    """
    b, h = cos.shape
    m2 = np.sum(np.arange(1, h + 1) ** 2 * np.hypot(cos, sin), axis=-1)
    ok = np.zeros(b, dtype=bool)
    pending = np.ones(b, dtype=bool)
    gmin = np.full(b, np.inf)
    gtau = np.zeros(b)
    n = start_nodes or max(256, 32 * h)
    while pending.any() and n <= _MAX_NODES:
        idx = np.nonzero(pending)[0]
        tau, c, s = _grid(h, n)
        vals = const[idx, None] + cos[idx] @ c.T + sin[idx] @ s.T
        j = np.argmin(vals, axis=-1)
        mn = vals[np.arange(idx.size), j]
        gmin[idx], gtau[idx] = mn, tau[j]
        slack = (2 * np.pi / n) ** 2 * m2[idx] / 8.0
        proven = mn - slack >= threshold
        violated = mn < threshold
        ok[idx[proven]] = True
        pending[idx[proven | violated]] = False
        n *= 2
    return ok, gmin, gtau


def validate(gait, robot, *, triangle_margin: float = DEFAULT_TRIANGLE_MARGIN) -> None:
    """Raise `ValueError` naming the problem unless `gait` is valid for `robot` at every `tau`.

    Checks: finite coefficients; positive mean sides; no two sphere centres closer than `2R`;
    the triangle inequalities with margin `triangle_margin * (kbar + lbar + mbar)`; for the
    `"oseen"` and `"oseen-linear"` models a positive definite hydrodynamic matrix (sampled).
    Certified for every `tau` by `certified_minimum`. Works on batched gaits (the message
    names the first offending batch index).
    """
    mean = np.asarray(gait.mean, dtype=np.float64)
    cos = np.asarray(gait.cos, dtype=np.float64)
    sin = np.asarray(gait.sin, dtype=np.float64)
    radius = float(np.asarray(robot.radius))
    batch = mean.shape[:-1]
    h = cos.shape[-1]
    mean, cos, sin = mean.reshape(-1, 3), cos.reshape(-1, 3, h), sin.reshape(-1, 3, h)
    for name, arr in (("mean", mean), ("cos", cos), ("sin", sin)):
        bad = ~np.isfinite(arr).reshape(arr.shape[0], -1).all(axis=-1)
        if bad.any():
            raise ValueError(f"{_where(np.argmax(bad), batch)}: non-finite value in gait.{name}")
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"robot.radius must be positive and finite, got {radius}")
    bad = ~(mean > 0).all(axis=-1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{_where(i, batch)}: mean sides must be positive, got {mean[i]}")
    for start in range(0, mean.shape[0], _CHUNK):
        sl = slice(start, start + _CHUNK)
        _validate_chunk(mean[sl], cos[sl], sin[sl], radius, robot.model, triangle_margin, batch, start)


def _validate_chunk(mean, cos, sin, radius, model, margin, batch, offset):
    # Contact: side_i - 2R >= 0.
    for i in range(3):
        ok, mn, tau = certified_minimum(mean[:, i], cos[:, i], sin[:, i], threshold=2 * radius)
        if not ok.all():
            j = int(np.argmin(ok))
            raise ValueError(
                f"{_where(offset + j, batch)}: spheres overlap: side {SPHERES[i]} reaches "
                f"{mn[j]:.6g} < 2R = {2 * radius:.6g} near tau = {tau[j]:.4f}"
            )
    # Triangle inequality with margin: s_j + s_k - s_i >= margin * perimeter.
    perim = mean.sum(axis=-1)
    for i in range(3):
        sign = np.ones(3)
        sign[i] = -1.0
        const = mean @ sign - margin * perim
        ok, mn, tau = certified_minimum(const, np.einsum("i,bih->bh", sign, cos),
                                        np.einsum("i,bih->bh", sign, sin))
        if not ok.all():
            j = int(np.argmin(ok))
            others = [SPHERES[o].split()[0] for o in range(3) if o != i]
            raise ValueError(
                f"{_where(offset + j, batch)}: not a valid triangle: "
                f"{others[0]} + {others[1]} - {SPHERES[i].split()[0]} reaches "
                f"{mn[j] + margin * perim[j]:.6g}, below the margin "
                f"{margin * perim[j]:.3g} (= {margin:g} x mean perimeter) near tau = {tau[j]:.4f}"
            )
    if model in ("oseen", "oseen-linear"):
        _check_definite(mean, cos, sin, radius, model, batch, offset)


def _check_definite(mean, cos, sin, radius, model, batch, offset):
    from ._geometry import body_positions  # local: keeps validation import-light

    h = cos.shape[-1]
    tau, c, s = _grid(h, max(256, 32 * h))
    sides = mean[:, None, :] + np.einsum("nh,bih->bni", c, cos) + np.einsum("nh,bih->bni", s, sin)
    mat = np.asarray(interaction_matrix(body_positions(sides), radius, model))
    lam = np.linalg.eigvalsh(mat).min(axis=-1)
    bad = ~(lam > 1e-12).all(axis=-1)
    if bad.any():
        j = int(np.argmax(bad))
        n = int(np.argmin(lam[j]))
        kind = "resistance" if model == "oseen-linear" else "mobility"
        raise ValueError(
            f"{_where(offset + j, batch)}: the {model!r} {kind} matrix is not positive definite "
            f"(smallest eigenvalue {lam[j, n]:.3g}) near tau = {tau[n]:.4f}: spheres too close "
            f"for this model; use model='rpy' or a smaller radius"
        )
