"""Triangle geometry: sphere centres in the body frame from the sides `(k, l, m)`.

Conventions (`CONVENTIONS.md`, the seed's eqs. abc, abc-units): `k = |x1 - x3|`,
`l = |x2 - x1|`, `m = |x3 - x2|`; the triangle 1 -> 2 -> 3 turns left; the body frame has
its origin at the centroid and its x-axis from the centroid to sphere 1, so that sphere 1
sits at `(a, 0)` with `a` the seed's centroid-vertex distance, `9 a^2 = 2k^2 + 2l^2 - m^2`
(eq. klmabc).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from .._typing import Array, Float, Positions, Sides
from ._linalg import reciprocal
from .. import _checks as checks
from .._precision import as_float64
from ._shapes import broadcast_batches, check_geometry


def body_components(k, l, m):
    """Body-frame centres as six arrays `(x1, y1, x2, y2, x3, y3)` of the sides' shape.

    Construction: put sphere 1 at the origin and sphere 2 on the positive x-axis at distance
    `l`; sphere 3 lies to the left of 1 -> 2 (counter-clockwise labelling) at height
    `y3 = 2*area/l`; the centroid-to-sphere-1 vector is then `a = -(l + x3, y3)/3`, and
    rotating it onto the positive x-axis gives the body frame. Component form (no stacking)
    keeps the hot path a single fused elementwise kernel.
    """
    # `1 / l` once (the solve's pair laws divide by the sides too, and XLA shares it):
    # divisions are the costliest of the kernel's elementwise operations.
    half_inv_l = 0.5 * reciprocal(l)
    x3 = (l * l + k * k - m * m) * half_inv_l
    # Clamped at 0: a flat (collinear) shape has Heron's product 0, which rounding can
    # make slightly negative. (Proper triangles are unchanged; improper ones are refused
    # by validation and the run-time guard, which test the sides, not this product.)
    y3 = jnp.sqrt(jnp.maximum((k + l + m) * (-k + l + m) * (k - l + m) * (k + l - m), 0.0)) * half_inv_l
    a = jnp.sqrt(2.0 * (k * k + l * l) - m * m) * (1.0 / 3.0)
    inv = reciprocal(a) * (1.0 / 3.0)  # `1 / a` shared with the solve's `Omega = (u_1y - V_y) / a`
    ca, sa = -(l + x3) * inv, -y3 * inv  # direction of a in the construction frame
    return (a, jnp.zeros_like(a), a + l * ca, -l * sa, a + ca * x3 + sa * y3, ca * y3 - sa * x3)


def collinear_components(l, m):
    """Body-frame centres of the collinear robot (`k = l + m`, sphere 2 between 1 and 3) as
    six arrays: `(a, 0), (a - l, 0), (a - l - m, 0)` with `a = (2l + m)/3`, the flat limit of
    `body_components`, exact (no Heron product)."""
    a = (2.0 * l + m) * (1.0 / 3.0)
    z = jnp.zeros_like(a)
    return (a, z, a - l, z, a - l - m, z)


def body_positions(sides: Sides, collinear: bool = False) -> Positions:
    """Sphere centres `rho` in the body frame, shape `(..., 3, 2)` (see `body_components`;
    `collinear=True`: `collinear_components`, the gait's `k` not read). Sides that are not
    `(..., 3)`, and eagerly sides that are not a triangle (`_shapes.check_geometry`), are a
    `ValueError`."""
    sides = check_geometry(sides, "body_positions", collinear)
    return _body_positions(sides, collinear)


# Jitted: called eagerly (figures, the robot drawn at a pose) it is one program, not one per
# operation; inside other programs it is inlined.
@functools.partial(jax.jit, static_argnames="collinear")
def _body_positions(sides: Sides, collinear: bool = False) -> Positions:
    if collinear:
        c = collinear_components(sides[..., 1], sides[..., 2])
    else:
        c = body_components(sides[..., 0], sides[..., 1], sides[..., 2])
    return jnp.stack([jnp.stack(c[0:2], -1), jnp.stack(c[2:4], -1), jnp.stack(c[4:6], -1)], -2)


def body_positions_and_velocities(sides: Sides, rates: Sides) -> tuple[Positions, Positions]:
    """Body-frame centres and their velocities `d rho / d tau` for side rates `rates`."""
    return jax.jvp(body_positions, (sides,), (rates,))


def lab_positions(sides: Sides, pose: Float[Array, "... 3"], collinear: bool = False) -> Positions:
    """Lab-frame sphere centres `x_nu = X + Rot(theta) rho_nu` for pose `(X, Y, theta)`
    (sides checked as for `body_positions`, the pose's shape `(..., 3)`)."""
    sides = check_geometry(sides, "lab_positions", collinear)
    pose = as_float64(pose, "lab_positions: pose")
    shape = tuple(jnp.shape(pose))
    if len(shape) < 1 or shape[-1] != 3:
        raise ValueError(f"lab_positions: pose must have shape (..., 3) (X, Y, theta), got {shape}")
    broadcast_batches("lab_positions", sides=(sides, 1), pose=(pose, 1))
    checks.values("lab_positions", None, pose=pose)  # when concrete
    return _lab_positions(sides, pose, collinear)


@functools.partial(jax.jit, static_argnames="collinear")
def _lab_positions(sides: Sides, pose: Float[Array, "... 3"], collinear: bool = False) -> Positions:
    rho = _body_positions(sides, collinear)
    c, s = jnp.cos(pose[..., 2])[..., None], jnp.sin(pose[..., 2])[..., None]
    x = pose[..., 0:1] + c * rho[..., 0] - s * rho[..., 1]
    y = pose[..., 1:2] + s * rho[..., 0] + c * rho[..., 1]
    return jnp.stack([x, y], axis=-1)
