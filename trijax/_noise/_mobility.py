"""Thermal noise of the robot: the rigid-body mobility of the assembly and `kT`.

**Rigid-body mobility.** At each instant the robot is a rigid assembly of its current
shape: the rods (the actuators) absorb every force that would change the shape, so thermal
agitation moves only the three rigid-body coordinates `g = (X, Y, theta)`. The fluid's
random forces on the spheres `f_B` have covariance `2 kT R dt` (fluctuation-dissipation for
the spheres, `R` the 6x6 planar resistance of the force-only, torque-free spheres of the
robot's `HydroModel`, `R = M^-1` for the mobility laws). With `K` the 6x3 matrix of rigid
motions about a body point (columns: unit `V_x`, unit `V_y`, unit `Omega`, i.e. sphere
velocities `(1, 0)`, `(0, 1)` and `J rho_nu`), the balance of total force and torque
`K^T (-R (K xi + rho_dot) + f_B) = 0` gives

    xi = xi_det(q, q_dot) + M_b K^T f_B,     M_b(q) = (K^T R K)^-1,

with `xi_det` the deterministic twist of `trijax.solve_shape` (the seed's eqs. sum-forces,
sum-torques) and a noise of covariance `M_b K^T (2 kT R) K M_b = 2 kT M_b`: the body-frame
rigid mobility `M_b` of the assembly, a function of the shape alone. In the seed's units a
lone sphere has unit mobility, so `kT` is measured in `6 pi eta R L^2 omega`
(`Units.kT_dimensionless`) and `kT M_b` is a diffusion tensor in `L^2 omega` (translation)
and `omega` (rotation).

**Reference point.** About the body point `p` (body coordinates from the centroid) the
twist is `xi_p = A_p xi`, `A_p = [[I, J p], [0, 1]]` (`v_p = v + Omega J p`), so
`M_p = A_p M_b A_p^T`; its translation-rotation block is `c_p = c + M_thth J p`. It
vanishes at the **centre of mobility** `p* = J c / M_thth`, where rotational noise moves no
point of the body on average. The centroid is the centre of mobility only for symmetric
shapes (or with no hydrodynamic interactions, where every sphere has the same drag).

**Planar.** For spheres in a plane, in-plane forces give in-plane velocities (the 3D
mobility is even under `z -> -z`), so `M_b` is exactly the in-plane block of the 3D rigid
mobility and the planar robot is the 3D one with its out-of-plane motion held by a
constraint that does no in-plane work.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core._geometry import body_positions
from .._core._fusion import in_pairs
from .._core._linalg import solve_sym3
from .._core._models import SIDE_ENDS, resistance_matrix
from .._core._shapes import check_sides
from .._core._solve import _Shape
from .._core._units import ROOM_TEMPERATURE, WATER_20C, Units
from .._precision import as_float64
from .._typing import Array, Float, Sides


def _dot(p, q):
    return p[0] * q[0] + p[1] * q[1]


def _cross(p, q):
    return p[0] * q[1] - p[1] * q[0]


def _sym3_inverse(a):
    """Inverse of a symmetric positive definite 3x3 (nested tuples) by three LDL^T solves."""
    cols = [solve_sym3(a, tuple(1.0 if i == j else 0.0 for i in range(3))) for j in range(3)]
    return [[cols[j][i] for j in range(3)] for i in range(3)]


def rigid_mobility_components(sides, robot):
    """Component form of `rigid_mobility` about the centroid: `sides` a 3-tuple of arrays;
    returns a symmetric 3x3 nested list of arrays of their shape (no batched LAPACK call:
    XLA fuses it into one elementwise kernel, as the twist solve).

    Mobility laws: a generalised force `F` on the body is the sphere forces `f = L^T F`
    (`L = (K^T K)^-1 K^T`, `K^T K = diag(3, 3, sum |rho|^2)` about the centroid) plus rod
    tensions `N T` that keep the assembly rigid, `N^T M (L^T F + N T) = 0`; the twist is
    `L M (L^T F + N T)`. Resistance laws: `(K^T R K)^-1` directly.

    Free-spin spheres only (`Robot(spin="free")`): the thermal noise of spheres glued to
    the body or to rods would need the rotational blocks here too, which this module does
    not implement; other spin modes raise a `ValueError`."""
    if robot.collinear:
        raise ValueError("the thermal-noise module supports triangular robots only, not Robot(collinear=True)")
    if robot.spin.constrained:
        raise ValueError(f"the thermal-noise module supports free-spin spheres only (Robot(spin='free')), "
                         f"got spin={robot.spin.name!r}")
    shape = _Shape(tuple(sides), robot.radius, robot.model)
    rho = shape.rho
    inertia = sum(_dot(r, r) for r in rho)
    one, zero = jnp.ones_like(rho[0][0]), jnp.zeros_like(rho[0][0])

    def lift(field):  # L: a velocity field on the spheres -> body twist (exact on rigid fields)
        return (sum(u[0] for u in field) / 3.0, sum(u[1] for u in field) / 3.0,
                sum(_cross(r, u) for r, u in zip(rho, field)) / inertia)

    if robot.model.resistance:
        basis = [[(one, zero)] * 3, [(zero, one)] * 3, [(-r[1], r[0]) for r in rho]]
        kt = lambda f: (sum(x[0] for x in f), sum(x[1] for x in f), sum(_cross(r, x) for r, x in zip(rho, f)))  # noqa: E731
        res = [kt(shape.couple(col, -1.0)) for col in basis]
        return _sym3_inverse([[res[j][i] for j in range(3)] for i in range(3)])

    def tension_field(t):  # N T: +T_s e_s on the head, -T_s e_s on the tail of side s
        f = [[zero, zero] for _ in range(3)]
        for s, (tail, head) in enumerate(SIDE_ENDS):
            for node, sign in ((head, 1.0), (tail, -1.0)):
                f[node][0] = f[node][0] + sign * t[s] * shape.e[s][0]
                f[node][1] = f[node][1] + sign * t[s] * shape.e[s][1]
        return [tuple(x) for x in f]

    def side_rates(u):  # N^T u
        return tuple(_dot(shape.e[s], (u[h][0] - u[t][0], u[h][1] - u[t][1])) for s, (t, h) in enumerate(SIDE_ENDS))

    units = [tuple(1.0 if i == j else 0.0 for i in range(3)) for j in range(3)]
    ntmn = [side_rates(shape.couple(tension_field(e), 1.0)) for e in units]  # columns of N^T M N
    ntmn = [[ntmn[j][i] for j in range(3)] for i in range(3)]
    forces = [[(1.0 / 3.0 * one, zero)] * 3, [(zero, 1.0 / 3.0 * one)] * 3,
              [(-r[1] / inertia, r[0] / inertia) for r in rho]]  # L^T e_a
    cols = []
    for f in forces:
        u = shape.couple(f, 1.0)
        t = solve_sym3(ntmn, tuple(-x for x in side_rates(u)))
        ut = shape.couple(tension_field(t), 1.0)
        cols.append(lift([(a[0] + b[0], a[1] + b[1]) for a, b in zip(u, ut)]))
    m = [[cols[j][i] for j in range(3)] for i in range(3)]
    return [[0.5 * (m[i][j] + m[j][i]) for j in range(3)] for i in range(3)]


def cholesky3(a):
    """Lower Cholesky factor of a symmetric positive definite 3x3 (nested lists)."""
    l00 = jnp.sqrt(a[0][0])
    l10, l20 = a[1][0] / l00, a[2][0] / l00
    l11 = jnp.sqrt(a[1][1] - l10 * l10)
    l21 = (a[2][1] - l20 * l10) / l11
    l22 = jnp.sqrt(a[2][2] - l20 * l20 - l21 * l21)
    z = jnp.zeros_like(l00)
    return [[l00, z, z], [l10, l11, z], [l20, l21, l22]]


def shift_components(m, point):
    """`A_p M A_p^T` in component form, `point` a pair of arrays."""
    px, py = point
    a = [[1.0, 0.0, -py], [0.0, 1.0, px], [0.0, 0.0, 1.0]]
    am = [[sum(a[i][k] * m[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return [[sum(am[i][k] * a[j][k] for k in range(3)) for j in range(3)] for i in range(3)]


def rigid_motions(rho) -> Float[Array, "... 6 3"]:
    """`K`: sphere velocities `(x1, y1, x2, y2, x3, y3)` of the unit twists about the body
    origin, for body-frame centres `rho` (`(..., 3, 2)`)."""
    one, zero = jnp.ones_like(rho[..., 0, 0]), jnp.zeros_like(rho[..., 0, 0])
    cols = []
    for nu in range(3):
        cols.append(jnp.stack([one, zero, -rho[..., nu, 1]], axis=-1))  # x-velocity of sphere nu
        cols.append(jnp.stack([zero, one, rho[..., nu, 0]], axis=-1))  # y-velocity
    return jnp.stack(cols, axis=-2)


def rigid_mobility(sides: Sides, robot, point=None, *, validate: bool = True) -> Float[Array, "... 3 3"]:
    """Body-frame 3x3 rigid-body mobility `M_b = (K^T R K)^-1` of the assembly at shape
    `sides` (`(..., 3)`), about the centroid or, with `point` (`(..., 2)`, body coordinates
    from the centroid), about that body point: `A_p M_b A_p^T` (module docstring).

    Twists `(V_x, V_y, Omega)` per generalised force `(F_x, F_y, torque)`, in units of
    `1/(6 pi eta R)` and `1/(6 pi eta R L^2)`. Jittable, vmappable and differentiable
    (`rigid_mobility_components`; `rigid_mobility_dense` is the dense route). `validate`:
    called eagerly, check the shapes first (`_core/_shapes.py`)."""
    sides = check_sides(sides, robot, "rigid_mobility", values=validate)
    if point is not None:
        point = as_float64(point, "rigid_mobility: point")
        if jnp.ndim(point) < 1 or jnp.shape(point)[-1] != 2:
            raise ValueError(f"rigid_mobility: point must have shape (..., 2) (body x, y), got {jnp.shape(point)}")
        if validate:
            checks.values("rigid_mobility", None, point=point)  # when concrete
    k = tuple(sides[..., i] for i in range(3))
    m = rigid_mobility_components(k, robot)
    # Its six entries two per kernel (`in_pairs`). Stacked as they came, XLA fused the
    # stacking with all nine entries' solves into one kernel, which ran far slower inside
    # the per-period kernel's chunks (README, "Thermal noise").
    m00, m01, m02, m11, m12, m22 = in_pairs([m[0][0], m[0][1], m[0][2], m[1][1], m[1][2], m[2][2]], k[0] / k[0])
    rows = [[m00, m01, m02], [m01, m11, m12], [m02, m12, m22]]
    m = jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)
    return m if point is None else shift_mobility(m, point)


def rigid_mobility_dense(sides: Sides, robot) -> Float[Array, "... 3 3"]:
    """`(K^T R K)^-1` from the dense 6x6 resistance `trijax.resistance_matrix` (an
    independent route, for checks)."""
    rho = body_positions(sides)
    res = resistance_matrix(rho, robot)
    k = rigid_motions(rho)
    return jnp.linalg.inv(jnp.swapaxes(k, -1, -2) @ res @ k)


def transport(point) -> Float[Array, "... 3 3"]:
    """`A_p = [[I, J p], [0, 1]]`: a twist about the body origin as a twist about `point`."""
    p = jnp.asarray(point, jnp.float64)
    one, zero = jnp.ones_like(p[..., 0]), jnp.zeros_like(p[..., 0])
    return jnp.stack(
        [jnp.stack([one, zero, -p[..., 1]], -1), jnp.stack([zero, one, p[..., 0]], -1), jnp.stack([zero, zero, one], -1)],
        axis=-2,
    )


def shift_mobility(m, point):
    """`A_p M A_p^T`: a (body-frame) mobility or covariance about the origin moved to `point`."""
    a = transport(point)
    return a @ m @ jnp.swapaxes(a, -1, -2)


def centre_of_mobility(m) -> Float[Array, "... 2"]:
    """The point `p* = J c / M_thth` about which the mobility (or covariance) `m` has no
    translation-rotation coupling (`c = m[:2, 2]`). `m` is `(..., 3, 3)`; called eagerly,
    finite with `M_thth > 0` (a mobility or covariance has it)."""
    m = jnp.asarray(m, jnp.float64)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"centre_of_mobility: m must have shape (..., 3, 3), got {m.shape}")
    if not isinstance(m, jax.core.Tracer):
        v = np.asarray(m)
        if not (np.isfinite(v).all() and (v[..., 2, 2] > 0).all()):
            raise ValueError("centre_of_mobility: m must be finite with a positive rotational entry m[2, 2]")
    return _centre_of_mobility(m)


@jax.jit  # called eagerly: one program, not one per operation
def _centre_of_mobility(m):
    c = m[..., :2, 2]
    return jnp.stack([-c[..., 1], c[..., 0]], axis=-1) / m[..., 2, 2][..., None]


def thermal_energy(robot, *, length: float, omega: float, gait=None, viscosity: float = WATER_20C,
                   temperature: float = ROOM_TEMPERATURE) -> float:
    """`kT / (6 pi eta R L^2 omega)`: thermal energy in the robot's units for a robot of
    mean side `length` [m] stroking at `omega` [1/s] (`Units.kT_dimensionless`; the radius
    follows from `robot.radius` in units of the gait's `L`, default water at 20 C)."""
    return Units.of(robot, length=length, omega=omega, gait=gait, viscosity=viscosity,
                    temperature=temperature).kT_dimensionless
