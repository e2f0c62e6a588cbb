"""The force- and torque-free constraint solve (the seed's eqs. sum-forces, sum-torques).

Given the shape (sides `q = (k, l, m)`, hence body-frame centres `rho`) and the shape rate
`q_dot`, find the body twist `xi = (V_x, V_y, Omega)` such that the sphere velocities
`u_nu = V + Omega J rho_nu + rho_dot_nu` (body frame) carry zero total force and torque.

**Mobility laws** (`Stokes`, `Oseen`, `RPY`; `u = M f`, `f = -F` the forces on the
fluid). On three non-collinear points the force- and torque-free force systems are exactly
the rod tensions, `f = N T` (`+T_s e_s` on the head and `-T_s e_s` on the tail of side `s`,
`e_s` its unit vector). `N^T u` is the vector of side rates and `N^T` annihilates rigid
motions, so

    (N^T M N) T = q_dot,        P = f . u = T . q_dot,

a 3x3 SPD system whose inverse is the dissipation metric `G(q)` of shape space. With pair
blocks `B_s = alpha_s I + beta_s e_s e_s^T` (see `_models`), `d_s = alpha_s + beta_s` and the
cosines `x_st = e_s . e_t`, the entries are (for sides `s != t`, third side `u`)

    (N^T M N)_ss = 2 (1 - d_s),
    (N^T M N)_st = x_st (d_s + d_t - alpha_u - 1) - beta_u x_us x_ut.

Then `u = M f` gives the twist without differentiating the geometry: the centroid is the
body origin, so `V = (u_1 + u_2 + u_3)/3`, and sphere 1 stays on the body x-axis, so its
body velocity has no y-part and `Omega = (u_1y - V_y) / a` (`a = rho_1x`).

**Sphere spin** (`Robot(spin=...)`, `trijax._core._spin`). With `"free"` spheres the
solve above is the whole problem: the torques vanish, and each sphere spins at the rate the
flow gives it, `w_nu = sum_mu c_rt (f_mu x n)` (`_models`, "Rotational blocks"), which is
reported but needs no solve. With prescribed sphere rates, `w_nu = Omega + w_nu^rel`
(`w^rel = 0` for `"body"`, the mean of the three sides' body-frame angle rates for
`BodySpin(frame="mean")`, the body-frame angle rate of the chosen rod for `"rod"`), the
generalised forces `F = (f, t)` on the fluid (forces and `z`-torques) and velocities
`U = (u, w)` obey the 9x9 grand mobility `U = M F`, the rigid-motion constraint
`U = K xi + U_s` (`K` the 9x3 rigid-motion matrix, its rotation rows `(0, 0, 1)`;
`U_s = (rho_dot, w^rel)`) and the balances `K^T F = 0`: total force and total torque
`sum_nu (rho_nu x f_nu + t_nu) = 0`. The balanced `F` form a 6-dimensional space with basis
`Q`: the three rod tensions (as above) and, for each sphere `nu`, a unit torque on it held by
the force couple `+-J d / |d|^2` on the two ends of the opposite side `d` (their moment is
`-1`). Since `Q^T K = 0`, projecting `M Q c = K xi + U_s` on `Q` gives the 6x6 SPD system

    (Q^T M Q) c = Q^T U_s,   Q^T U_s = (q_dot,  w^rel_nu - phi_dot_opp(nu)),

(`phi_dot_s` the body-frame angle rate of side `s`), then `U = M Q c` gives the twist as
above, `V = <u>`, `Omega = <w - w^rel>`, and the power `P = f . u + t . w = c . Q^T U_s`.
With `t = 0` this is the free solve again, so `"free"` is exactly the code above.

**Collinear robot** (`Robot(collinear=True)`, `k = l + m`). The spheres sit on the body
x-axis at `rho = (a, a - l, a - l - m)`, `a = (2l + m)/3` (the flat limit of the triangle's
body frame). Axial forces on collinear points give axial velocities only and, through the
rotlet `f x n = 0`, no spin, so the perpendicular and rotational problem is undriven: by the
mirror symmetry `y -> -y`, `V_y = Omega = 0` and the sphere torques vanish in every spin
mode. Along the axis, the force-free forces are the two arm tensions,
`f = (T_l, T_m - T_l, -T_m)`, and with the 3x3 axial mobility `M_ij = delta_ij + d(r_ij)`
(`d = alpha + beta`, `_models`), `(N^T M N) T = (l_dot, m_dot)` is 2x2 and
`V_x = <u> = <M f>`, `P = T . (l_dot, m_dot)`. The resistance law solves
`1^T R (V 1 + rho_dot) = 0`. The gait's `k` is not read.

**Resistance law** (`OseenLinear`, `F = -R u` with `R = I - B` as printed in the
seed): `K^T R (K xi + rho_dot) = 0`, `K` the 6x3 rigid-motion matrix, again 3x3; here
`rho_dot` comes from forward-mode differentiation of the geometry.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._geometry import body_components
from ._models import SIDE_ENDS
from ._linalg import reciprocal, solve_spd, solve_sym3
from ._shapes import broadcast_batches, check_rates, check_sides
from .._typing import Array, Float, Positions, Sides, Twist


class Solution(eqx.Module):
    """Instantaneous solution: body twist, forces and torques on the spheres (body frame),
    power, sphere velocities and spins."""

    twist: Twist  # (..., 3): V_x, V_y, Omega (body frame)
    forces: Positions  # (..., 3, 2): fluid force F_nu on each sphere, body frame
    power: Float[Array, "..."]  # P = -sum (F . u + T w) >= 0
    velocities: Positions  # (..., 3, 2): sphere velocities u_nu in the body frame
    torques: Float[Array, "... 3"]  # fluid z-torque T_nu on each sphere (0 for free spheres)
    spins: Float[Array, "... 3"]  # sphere angular velocities w_nu (lab = body rate)


def _dot(p, q):
    return p[0] * q[0] + p[1] * q[1]


def _cross(p, q):
    return p[0] * q[1] - p[1] * q[0]


class _Shape:
    """Body-frame centres, unit side vectors and pair coefficients (component form)."""

    def __init__(self, sides, radius, model):
        c = body_components(*sides)
        self.rho = [(c[0], c[1]), (c[2], c[3]), (c[4], c[5])]
        self.e, self.ab = [], []
        for s, (tail, head) in enumerate(SIDE_ENDS):
            inv = reciprocal(sides[s])
            h, t = self.rho[head], self.rho[tail]
            self.e.append(((h[0] - t[0]) * inv, (h[1] - t[1]) * inv))
            self.ab.append(model.pair(sides[s], radius))
        self.model, self.radius, self.sides = model, radius, sides

    def block(self, s, v):
        """`B_s v` for the pair block of side `s`."""
        alpha, beta = self.ab[s]
        c = beta * _dot(self.e[s], v)
        return alpha * v[0] + c * self.e[s][0], alpha * v[1] + c * self.e[s][1]

    def couple(self, v, sign):
        """`v_nu + sign * sum_mu B_(nu mu) v_mu` for a field `v` on the three spheres."""
        out = [list(vi) for vi in v]
        for s, (tail, head) in enumerate(SIDE_ENDS):
            for i, j in ((tail, head), (head, tail)):
                b = self.block(s, v[j])
                out[i][0] = out[i][0] + sign * b[0]
                out[i][1] = out[i][1] + sign * b[1]
        return [tuple(o) for o in out]


    def grand(self, f, t):
        """`(u, w) = M (f, t)` with the 9x9 grand mobility (`_models`, "Rotational
        blocks"); `t` may be `None` (no torques)."""
        u = [list(ui) for ui in self.couple(f, 1.0)]
        w = [None, None, None]
        if t is not None:
            c_self = self.model.rotation_blocks(self.sides[0], self.radius)[0]
            w = [c_self * ti for ti in t]
        for s, (tail, head) in enumerate(SIDE_ENDS):
            _, c_rt, c_rr = self.model.rotation_blocks(self.sides[s], self.radius)
            e = self.e[s]
            for i, j, sign in ((head, tail, 1.0), (tail, head, -1.0)):  # n = x_i - x_j, unit
                n = (sign * e[0], sign * e[1])
                wi = c_rt * _cross(f[j], n)
                if t is not None:
                    wi = wi + c_rr * t[j]
                    u[i][0] = u[i][0] - c_rt * t[j] * n[1]
                    u[i][1] = u[i][1] + c_rt * t[j] * n[0]
                w[i] = wi if w[i] is None else w[i] + wi
        return [tuple(ui) for ui in u], w


def _third(s, t):
    return 3 - s - t


def _mobility_twist(shape, rates):
    """The mobility law's twist and power from the shape (module docstring), and the
    intermediates `(S, T, f, u)` (`S = N^T M N`, lower triangle; `f = N T` the forces on the
    fluid; `u = M f`) that `_solve_mobility` and the adjoint (`_adjoint`) read."""
    e = shape.e
    g_inv = _tension_block(shape)
    tension = solve_sym3(g_inv, rates)
    f = [[0.0, 0.0] for _ in range(3)]
    for s, (tail, head) in enumerate(SIDE_ENDS):
        for node, sign in ((head, 1.0), (tail, -1.0)):
            f[node][0] = f[node][0] + sign * tension[s] * e[s][0]
            f[node][1] = f[node][1] + sign * tension[s] * e[s][1]
    f = [tuple(fi) for fi in f]
    u = shape.couple(f, 1.0)
    vx = (u[0][0] + u[1][0] + u[2][0]) * (1.0 / 3.0)  # a product: divisions are slow
    vy = (u[0][1] + u[1][1] + u[2][1]) * (1.0 / 3.0)
    omega = (u[0][1] - vy) * reciprocal(shape.rho[0][0])  # `1 / a` shared with the geometry's
    power = tension[0] * rates[0] + tension[1] * rates[1] + tension[2] * rates[2]
    return (vx, vy, omega, power), (g_inv, tension, f, u)


def _solve_mobility(shape, rates):
    (vx, vy, omega, power), (_, _, f, u) = _mobility_twist(shape, rates)
    forces = [(-fi[0], -fi[1]) for fi in f]
    spins = shape.grand(f, None)[1]  # free spheres: the rate the flow gives them
    zero = jnp.zeros_like(vx)
    return (vx, vy, omega), forces, power, u, (zero, zero, zero), tuple(spins)


def _tension_block(shape):
    """`N^T M N` in closed form (module docstring), lower triangle as nested lists."""
    e, ab = shape.e, shape.ab
    d = [a + b for a, b in ab]
    x = {(s, t): _dot(e[s], e[t]) for s in range(3) for t in range(3) if s < t}
    x.update({(t, s): v for (s, t), v in list(x.items())})
    g_inv = [[None] * 3 for _ in range(3)]
    for s in range(3):
        g_inv[s][s] = 2.0 * (1.0 - d[s])
        for t in range(s):
            u = _third(s, t)
            alpha_u, beta_u = ab[u]
            g_inv[s][t] = x[s, t] * (d[s] + d[t] - alpha_u - 1.0) - beta_u * x[u, s] * x[u, t]
    return g_inv


def _side_angle_rates(sides, rates):
    """Body-frame angle rates `phi_dot_s = theta_dot_s - alpha_dot` of the sides `(k, l, m)`,
    in closed form from `body_components`' construction (sphere 1 at 0, sphere 2 at `(l, 0)`,
    sphere 3 at `(x3, y3)`; `theta_s` the construction-frame angles of the side vectors,
    `alpha` that of the body axis `-(l + x3, y3)`; `d/dtau angle(d) = (d x d_dot)/|d|^2`).
    A forward-mode derivative of the geometry would do the same with a larger program."""
    k, l, m = sides
    kd, ld, md = rates
    # The sides' reciprocals are the solve's own (XLA computes each division once).
    inv_k, inv_l, inv_m = reciprocal(k), reciprocal(l), reciprocal(m)
    x3 = (l * l + k * k - m * m) * (0.5 * inv_l)
    y3 = jnp.sqrt(jnp.maximum(k * k - x3 * x3, 0.0))
    x3d = (l * ld + k * kd - m * md - x3 * ld) * inv_l
    y3d = (k * kd - x3 * x3d) * reciprocal(y3)
    theta_k = (x3 * y3d - y3 * x3d) * (inv_k * inv_k)  # d_k = -(x3, y3)
    theta_m = ((x3 - l) * y3d - y3 * (x3d - ld)) * (inv_m * inv_m)  # d_m = (x3 - l, y3)
    ax, axd = l + x3, ld + x3d  # the body axis, up to sign: (l + x3, y3)
    alpha = (ax * y3d - y3 * axd) * reciprocal(ax * ax + y3 * y3)
    return (theta_k - alpha, -alpha, theta_m - alpha)  # theta_l = 0: d_l = (l, 0)


def _add(a, b):
    return b if a is None else (a if b is None else a + b)


def _solve_spin(shape, sides, rates, spin):
    """Prescribed sphere rates (`"body"`, `"rod"`): the 6x6 projected grand-mobility
    system of the module docstring. Fields are sparse (`None` for a zero entry), which keeps
    the program small: a basis column forces two spheres, or torques one."""
    e = shape.e
    phidot = _side_angle_rates(sides, rates)
    wrel = spin.relative_rates(phidot)
    blocks = [shape.model.rotation_blocks(r, shape.radius) for r in sides]
    c_self = blocks[0][0]
    pairs = []  # (i, j, side, n = (x_i - x_j)/r)
    for s, (tail, head) in enumerate(SIDE_ENDS):
        pairs += [(head, tail, s, e[s]), (tail, head, s, (-e[s][0], -e[s][1]))]

    def grand(f, t):  # (u, w) = M (f, t), sparse
        u, w = [None] * 3, [None] * 3
        for i in range(3):
            if f[i] is not None:
                u[i] = f[i]
            if t[i] is not None:
                w[i] = c_self * t[i]
        for i, j, s, n in pairs:
            alpha, beta = shape.ab[s]
            _, c_rt, c_rr = blocks[s]
            if f[j] is not None:
                c = beta * _dot(n, f[j])
                du = (alpha * f[j][0] + c * n[0], alpha * f[j][1] + c * n[1])
                u[i] = du if u[i] is None else (u[i][0] + du[0], u[i][1] + du[1])
                w[i] = _add(w[i], c_rt * _cross(f[j], n))
            if t[j] is not None:
                du = (-c_rt * t[j] * n[1], c_rt * t[j] * n[0])
                u[i] = du if u[i] is None else (u[i][0] + du[0], u[i][1] + du[1])
                w[i] = _add(w[i], c_rr * t[j])
        return u, w

    def inner(field, velocity):  # f . u + t . w over the nonzero entries of `field`
        (f, t), (u, w) = field, velocity
        out = None
        for i in range(3):
            if f[i] is not None and u[i] is not None:
                out = _add(out, _dot(f[i], u[i]))
            if t[i] is not None and w[i] is not None:
                out = _add(out, t[i] * w[i])
        return out

    cols = []  # the balanced generalised forces (f, t): three tensions, three held torques
    for s, (tail, head) in enumerate(SIDE_ENDS):
        f = [None] * 3
        f[head], f[tail] = e[s], (-e[s][0], -e[s][1])
        cols.append((f, [None] * 3))
    for nu in range(3):
        s = (nu + 2) % 3  # the side opposite sphere nu
        tail, head = SIDE_ENDS[s]
        inv = 1.0 / sides[s]
        g = (-e[s][1] * inv, e[s][0] * inv)  # J d / |d|^2
        f, t = [None] * 3, [None] * 3
        f[tail], f[head], t[nu] = g, (-g[0], -g[1]), 1.0
        cols.append((f, t))
    applied = [None] * 3 + [grand(*col) for col in cols[3:]]
    a = [[None] * 6 for _ in range(6)]
    tt = _tension_block(shape)
    for p in range(3):
        for q in range(p + 1):
            a[p][q] = tt[p][q]
    for p in range(3, 6):
        for q in range(p + 1):
            # symmetric: <Q_q, M Q_p>, with M Q_p known for the torque columns p >= 3
            a[p][q] = inner(cols[q], applied[p])
    rhs = tuple(rates) + tuple(wrel[nu] - phidot[(nu + 2) % 3] for nu in range(3))
    c = solve_spd(a, rhs)
    f = [(0.0, 0.0)] * 3
    for p in range(6):
        for i, fi in enumerate(cols[p][0]):
            if fi is not None:
                f[i] = (f[i][0] + c[p] * fi[0], f[i][1] + c[p] * fi[1])
    t = [c[3], c[4], c[5]]
    u, w = grand(f, t)
    vx = (u[0][0] + u[1][0] + u[2][0]) * (1.0 / 3.0)
    vy = (u[0][1] + u[1][1] + u[2][1]) * (1.0 / 3.0)
    omega = ((w[0] - wrel[0]) + (w[1] - wrel[1]) + (w[2] - wrel[2])) * (1.0 / 3.0)
    power = sum(c[p] * rhs[p] for p in range(6))
    forces = [(-fi[0], -fi[1]) for fi in f]
    return (vx, vy, omega), forces, power, u, tuple(-ti for ti in t), tuple(w)


def _solve_resistance(shape, sides, rates, with_spins=True):
    rho = shape.rho
    _, rd = jax.jvp(body_components, tuple(sides), tuple(rates))
    rdot = [(rd[0], rd[1]), (rd[2], rd[3]), (rd[4], rd[5])]
    one, zero = jnp.ones_like(rho[0][0]), jnp.zeros_like(rho[0][0])
    basis = [[(one, zero)] * 3, [(zero, one)] * 3, [(-r[1], r[0]) for r in rho]]

    def kt(field):  # K^T applied to a field on the spheres: total force and torque
        return (
            field[0][0] + field[1][0] + field[2][0],
            field[0][1] + field[1][1] + field[2][1],
            sum(_cross(r, fi) for r, fi in zip(rho, field)),
        )

    r_basis = [kt(shape.couple(col, -1.0)) for col in basis]
    a = [[r_basis[j][i] for j in range(3)] for i in range(3)]
    rhs = [-c for c in kt(shape.couple(rdot, -1.0))]
    twist = solve_sym3(a, rhs)
    u = [
        (twist[0] - twist[2] * r[1] + v[0], twist[1] + twist[2] * r[0] + v[1])
        for r, v in zip(rho, rdot)
    ]
    ru = shape.couple(u, -1.0)
    power = _dot(ru[0], u[0]) + _dot(ru[1], u[1]) + _dot(ru[2], u[2])
    forces = [(-v[0], -v[1]) for v in ru]
    zero = jnp.zeros_like(power)
    if not with_spins:
        return twist, forces, power, u, (zero, zero, zero), None
    spins = shape.grand([(-fi[0], -fi[1]) for fi in forces], None)[1]  # point-force level
    return twist, forces, power, u, (zero, zero, zero), tuple(spins)


def _solve_collinear(sides, rates, robot):
    """The collinear robot's axial solve (module docstring, "Collinear robot")."""
    _, l, m = sides
    _, ld, md = rates
    model, radius = robot.model, robot.radius
    d = [sum(model.pair(r, radius)) for r in (l, m, l + m)]  # pairs 1-2, 2-3, 1-3
    zero = jnp.zeros_like(l)
    if model.resistance:
        sign = -1.0
    else:
        sign = 1.0
    mat = [[1.0 + zero, sign * d[0], sign * d[2]], [sign * d[0], 1.0 + zero, sign * d[1]],
           [sign * d[2], sign * d[1], 1.0 + zero]]
    apply = lambda v: [sum(mat[i][j] * v[j] for j in range(3)) for i in range(3)]  # noqa: E731
    if model.resistance:
        p1 = (2.0 * ld + md) * (1.0 / 3.0)
        rdot = [p1, p1 - ld, p1 - ld - md]
        r1 = apply([1.0 + zero] * 3)
        vx = -(r1[0] * rdot[0] + r1[1] * rdot[1] + r1[2] * rdot[2]) / (r1[0] + r1[1] + r1[2])
        u = [vx + x for x in rdot]
        ru = apply(u)
        power = ru[0] * u[0] + ru[1] * u[1] + ru[2] * u[2]
        f = ru  # forces on the fluid
    else:
        # N^T M N for the tensions (T_l, T_m): f = N T = (T_l, T_m - T_l, -T_m); the side
        # rates are N^T u = (u_1 - u_2, u_2 - u_3).
        cols = [apply([1.0 + zero, -1.0 + zero, zero]), apply([zero, 1.0 + zero, -1.0 + zero])]
        a = [[c[0] - c[1], c[1] - c[2]] for c in cols]  # a[j] = N^T M N e_j
        det = a[0][0] * a[1][1] - a[1][0] * a[0][1]
        t_l = (a[1][1] * ld - a[1][0] * md) / det
        t_m = (a[0][0] * md - a[0][1] * ld) / det
        f = [t_l, t_m - t_l, -t_m]
        u = apply(f)
        vx = (u[0] + u[1] + u[2]) * (1.0 / 3.0)
        power = t_l * ld + t_m * md
    forces = [(-fi, zero) for fi in f]
    return (vx, zero, zero), forces, power, [(ui, zero) for ui in u], (zero, zero, zero), (zero, zero, zero)


def solve_components(sides, rates, robot, with_spins=True):
    """Component-form solve: `sides`, `rates` are 3-tuples `(k, l, m)` of same-shape arrays.

    Returns `(twist, forces, power, velocities, torques, spins)` as tuples of arrays;
    unused outputs are removed by XLA under `jit`. This is the hot path of the per-period
    map. The model's law (mobility or resistance) and the robot's spin mode pick the
    formulation. `with_spins=False`: the resistance law's spins are not computed (`None`);
    XLA would drop them, but JAX would still trace and differentiate them.
    """
    if robot.collinear:
        return _solve_collinear(tuple(sides), tuple(rates), robot)
    shape = _Shape(tuple(sides), robot.radius, robot.model)
    if robot.model.resistance:
        return _solve_resistance(shape, sides, rates, with_spins)
    if robot.spin.constrained:
        return _solve_spin(shape, tuple(sides), tuple(rates), robot.spin)
    return _solve_mobility(shape, tuple(rates))


def solve_shape(sides: Sides, rates: Sides, robot, *, validate: bool = True) -> Solution:
    """Force- and torque-free solution of `robot` at shape `sides` changing at `rates` (any
    batch shape).

    Pure, jittable, vmappable and differentiable. `validate`: called eagerly, check the
    shapes first (`_shapes`: a `ValueError` naming the row and side for overlapping spheres,
    a broken triangle or a non-finite value).
    """
    sides = check_sides(sides, robot, "solve_shape", values=validate)
    rates = check_rates(rates, "solve_shape", values=validate)
    broadcast_batches("solve_shape", sides=(sides, 1), rates=(rates, 1))
    return _solve_shape(sides, rates, robot)


@jax.jit  # one program per shape for eager callers; inlined under an outer jit
def _solve_shape(sides: Sides, rates: Sides, robot) -> Solution:
    s = tuple(sides[..., i] for i in range(3))
    q = tuple(rates[..., i] for i in range(3))
    twist, forces, power, u, torques, spins = solve_components(s, q, robot)

    def pack(field):
        return jnp.stack([jnp.stack(fi, axis=-1) for fi in field], axis=-2)

    return Solution(
        twist=jnp.stack(twist, axis=-1), forces=pack(forces), power=power, velocities=pack(u),
        torques=jnp.stack(torques, axis=-1), spins=jnp.stack(spins, axis=-1),
    )


@jax.jit  # one program per shape for eager callers; inlined under an outer jit
def body_twist(sides: Sides, rates: Sides, robot) -> Twist:
    """Only the twist `(V_x, V_y, Omega)`, shape `(..., 3)`."""
    s = tuple(sides[..., i] for i in range(3))
    q = tuple(rates[..., i] for i in range(3))
    return jnp.stack(solve_components(s, q, robot)[0], axis=-1)


def local_connection(sides: Sides, robot, *, validate: bool = True) -> Float[Array, "... 3 3"]:
    """The local connection `A(q)`, `xi = A(q) q_dot` (column `j`: unit rate of side `j`).
    `validate` as for `solve_shape`."""
    sides = check_sides(sides, robot, "local_connection", values=validate)
    return _local_connection(sides, robot)


@jax.jit  # one program per shape for eager callers; inlined under an outer jit
def _local_connection(sides: Sides, robot) -> Float[Array, "... 3 3"]:
    batch = sides.shape[:-1]
    eye = jnp.broadcast_to(jnp.eye(3), batch + (3, 3))  # one solve for the three unit rates
    twist = body_twist(jnp.broadcast_to(sides[..., None, :], batch + (3, 3)), eye, robot)
    return jnp.swapaxes(twist, -1, -2)


def dissipation_metric(sides: Sides, robot, *, validate: bool = True) -> Float[Array, "... 3 3"]:
    """The metric `G(q)` of shape space, power `P = q_dot^T G(q) q_dot` (seed units).

    The power is exactly quadratic in the rate, so `G` follows by polarisation from six
    solves, `G_ij = (P(e_i + e_j) - P(e_i) - P(e_j)) / 2`, with no differentiation (which
    keeps derivatives of `G`, needed by the small-amplitude theory, first order).
    `validate` as for `solve_shape`.
    """
    sides = check_sides(sides, robot, "dissipation_metric", values=validate)
    return _dissipation_metric(sides, robot)


@jax.jit  # one program per shape for eager callers; inlined under an outer jit
def _dissipation_metric(sides: Sides, robot) -> Float[Array, "... 3 3"]:
    eye = np.eye(3)
    pairs = [(0, 1), (0, 2), (1, 2)]
    rates = np.concatenate([eye, np.stack([eye[i] + eye[j] for i, j in pairs])])  # (6, 3)
    batch = sides.shape[:-1]
    rates = jnp.broadcast_to(jnp.asarray(rates), batch + (6, 3))
    p = _solve_shape(jnp.broadcast_to(sides[..., None, :], batch + (6, 3)), rates, robot).power
    diag = [p[..., i] for i in range(3)]
    off = {pair: 0.5 * (p[..., 3 + n] - diag[pair[0]] - diag[pair[1]]) for n, pair in enumerate(pairs)}
    rows = [[diag[i] if i == j else off[(min(i, j), max(i, j))] for j in range(3)] for i in range(3)]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)
