"""Closed-form optimal strokes at small amplitude: `optimal_stroke`.

At second order in the amplitude, a first harmonic `(c, s)` has mean twist
`xi_bar = (1/2) sum_ij F_ji <q~_j q~_i,tau>` and power `<P> = (c^T G c + s^T G s)/2`
(`trijax.small_amplitude`); harmonic `n` gives `n` times the twist for `n^2` times the
power. The optimum is therefore an ellipse in shape space found from a small eigenproblem
(`optimal_stroke`).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._compile import RUN_ONCE_CPU, stored_jit
from .._core._gait import Gait
from .._core._robot import Robot
from .._core._validate import validate as validate_gait
from .._precision import as_float64
from .._typing import Array, Float
from ._small_amplitude import _connection, prediction

# The objectives `optimal_stroke` solves in closed form.
STROKE_OBJECTIVES = ("speed", "speed-zero-rotation", "rotation", "pure-rotation")


class OptimalStroke(eqx.Module):
    """A small-amplitude optimal stroke: a single-harmonic ellipse in shape space.

    `value` is the optimal ratio (`|V_bar| / <P>` for the speed objectives, `|Omega| / <P>`
    for the rotation ones), amplitude-independent at second order; `gait` realises it at
    peak relative side amplitude `amplitude`; `twist` and `mean_power` are the theory's
    predictions for that gait."""

    gait: Gait
    value: Float[Array, ""]
    twist: Float[Array, "3"]
    mean_power: Float[Array, ""]
    objective: str = eqx.field(static=True)


def _axial(m):
    """Axial vector `a` of an antisymmetric `M` (`M_ij = eps_ijk a_k`): `c^T M s = a . (c x s)`."""
    return jnp.stack([m[..., 1, 2], m[..., 2, 0], m[..., 0, 1]], axis=-1)


def optimal_stroke(mean, robot: Robot, objective: str = "speed", amplitude: float = 0.01,
                   direction=None) -> OptimalStroke:
    """The stroke of maximal speed (or rotation) per unit mean power at small amplitude.

    With `G = L L^T` and whitened coefficients `c' = L^T c`, `s' = L^T s`, a first harmonic
    has `<P> = (|c'|^2 + |s'|^2)/2` and mean twist `xi_x = (1/2) m_x . (c' x s')`, where
    `m_x` is the axial vector of `L^-1 F_x L^-T`. Higher harmonics `n` give `n` times the
    twist for `n^2` times the power, so the optimum is a first harmonic with `c' _|_ s'`,
    `|c'| = |s'|` (an ellipse in shape space) and the unit normal `u = c' x s' / |c' x s'|`
    solving a small eigenproblem:

    - `"speed"`: maximise `|(m_x . u, m_y . u)|`: top singular vector of `[m_x m_y]`
      (or, with `direction` an angle in radians counter-clockwise from the body x-axis, the
      convention of `Problem("speed-along", direction=...)` and `--direction`, and
      `e = (cos direction, sin direction)`, `u ~ e_x m_x + e_y m_y`; when the top singular
      value is double, as for the equilateral triangle, every direction is optimal and the
      one along the body x-axis is returned);
    - `"speed-zero-rotation"`: the same restricted to `u _|_ m_Omega`;
    - `"rotation"`: `u ~ m_Omega`;
    - `"pure-rotation"`: `u ~ m_x x m_y` (no translation).

    Returns the gait at peak relative side amplitude `amplitude` and the optimal ratio.
    """
    if objective not in STROKE_OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {STROKE_OBJECTIVES}")
    if not isinstance(robot, Robot):
        raise ValueError(f"robot must be a trijax.Robot, got {type(robot).__name__}")
    mean = as_float64(mean, "mean")
    if mean.shape != (3,):
        raise ValueError(f"mean must be the three mean sides, got shape {mean.shape}")
    # The mean triangle itself must be a valid shape (finite, positive, no overlap, a
    # triangle with margin): the stroke is an ellipse about it.
    validate_gait(Gait(mean, jnp.zeros((3, 1))), robot)
    checks.number("amplitude", amplitude, "(0, 1)", hint="peak relative side amplitude")
    amp = as_float64(amplitude, "amplitude")
    d = None
    if direction is not None:
        d = as_float64(direction, "direction")
        if d.shape != ():
            raise ValueError("direction is an angle in radians (body frame, counter-clockwise from "
                             f"the body x-axis), a scalar; got shape {d.shape}")
        if not np.isfinite(float(d)):
            raise ValueError(f"direction must be finite, got {float(d)}")
        d = jnp.stack([jnp.cos(d), jnp.sin(d)])
    # The connection (the costly part to compile) is one kernel for every objective.
    conn = _connection(mean, robot)  # the mean is validated above
    stroke = _optimal_stroke(conn, mean, robot, amp, d, objective)
    try:
        validate_gait(stroke.gait, robot)
    except ValueError as e:
        raise ValueError(f"the optimal stroke at amplitude {float(amp):g} is not a valid gait ({e}); use a smaller "
                         f"amplitude") from None
    return stroke


# A few small linear-algebra operations, run once per stroke: compiled quickly.
@stored_jit(static_argnames=("objective",), cpu_options=RUN_ONCE_CPU)
def _optimal_stroke(conn, mean, robot, amplitude, direction, objective):
    chol = jnp.linalg.cholesky(conn.G)
    inv = jnp.linalg.inv(chol)
    m = _axial(jnp.einsum("ab,xbc,dc->xad", inv, conn.F, inv))  # (twist, 3)
    mv = m[:2].T  # (3, 2): columns m_x, m_y
    if objective in ("speed", "speed-zero-rotation"):
        if objective == "speed-zero-rotation":
            n_om = m[2] / jnp.linalg.norm(m[2])
            mv = mv - jnp.outer(n_om, n_om @ mv)
        u_svd, sv, _ = jnp.linalg.svd(mv, full_matrices=False)
        # A double singular value (the equilateral triangle: every swimming direction is
        # equally good) leaves the optimum a ring; pick the member swimming along the
        # body x-axis so that the result does not depend on rounding.
        e = jnp.array([1.0, 0.0]) if direction is None else direction / jnp.linalg.norm(direction)
        along = mv @ e
        ring = sv[1] >= (1.0 - 1e-8) * sv[0]
        u = along if direction is not None else jnp.where(ring, along, u_svd[:, 0])
    elif objective == "rotation":
        u = m[2]
    else:
        u = jnp.cross(m[0], m[1])
    u = u / jnp.linalg.norm(u)
    if objective in ("rotation", "pure-rotation"):
        u = u * jnp.sign(m[2] @ u)  # turn counter-clockwise
    else:
        # Deterministic sign: swim along +e (a given direction, or +x on a ring); otherwise
        # with a positive x-velocity.
        v = mv.T @ u
        ref = v @ e if direction is not None else jnp.where(ring, v @ e, v[0])
        u = u * jnp.where(ref < 0, -1.0, 1.0)
    # An orthonormal pair (c', s') with c' x s' = u, then back to shape coordinates.
    trial = jnp.eye(3)[jnp.argmin(jnp.abs(u))]
    cw = jnp.cross(u, trial)
    cw = cw / jnp.linalg.norm(cw)
    sw = jnp.cross(u, cw)
    c = jnp.linalg.solve(chol.T, cw)
    s = jnp.linalg.solve(chol.T, sw)
    scale = amplitude / jnp.max(jnp.hypot(c, s) / mean)
    gait = Gait(mean, (scale * c)[:, None], (scale * s)[:, None])
    # Unguarded: `optimal_stroke` certifies the gait over its whole period afterwards, and
    # the guard's node check, a lax.cond over the nodes, would only add to this program.
    pred = prediction(gait, conn)
    value = (jnp.abs(pred.omega) if objective in ("rotation", "pure-rotation") else pred.speed) / pred.mean_power
    return OptimalStroke(gait=gait, value=value, twist=pred.twist, mean_power=pred.mean_power, objective=objective)


