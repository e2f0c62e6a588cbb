"""A stroke for a wanted per-period motion: the small-amplitude inverse, and an exact match.

**Small-amplitude inverse** (`StrokeModel`). At second order in the amplitude a first
harmonic `(c, s)` about the base shape `q0` has the mean twist and mean power
(`trijax.small_amplitude`, `trijax.optimal_stroke`)

    xi_bar = (1/2) M (c' x s'),    <P> = (|c'|^2 + |s'|^2) / 2,

with the dissipation metric `G(q0) = L L^T`, whitened coefficients `c' = L^T c`,
`s' = L^T s`, and `M` the `3 x 3` matrix whose rows are the axial vectors of
`L^-1 F_x L^-T` (`F` the curvature of the connection at `q0`). Where `M` is invertible
(the equilateral triangle: yes), every twist `xi` has exactly one area vector
`u = c' x s' = 2 M^-1 xi`, and the cheapest stroke realising it is an orthonormal pair
`c' _|_ s'` normal to `u`, both of length `sqrt|u|`, of power `<P> = |u|`: the power is a
norm of the wanted twist, `|2 M^-1 xi|`, homogeneous of degree one. (Higher harmonics give
`n` times the twist for `n^2` times the power, so the first harmonic is optimal.)
A member of the family is that loop passed through the base shape, centred at its own mean
`q0 - c`, so `StrokeModel.stroke` applies the theory about that mean and iterates (8
fixed-point steps on the mean; the loop's starting phase, which sets `c`, is chosen by a
continuous rule); it scales the stroke into the family's amplitude bound if it is beyond
it. `StrokeModel.predict` is the theory's per-period map `exp(2 pi xi_bar)` of any member.

**Exact match** (`match_motion`). Gauss-Newton on the full model: the member whose exact
per-period map (`trijax.net_motion`) equals a target `G*`, from a start (usually the
theory's stroke), by minimum-norm steps in the raw parameters of `Family.bounded` (3
equations, `6H` unknowns: `d = J^T (J J^T)^-1 r`, `J` by forward-mode differentiation).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._compile import stored_jit
from .._core import _fourier
from .._core._period import period_summary
from .._core._se2 import PERIOD, exp as se2_exp
from .._precision import as_float64, on_host, xp_of
from .._theory._small_amplitude import _connection as connection  # the family's shapes are valid
from .._theory._strokes import _axial
from .._typing import Motion
from ._family import Family


def _geometry(conn):
    """`(L^-T, M)` of a connection (module docstring): whitening and area-to-twist matrix."""
    chol = jnp.linalg.cholesky(conn.G)
    inv = jnp.linalg.inv(chol)
    m = _axial(jnp.einsum("...ab,...xbc,...dc->...xad", inv, conn.F, inv))  # rows m_x, m_y, m_Omega
    return jnp.swapaxes(inv, -1, -2), m


class StrokeModel(eqx.Module):
    """The small-amplitude theory of a family's members (module docstring).

    A member is an ellipse through the base shape, centred at its own mean
    `base - sum_n c_n`; the theory is applied about that mean (the member's
    `trijax.small_amplitude`), and `stroke` iterates to the member whose theory twist is
    the one asked for: about the base alone the answer would be off by `O(a)` relative at
    amplitude `a`, which for the small translational part of the curvature is large (a
    factor two at `a = 0.1`)."""

    family: Family
    iterations: int = eqx.field(static=True)

    def __init__(self, family: Family, iterations: int = 8):
        if not isinstance(family, Family):
            raise ValueError(f"StrokeModel needs a trijax.Family, got {type(family).__name__}")
        self.family = family
        self.iterations = checks.integer("iterations", iterations)

    def _at(self, mean):
        return _geometry(connection(mean, self.family.robot))

    def stroke(self, twist, limit=0.98):
        """`(cos, sin, scale)`: the cheapest first-harmonic member whose theory twist is
        `twist` (`(..., 3)`, `(V_x, V_y, Omega)` body frame at `tau = 0`), scaled by
        `scale <= 1` to stay within `limit` of the family's bound (the twist then scales by
        about `scale^2`). Called eagerly, `twist` must be finite and `limit` in `(0, 1]`."""
        twist = as_float64(twist, "twist")
        if twist.ndim < 1 or twist.shape[-1] != 3:
            raise ValueError(f"stroke: twist must have shape (..., 3) (V_x, V_y, Omega), got {twist.shape}")
        checks.values("stroke", None, twist=twist)
        checks.values("stroke", "(0, 1]", limit=limit)  # of the family's amplitude bound
        batch = twist.shape[:-1]
        # Batches padded to a multiple of 8 twists: one compiled program serves every
        # caller with up to 8 (the library's 7, an arc's 1, a few robots). Padded and cut
        # back on the host when called eagerly (`on_host`).
        n = int(np.prod(batch, dtype=int))
        size = 8 * max(1, -(-n // 8))

        def padded(a, width, fill):
            xp = xp_of(a)
            rows = xp.broadcast_to(a, batch + (width,)).reshape(n, width)
            return xp.concatenate([rows, xp.full((size - n, width), fill)])

        flat = on_host(lambda a: padded(a, 3, 0.0), twist)
        lim = on_host(lambda a: padded(a, 1, 0.5), as_float64(limit, "limit"))
        cos, sin, scale = _stroke(self, flat, lim)
        h = self.family.harmonics
        cut = lambda shape: lambda a: a[:n].reshape(shape)  # noqa: E731
        return on_host(cut(batch + (3, h)), cos), on_host(cut(batch + (3, h)), sin), on_host(cut(batch), scale)

    def _stroke(self, twist, limit):
        fam = self.family
        # The first stroke (about the base) fixes the phase reference of the others.
        ref, _, _ = _cheapest(*self._at(jnp.broadcast_to(fam.base, twist.shape)), twist, fam, limit,
                              jnp.zeros(twist.shape))

        def refine(_, carry):  # one connection in the program, not one per iteration
            c, s, scale = _cheapest(*self._at(fam.base - carry[0]), twist, fam, limit, ref)
            return c, s, scale

        c, s, scale = jax.lax.fori_loop(0, self.iterations, refine, (ref, ref, ref[..., 0]))
        h = fam.harmonics
        return _fourier.pad_harmonics(c[..., None], h), _fourier.pad_harmonics(s[..., None], h), scale

    def twist_of(self, cos, sin) -> jax.Array:
        """The theory's mean twist of the member `(cos, sin)`, about its own mean."""
        g = self.family.gait(cos, sin)
        conn = connection(g.mean, self.family.robot)
        return 0.5 * jnp.einsum("...xji,...ji->...x", conn.F, _fourier.rate_averages(g.cos, g.sin))

    def predict(self, cos, sin) -> Motion:
        """The theory's per-period map `exp(2 pi xi_bar)` of the member `(cos, sin)`."""
        return se2_exp(PERIOD * self.twist_of(cos, sin))

    def predict_power(self, cos, sin) -> jax.Array:
        """The theory's mean power `sum_n n^2 (c_n^T G c_n + s_n^T G s_n) / 2`, `G` at the mean."""
        g = self.family.gait(cos, sin)
        conn = connection(g.mean, self.family.robot)
        n2 = jnp.arange(1, g.harmonics + 1, dtype=jnp.float64) ** 2
        return 0.5 * (jnp.einsum("n,...in,...ij,...jn->...", n2, g.cos, conn.G, g.cos)
                      + jnp.einsum("n,...in,...ij,...jn->...", n2, g.sin, conn.G, g.sin))


@stored_jit
def _stroke(model, twist, limit):
    return model._stroke(twist, limit)


def _cheapest(whiten, m, twist, fam, limit, ref):
    """The cheapest ellipse `(c, s)` with `(1/2) M (c' x s') = twist`, scaled into the bound."""
    u = 2.0 * jnp.linalg.solve(m, twist[..., None])[..., 0]
    size = jnp.linalg.norm(u, axis=-1, keepdims=True)
    unit = jnp.where(size > 0, u / jnp.where(size > 0, size, 1.0), jnp.array([0.0, 0.0, 1.0]))
    # Ties (components equal to 1e-9, as for a rotor of the equilateral robot, whose area
    # vector is along (1, 1, 1)) go to the first axis, not to the last bit of rounding.
    trial = jnp.eye(3)[jnp.argmin(jnp.abs(unit) + 1e-9 * jnp.arange(3.0), axis=-1)]
    a = jnp.cross(unit, trial)
    a = a / jnp.linalg.norm(a, axis=-1, keepdims=True)
    b = jnp.cross(unit, a)  # a x b = unit
    # The pair may turn in its plane (the same loop, started at another phase). The phase
    # sets the point of the loop at tau = 0, hence the member's mean, base - c. At first
    # (`ref` = 0) take the phase of the smallest |c| (the loop's minor axis in shape space:
    # the mean moves least), with the sign that shrinks the mean perimeter (sum c >= 0);
    # later, the phase whose c is nearest that first one, `ref`, a fixed continuous rule (the
    # minor axis is ill-defined for a loop that is nearly a circle in shape space, such as
    # a rotor's, and an iteration on it would flip between its ends).
    wa = jnp.einsum("...ij,...j->...i", whiten, a)
    wb = jnp.einsum("...ij,...j->...i", whiten, b)
    q00, q11, q01 = (jnp.sum(x * y, axis=-1, keepdims=True) for x, y in ((wa, wa), (wb, wb), (wa, wb)))
    # A loop that is a circle in shape space to 1e-9 (again the equilateral rotor) has no
    # minor axis: take phase 0 there rather than the angle of two rounding errors.
    round_loop = jnp.hypot(2.0 * q01, q00 - q11) <= 1e-9 * (q00 + q11)
    phi_minor = jnp.where(round_loop, 0.0, 0.5 * jnp.arctan2(2.0 * q01, q00 - q11) + 0.5 * jnp.pi)
    minor = jnp.cos(phi_minor) * wa + jnp.sin(phi_minor) * wb
    total = jnp.sum(minor, axis=-1, keepdims=True)  # zero to rounding for the rotor: no flip then
    flip = total < -1e-9 * jnp.linalg.norm(minor, axis=-1, keepdims=True)
    phi_minor = phi_minor + jnp.where(flip, jnp.pi, 0.0)
    ra, rb = jnp.sum(wa * ref, axis=-1, keepdims=True), jnp.sum(wb * ref, axis=-1, keepdims=True)
    has_ref = jnp.sum(ref * ref, axis=-1, keepdims=True) > 0
    phi = jnp.where(has_ref, jnp.arctan2(rb, ra), phi_minor)
    cp, sp = jnp.cos(phi), jnp.sin(phi)
    root = jnp.sqrt(size)
    c = root * (cp * wa + sp * wb)
    s = root * (cp * wb - sp * wa)  # (c', s') is (a, b) turned by phi: c' x s' = unit
    rel = jnp.max(jnp.hypot(c, s) / (fam.eps * fam.base), axis=-1, keepdims=True)
    scale = jnp.minimum(1.0, limit / jnp.where(rel > 0, rel, 1.0))
    return scale * c, scale * s, scale[..., 0]


def _net_of_raw(family: Family, raw):
    cos, sin = family.bounded(raw)
    # In a descent within the family's certified box: no check (a host callback in the program)
    return period_summary(family.gait(cos, sin), family.robot, validate=False, check=False, refine=False).net


@stored_jit
def _gauss_newton_step(family: Family, raw, target):
    net = _net_of_raw(family, raw)
    jac = jax.jacfwd(lambda r: _net_of_raw(family, r))(raw).reshape(3, -1)
    r = target - net
    jj = jac @ jac.T
    step = jac.T @ jnp.linalg.solve(jj + 1e-12 * jnp.trace(jj) * jnp.eye(3), r)
    size = jnp.linalg.norm(step)
    step = step * jnp.minimum(1.0, 0.5 / size)  # a trust region in the raw parameters
    return raw + step.reshape(raw.shape), jnp.max(jnp.abs(r))


def match_motion(family: Family, cos, sin, target, *, iterations: int = 12, tol: float = 1e-13):
    """`(cos, sin, residual)`: the member near `(cos, sin)` whose exact per-period map is
    `target` (module docstring), by at most `iterations` Gauss-Newton steps; `residual` is
    the largest component of `target - net` before the last step taken (below `tol` on
    convergence). A target beyond the family's bound leaves a residual: check it."""
    target = as_float64(target, "target")
    if target.shape != (3,) or not np.all(np.isfinite(np.asarray(target))):
        raise ValueError(f"target must be a finite per-period motion (dx, dy, dtheta), got {np.asarray(target).tolist()}")
    checks.integer("iterations", iterations)
    checks.number("tol", tol, "> 0")
    checks.values("match_motion", None, cos=cos, sin=sin)  # when concrete
    raw = family.unbounded(cos, sin)
    res = np.inf
    for _ in range(int(iterations)):
        new, res = _gauss_newton_step(family, raw, target)
        res = float(res)
        if res < tol:
            break
        raw = new
    cos, sin = family.bounded(raw)
    final = float(jnp.max(jnp.abs(target - _net_of_raw(family, raw))))
    return cos, sin, final


def _straight_members(family: Family, params):
    """`(cos, sin)` `(..., 3, H)`: the first-harmonic members of the parameters `params`
    `(..., 6)`: side `i` oscillates as `f_i eps base_i cos(tau - phi_i)`, `params =
    (phi_1, phi_2, phi_3, f_1, f_2, f_3)` (phases in rad, amplitudes as fractions of the
    bound)."""
    return _straight_coefficients(family.eps, family.base, as_float64(params, "params"), family.harmonics)


@functools.partial(jax.jit, static_argnums=3)  # called eagerly too: one program, not one per operation
def _straight_coefficients(eps, base, params, harmonics):
    phases, frac = params[..., :3], params[..., 3:]
    amp = frac * eps * base
    return (_fourier.pad_harmonics((amp * jnp.cos(phases))[..., None], harmonics),
            _fourier.pad_harmonics((amp * jnp.sin(phases))[..., None], harmonics))


def _motion_and_power(family: Family, params):
    # In a descent whose amplitudes are clipped into the family's certified box: no check
    summ = period_summary(family.gait(*_straight_members(family, params)), family.robot, validate=False,
                          check=False, refine=False)
    return jnp.concatenate([summ.net, summ.mean_power[..., None]], axis=-1)


@stored_jit
def _motion_and_power_jac(family: Family, params):
    """`(v, J)`: `v = (dx, dy, dtheta, <P>)` of one member and `J = dv/dparams` `(4, 6)`,
    forward mode (exact also at zero mean rotation, where these strokes are: `_trig.sinc`)."""
    return _motion_and_power(family, params), jax.jacfwd(lambda p: _motion_and_power(family, p))(params)


STRAIGHT_OBJECTIVES = ("speed", "efficiency")


def _objective(kind, v, jac):
    """The objective and its gradient: `dx` (speed) or `dx / <P>` (efficiency)."""
    if kind == "speed":
        return v[0], jac[0]
    return v[0] / v[3], (jac[0] * v[3] - v[0] * jac[3]) / v[3] ** 2


def straight_stroke(family: Family, objective: str = "speed", *, limit: float = 0.95, iterations: int = 150):
    """`(cos, sin, params)`: the fastest (`objective="speed"`, largest per-period `dx`) or
    the most efficient (`"efficiency"`, largest speed per mean power `dx / (2 pi <P>)`)
    first-harmonic straight swimmer of `family` along its body x-axis, on the full model,
    every side's amplitude at most `limit` of the bound. `params`: see `_straight_members`.

    **Problem.** Maximise the objective over the six parameters (phases `phi_i`, amplitude
    fractions `f_i` in `[limit/20, limit]`) subject to `dy = dtheta = 0` (exact per-period
    maps, `trijax.net_motion`). The phases' common offset is no symmetry within a family:
    it sets the point of the loop at `tau = 0`, hence the member's mean `base - c`. Both
    optima put every amplitude on the bound (measured: speed and speed per power both grow
    with the amplitude, `experiments/README.md` section 12), which the active set finds, not
    assumes.

    **Starts.** The isosceles strokes: sides 1 and 2 in phase, side 3 a quarter period
    ahead, `phi = (a, a, a + pi/2)`, seven offsets `a` over the period, every side at
    `limit`. At second order the twist is linear in the area vector `c x s`, whose
    components are `a_j a_k sin(phi_k - phi_j)` (cyclic): largest at a quarter-period lag.
    For a base with sides 1 and 2 equal the mirror through sphere 1 maps such a stroke onto
    itself, so it swims exactly along the body x-axis without turning. The start with the
    best objective, turned to swim along `+x` (time reversal, `phi -> -phi`, inverts the
    per-period map), is improved.

    **Ascent.** Projected steps on the constraint manifold: with `g` the objective's
    gradient, `J` the Jacobian of `(dy, dtheta)` (both in forward mode), restricted to the
    parameters not held at a bound (an amplitude at `limit` whose gradient pushes outwards
    is held), and `J^+` its pseudo-inverse, the step is `-J^+ r + delta (I - J^+ J) g /
    |(I - J^+ J) g|`, accepted if the objective grows and the constraints stay within
    `1e-3 dx`, within a trust region `delta` that grows on success and halves on failure,
    until the first-order gain left in one step is below `1e-10` relative. The caller
    (`build_library`) then makes `dy`, `dtheta` vanish to rounding with `match_motion`."""
    if not isinstance(family, Family):
        raise ValueError(f"straight_stroke needs a trijax.Family, got {type(family).__name__}")
    if objective not in STRAIGHT_OBJECTIVES:
        raise ValueError(f"objective must be one of {STRAIGHT_OBJECTIVES}, got {objective!r}")
    checks.number("limit", limit, "(0, 1)", hint="a fraction of the amplitude bound")
    checks.integer("iterations", iterations)
    lower, upper = limit / 20.0, float(limit)
    offsets = 2.0 * np.pi * np.arange(7) / 7.0  # a batch of seven (the library's kernel)
    starts = np.stack([offsets, offsets, offsets + 0.5 * np.pi] + [np.full(7, upper)] * 3, axis=-1)
    v0 = np.asarray(_motion_and_power(family, starts))
    score = np.abs(v0[:, 0]) / (v0[:, 3] if objective == "efficiency" else 1.0)
    i = int(np.argmax(score))
    params = starts[i].copy()
    params[:3] *= np.sign(v0[i, 0])
    v, jac = map(np.asarray, _motion_and_power_jac(family, params))
    value, grad = _objective(objective, v, jac)
    delta = 0.2
    for _ in range(int(iterations)):
        frac = params[3:]
        held = ((frac >= upper - 1e-12) & (grad[3:] > 0)) | ((frac <= lower + 1e-12) & (grad[3:] < 0))
        free = np.concatenate([np.ones(3, bool), ~held])
        jc, g = jac[1:3][:, free], grad[free]
        pinv = np.linalg.pinv(jc, rcond=1e-8)
        tangent = g - pinv @ (jc @ g)
        norm = np.linalg.norm(tangent)
        if norm * delta <= 1e-10 * abs(value):
            break
        trial = params.copy()
        trial[free] += -pinv @ v[1:3] + delta * tangent / norm
        trial[3:] = np.clip(trial[3:], lower, upper)
        t_v, t_jac = map(np.asarray, _motion_and_power_jac(family, trial))
        t_value, t_grad = _objective(objective, t_v, t_jac)
        if t_value > value and np.max(np.abs(t_v[1:3])) <= 1e-3 * t_v[0]:
            params, v, jac, value, grad, delta = trial, t_v, t_jac, t_value, t_grad, min(1.5 * delta, 0.5)
        else:
            delta *= 0.5
    cos, sin = _straight_members(family, params)
    return cos, sin, params
