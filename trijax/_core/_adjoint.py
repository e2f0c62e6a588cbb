"""The twist solve as a primitive with a hand-derived adjoint (reverse mode).

`twist_and_power(sides, rates, robot)` gives the body twist `(V_x, V_y, Omega)` and the power
`P` of `_solve` at every node: the per-period map's and the integrator's integrand. For the
mobility laws with free spheres (`Stokes`, `Oseen`, `RPY` and user mobility models) it is
the primitive `trijax_twist`, whose reverse-mode derivative is written out below; the other
robots (resistance law, constrained spin, collinear) use `_solve` under JAX's autodiff.

**Why a primitive.** JAX's reverse mode of the fused elementwise solve stores or
rematerialises its intermediates and transposes every operation; its kernels cost several
times the forward pass's (README, "Where the time goes"). The adjoint below is written as
forward arithmetic instead: it recomputes the forward quantities it needs from the inputs
(sides, rates, radius) and returns their cotangents. `jax.custom_vjp` would give it
but forbids forward mode; a primitive has both: its JVP is a second primitive, linear in
the tangents (evaluated by forward-mode autodiff of `_solve`), whose transpose is the
adjoint. Both are elementwise, so batching is broadcasting.

**The adjoint** (notation of `_solve`: side `s` from sphere `tail` to `head`, unit vector
`e_s`, pair block `B_s = alpha_s I + beta_s e_s e_s^T`, `S = N^T M N`, `a = rho_1x`).
Forward: `T = S^{-1} q_dot`, `f = N T`, `u = M f`, `V = <u>`,
`Omega = (u_1y - V_y)/a`, `P = T . q_dot`. Given cotangents `(V_bar, Omega_bar, P_bar)`:

    u_bar_nu = V_bar/3 + (Omega_bar/a) (delta_nu1 - 1/3) e_y,     a_bar = -Omega_bar Omega / a,
    f_bar = M u_bar  (M symmetric),
    alpha_bar_s = sum u_bar_i . f_j,  beta_bar_s = sum (u_bar_i . e_s)(e_s . f_j),
    e_bar_s += beta_s sum [(e_s . f_j) u_bar_i + (u_bar_i . e_s) f_j]     (pairs (i, j) of s),
    T_bar_s = e_s . (f_bar_head - f_bar_tail) + P_bar q_dot_s,  e_bar_s += T_s (f_bar_head - f_bar_tail),
    lambda = S^{-1} T_bar,   q_dot_bar = lambda + P_bar T,   S_bar = -lambda T^T,

and `S_bar` flows to `alpha`, `beta` and the cosines `x_st = e_s . e_t` by the closed form of
`S` (`_solve._tension_block`); `alpha`, `beta` to the sides (and the radius) through the
model's `pair` (forward-mode derivatives of a scalar function); `e_s` and `a` to the sides
through the geometry (`body_components`, its 7 x 3 Jacobian by forward mode).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.extend.core import Primitive
from jax.interpreters import ad, batching, mlir

from ._fusion import in_pairs
from ._geometry import body_components
from ._linalg import reciprocal, solve_sym3
from ._models import SIDE_ENDS
from ._solve import _Shape, _mobility_twist, _third, solve_components


def uses_adjoint(robot) -> bool:
    """Whether `twist_and_power` takes the primitive (mobility law, free spheres, triangle)."""
    return not (robot.collinear or robot.model.resistance or robot.spin.constrained)


def twist_and_power(sides, rates, robot):
    """`(V_x, V_y, Omega, P)` at every node: `sides`, `rates` 3-tuples of arrays of one
    shape (the component layout of `_fourier.at_nodes`)."""
    if not uses_adjoint(robot):
        return _autodiff_twist(tuple(sides), tuple(rates), robot)
    shape = jnp.broadcast_shapes(*(jnp.shape(x) for x in (*sides, *rates)))
    args = [jnp.broadcast_to(jnp.asarray(x, jnp.float64), shape) for x in (*sides, *rates)]
    radius = jnp.broadcast_to(robot.radius, shape)  # every operand of one shape: batching is trivial
    return tuple(_twist_p.bind(*args, radius, model=robot.model))


@jax.jit
def _autodiff_twist(sides, rates, robot):
    # A function of its own: JAX traces it once per shape and reuses the trace, and its
    # derivatives', at every call site (each stage of an integrator's step, the forward and
    # reverse passes through one), where the solve written inline was traced at each. XLA
    # inlines the call; the results are bit for bit those of the inline solve.
    out = solve_components(sides, rates, robot, with_spins=False)
    return (*out[0], out[2])


# ---------------------------------------------------------------------------------------
# The forward function and its adjoint, on component arrays.


def _forward(k, l, m, kd, ld, md, radius, *, model):
    """`(V_x, V_y, Omega, P)` of `_solve` (its mobility path, free spheres)."""
    return _mobility_twist(_Shape((k, l, m), radius, model), (kd, ld, md))[0]


def _geometry(k, l, m):
    """The unit side vectors (6 components) and `a = rho_1x`: what the solve reads of the
    geometry besides the side lengths."""
    c = body_components(k, l, m)
    rho = [(c[0], c[1]), (c[2], c[3]), (c[4], c[5])]
    sides = (k, l, m)
    out = []
    for s, (tail, head) in enumerate(SIDE_ENDS):
        inv = reciprocal(sides[s])
        out += [(rho[head][0] - rho[tail][0]) * inv, (rho[head][1] - rho[tail][1]) * inv]
    return (*out, c[0])


def _dot(p, q):
    return p[0] * q[0] + p[1] * q[1]


def _adjoint(k, l, m, kd, ld, md, radius, cts, *, model, want_radius):
    """Cotangents of `(k, l, m, kd, ld, md[, radius])` for output cotangents `cts`
    (module docstring)."""
    sides, rates = (k, l, m), (kd, ld, md)
    shape = _Shape(sides, radius, model)
    (_, _, omega, _), (g_inv, tension, f, _) = _mobility_twist(shape, rates)
    e, ab, a = shape.e, shape.ab, shape.rho[0][0]
    zero = jnp.zeros_like(k)
    cvx, cvy, com, cp = (zero if c is None else c for c in cts)

    w = com * reciprocal(a)  # `1 / a` shared with the geometry's
    a_bar = -w * omega
    ux, uy = cvx * (1.0 / 3.0), (cvy - w) * (1.0 / 3.0)
    u_bar = [(ux, uy + w), (ux, uy), (ux, uy)]

    f_bar = [list(ui) for ui in u_bar]
    alpha_bar, beta_bar = [zero] * 3, [zero] * 3
    e_bar = [[zero, zero] for _ in range(3)]
    for s, (tail, head) in enumerate(SIDE_ENDS):
        alpha, beta = ab[s]
        es = e[s]
        acc_a, acc_b = zero, zero
        for i, j in ((tail, head), (head, tail)):
            ui, fj = u_bar[i], f[j]
            ue, fe = _dot(ui, es), _dot(fj, es)
            acc_a = acc_a + _dot(ui, fj)
            acc_b = acc_b + ue * fe
            # f_bar_j += B_s u_bar_i
            f_bar[j][0] = f_bar[j][0] + alpha * ui[0] + beta * ue * es[0]
            f_bar[j][1] = f_bar[j][1] + alpha * ui[1] + beta * ue * es[1]
            e_bar[s][0] = e_bar[s][0] + beta * (fe * ui[0] + ue * fj[0])
            e_bar[s][1] = e_bar[s][1] + beta * (fe * ui[1] + ue * fj[1])
        alpha_bar[s], beta_bar[s] = alpha_bar[s] + acc_a, beta_bar[s] + acc_b

    t_bar = []
    for s, (tail, head) in enumerate(SIDE_ENDS):
        dfx = f_bar[head][0] - f_bar[tail][0]
        dfy = f_bar[head][1] - f_bar[tail][1]
        t_bar.append(e[s][0] * dfx + e[s][1] * dfy + cp * rates[s])
        e_bar[s][0] = e_bar[s][0] + tension[s] * dfx
        e_bar[s][1] = e_bar[s][1] + tension[s] * dfy
    lam = solve_sym3(g_inv, t_bar)
    rates_bar = [lam[s] + cp * tension[s] for s in range(3)]

    # S_bar = -lambda T^T, symmetrised onto the lower triangle that `_tension_block` builds.
    d = [alpha + beta for alpha, beta in ab]
    d_bar = [-2.0 * (-lam[s] * tension[s]) for s in range(3)]  # S_ss = 2 (1 - d_s)
    x = {}
    for s in range(3):
        for t in range(3):
            if s != t:
                x[s, t] = _dot(e[s], e[t])
    x_bar = {(s, t): zero for s in range(3) for t in range(s)}

    def add_x(s, t, v):
        key = (s, t) if s > t else (t, s)
        x_bar[key] = x_bar[key] + v

    for s in range(3):
        for t in range(s):
            u = _third(s, t)
            alpha_u, beta_u = ab[u]
            sb = -(lam[s] * tension[t] + lam[t] * tension[s])
            add_x(s, t, sb * (d[s] + d[t] - alpha_u - 1.0))
            d_bar[s] = d_bar[s] + sb * x[s, t]
            d_bar[t] = d_bar[t] + sb * x[s, t]
            alpha_bar[u] = alpha_bar[u] - sb * x[s, t]
            beta_bar[u] = beta_bar[u] - sb * x[u, s] * x[u, t]
            add_x(u, s, -sb * beta_u * x[u, t])
            add_x(u, t, -sb * beta_u * x[u, s])
    for s in range(3):
        alpha_bar[s] = alpha_bar[s] + d_bar[s]
        beta_bar[s] = beta_bar[s] + d_bar[s]
    for (s, t), v in x_bar.items():
        e_bar[s][0] = e_bar[s][0] + v * e[t][0]
        e_bar[s][1] = e_bar[s][1] + v * e[t][1]
        e_bar[t][0] = e_bar[t][0] + v * e[s][0]
        e_bar[t][1] = e_bar[t][1] + v * e[s][1]

    one = jnp.ones_like(k)
    sides_bar, radius_bar = [], zero
    for s in range(3):
        da, db = jax.jvp(lambda r: model.pair(r, radius), (sides[s],), (one,))[1]
        sides_bar.append(alpha_bar[s] * da + beta_bar[s] * db)
        if want_radius:
            ra, rb = jax.jvp(lambda rr: model.pair(sides[s], rr), (radius,), (one,))[1]
            radius_bar = radius_bar + alpha_bar[s] * ra + beta_bar[s] * rb
    geo_bar = (e_bar[0][0], e_bar[0][1], e_bar[1][0], e_bar[1][1], e_bar[2][0], e_bar[2][1], a_bar)
    basis = ((one, zero, zero), (zero, one, zero), (zero, zero, one))
    for j in range(3):
        col = jax.jvp(_geometry, sides, basis[j])[1]
        sides_bar[j] = sides_bar[j] + sum(c * g for c, g in zip(col, geo_bar))
    return (*sides_bar, *rates_bar, radius_bar)


# ---------------------------------------------------------------------------------------
# The primitives: `trijax_twist` (the forward) and `trijax_twist_lin` (its JVP, linear in
# the tangents; operands: 7 primals, then 7 tangents).


def _abstract(*args, **params):
    aval = args[0]
    return [jax.core.ShapedArray(aval.shape, aval.dtype)] * 4


def _broadcast_batched(args, dims):
    """Move batched axes to the front and broadcast unbatched operands to match (every
    operand has one shape, so the batched primitive is the same primitive)."""
    shape = next(jnp.moveaxis(x, d, 0).shape for x, d in zip(args, dims) if d is not None)
    return [jnp.broadcast_to(x, shape) if d is None else jnp.moveaxis(x, d, 0) for x, d in zip(args, dims)]


def _elementwise_primitive(name, impl):
    """A primitive evaluating `impl(*operands, model=...)` (four outputs, every operand of
    one shape): its evaluation, shape rule, lowering and batching; derivative rules are set
    by the caller."""
    prim = Primitive(name)
    prim.multiple_results = True
    prim.def_impl(impl)
    prim.def_abstract_eval(_abstract)
    mlir.register_lowering(prim, mlir.lower_fun(impl, multiple_results=True))

    def batch(args, dims, *, model):
        return prim.bind(*_broadcast_batched(args, dims), model=model), [0] * 4

    batching.primitive_batchers[prim] = batch
    return prim


def _lin_forward(*args, model):
    primals, tangents = args[:7], args[7:]
    return list(jax.jvp(lambda *p: _forward(*p, model=model), primals, tangents)[1])


_twist_p = _elementwise_primitive("trijax_twist", _forward)
_lin_p = _elementwise_primitive("trijax_twist_lin", _lin_forward)


def _twist_jvp(primals, tangents, *, model):
    out = _twist_p.bind(*primals, model=model)
    tangents = [ad.instantiate_zeros(t) for t in tangents]
    return out, _lin_p.bind(*primals, *tangents, model=model)


ad.primitive_jvps[_twist_p] = _twist_jvp


def _lin_jvp(primals, tangents, *, model):
    # Second derivatives (rarely needed): forward-mode autodiff of the linear map.
    tangents = [ad.instantiate_zeros(t) for t in tangents]
    out, tan = jax.jvp(lambda *a: tuple(_lin_forward(*a, model=model)), tuple(primals), tuple(tangents))
    return list(out), list(tan)


ad.primitive_jvps[_lin_p] = _lin_jvp


def _lin_transpose(cts, *args, model):
    primals, tangents = args[:7], args[7:]
    if any(ad.is_undefined_primal(p) for p in primals):
        raise NotImplementedError("trijax_twist_lin is linear in its tangents only")
    cts = [None if type(c) is ad.Zero else c for c in cts]
    if all(c is None for c in cts):
        return [None] * 14
    want_radius = ad.is_undefined_primal(tangents[6])
    bars = _adjoint(*primals, cts, model=model, want_radius=want_radius)
    bars = (*in_pairs(bars[:6], primals[0] / primals[0]), bars[6])  # one kernel per pair
    return [None] * 7 + [b if ad.is_undefined_primal(t) else None for b, t in zip(bars, tangents)]


ad.primitive_transposes[_lin_p] = _lin_transpose
