"""Small-amplitude theory: the seed's closed forms (corrected) and their generalisation.

**The seed's surrogate** (its eqs. A-B, D, eqn-X-theta, eqn-X-final, circle, V), for an
equilateral mean triangle of side `L` at first order in `delta = 3R/(4L)`:

    V_bar = (delta L / 9) (A a^ + B a^'),   Omega = D,   |V_bar| = delta L sqrt(A^2 + B^2) / 9,

with (absolute coefficients, so `eps` is folded in; `w_xy = <x~ y~_tau>` in units of `L^2`)

    A = (sqrt3/2) <(l~ + k~) m~_tau>        = (sqrt3/2) (w_lm - w_mk)          (as printed)
    B = (1/2) <l~ m~_tau + m~ k~_tau - 2 k~ l~_tau>                            (printed: opposite sign)
    D = +(4/(3 sqrt3)) <l~ m~_tau + k~ l~_tau + m~ k~_tau>                     (printed: opposite sign)

**Corrections to the printed text** (found by the full simulation and confirmed by
re-deriving; `tests/test_theory.py` checks each):

1. eq. (A-B), `B`: the printed `B = (1/2)<2 k~ l~_tau - l~ m~_tau - m~ k~_tau>` has the wrong
   sign. The seed's own eq. (eqn-X-3), written in medians `a~, b~, c~`, is right; converting
   it with `a~ = (sqrt3/9)(2k~ + 2l~ - m~)` (and cyclically) gives the sign above. The
   fixed-angle example (`B = 3<l~ k~_tau>/2`, motion along `m_bar`) and eq. (D1) for `B`
   already carry the right sign.
2. eq. (eqn-theta-2) lacks a minus sign: torque balance at `O(delta^0)`,
   `sum a x a_t = 0`, averages to `sum a_bar x a_bar_s = -<sum a~ x a~_tau>`. The sign
   propagates to eqs. (eqn-theta-3), (D), (D1) and (circle): with the stated conventions
   (counter-clockwise labelling, `theta` the angle of `a`), `D` is positive for a wave
   running k -> l -> m. The printed eq. (eqn-theta-3) also repeats a term; the right form is
   `theta_bar_s = (4/sqrt3) <a~ b~_tau + b~ c~_tau + c~ a~_tau>`.
3. The law of cosines before eq. (D1): `m~ = (k~ + l~ + sqrt3 phi~)/2`, not
   `(k~ + l~ + sqrt3 phi~/2)/2`. So every `phi~` term of eq. (D1) and of the isosceles
   example is too small by a factor 2: `A = (3/4)<(l~ + k~) phi~_tau>`,
   `B = (1/2)<-3 k~ l~_tau + (sqrt3/2)(l~ - k~) phi~_tau>`, `D = (2/3)<(l~ - k~) phi~_tau>`,
   and for `k~ = l~`, `A = sqrt3 <k~ m~_tau> = (3/2)<l~ phi~_tau>`.
4. After eq. (circle) the radius reads `delta sqrt(A^2+B^2)/9 Omega`; it is
   `delta L sqrt(A^2+B^2)/(9 |D|)` (equal to the printed form only with `eps` folded into
   the coefficients, as here).

The mean velocity of the surrogate lives in the seed's *mean* body axes (`a^` at the mean
angle `theta_bar`); compare it with `PeriodSummary.velocity_mean_axes`.

**The generalisation** (`small_amplitude`), for any mean triangle and any model, exact in
`delta`: the twist is linear in the shape rate, `xi = A(q) q_dot`, with `A` the local
connection. To second order in the amplitude the per-period map is `exp(2 pi xi_bar)` with

    xi_bar = (1/2) sum_ij F_ji <q~_j q~_i,tau>,
    F_ji = d_j A_i - d_i A_j + [A_j, A_i],   [x, y] = (w_x J v_y - w_y J v_x, 0),

the curvature of the connection (`A_i` the i-th column, a body twist; the bracket is the
se(2) bracket, with this sign because body velocities compose on the right). With the
dissipation metric `G(q_bar)`, `<P> = sum_n n^2 (c_n^T G c_n + s_n^T G s_n) / 2`.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._core._gait import Gait
from .._core._robot import Robot
from .._core._solve import dissipation_metric, local_connection
from .._typing import Array, Float
from .._core._validate import is_traced

SQRT3 = float(np.sqrt(3.0))


def averages(gait: Gait) -> Float[Array, "... 3 3"]:
    """`W[j, i] = <q~_j q~_i,tau>` from the Fourier coefficients (no quadrature):
    `W = (1/2) sum_n n (c_j,n s_i,n - s_j,n c_i,n)`; antisymmetric."""
    n = jnp.arange(1, gait.harmonics + 1, dtype=jnp.float64)
    cs = jnp.einsum("n,...jn,...in->...ji", n, gait.cos, gait.sin)
    return 0.5 * (cs - jnp.swapaxes(cs, -1, -2))


class SeedSurrogate(eqx.Module):
    """The seed's closed forms, corrected (see module docstring). Velocities in units of
    `L omega` along the seed's mean body axes `(a^, a^')`; `omega` in units of `omega`."""

    A: Float[Array, "..."]
    B: Float[Array, "..."]
    D: Float[Array, "..."]
    velocity: Float[Array, "... 2"]
    omega: Float[Array, "..."]
    speed: Float[Array, "..."]  # eq. (V)
    radius: Float[Array, "..."]  # circle radius delta L sqrt(A^2 + B^2) / (9 |D|)


def _require_equilateral(gait: Gait):
    if is_traced(gait):
        return
    mean = np.asarray(gait.mean)
    spread = np.abs(mean - mean.mean(axis=-1, keepdims=True)).max()
    if spread > 1e-9 * np.abs(mean).max():
        raise ValueError(
            "the seed's surrogate holds only for an equilateral mean triangle "
            f"(kbar = lbar = mbar); got mean sides {mean.tolist()}; use trijax.small_amplitude"
        )


def paper_surrogate(gait: Gait, robot: Robot, *, as_printed: bool = False) -> SeedSurrogate:
    """The seed's `A`, `B`, `D` and its predicted mean velocity, `Omega`, speed and circle
    radius for `gait` (equilateral mean triangle only: a `ValueError` otherwise, when called
    eagerly), under trijax's conventions.

    Pure, jittable, vmappable and differentiable; costs a few flops per gait. With
    `as_printed=True` the signs of `B` and `D` are those printed in the text (wrong: see the
    module docstring), for comparison.
    """
    _require_equilateral(gait)
    return _paper_surrogate(gait, robot, as_printed)


@functools.partial(jax.jit, static_argnames=("as_printed",))
def _paper_surrogate(gait: Gait, robot: Robot, as_printed: bool) -> SeedSurrogate:
    length = gait.length_scale
    w = averages(gait) / (length**2)[..., None, None]
    w_kl, w_lm, w_mk = w[..., 0, 1], w[..., 1, 2], w[..., 2, 0]
    a = 0.5 * SQRT3 * (w_lm - w_mk)
    b = 0.5 * (w_lm + w_mk - 2.0 * w_kl)
    d = 4.0 / (3.0 * SQRT3) * (w_kl + w_lm + w_mk)
    if as_printed:
        b, d = -b, -d
    delta = robot.delta(gait)
    scale = delta * length / 9.0
    speed = scale * jnp.hypot(a, b)
    return SeedSurrogate(
        A=a,
        B=b,
        D=d,
        velocity=jnp.stack([scale * a, scale * b], axis=-1),
        omega=d,
        speed=speed,
        radius=speed / jnp.abs(d),
    )


def se2_bracket(x, y):
    """Lie bracket of body twists `(v, w)`: `(w_x J v_y - w_y J v_x, 0)`."""
    jvx = jnp.stack([-x[..., 1], x[..., 0]], -1)
    jvy = jnp.stack([-y[..., 1], y[..., 0]], -1)
    v = x[..., 2:3] * jvy - y[..., 2:3] * jvx
    return jnp.concatenate([v, jnp.zeros_like(v[..., :1])], -1)


class Connection(eqx.Module):
    """Local geometry of shape space at a mean shape: connection `A` (`[twist, side]`), its
    curvature `F` (`[twist, j, i]`, antisymmetric in `j, i`) and the dissipation metric `G`."""

    A: Float[Array, "... 3 3"]
    F: Float[Array, "... 3 3 3"]
    G: Float[Array, "... 3 3"]


@jax.jit
def connection(mean, robot: Robot) -> Connection:
    """Connection, curvature and metric at mean sides `mean` (`(..., 3)`), by autodiff."""

    def one(q):
        conn = lambda x: local_connection(x, robot.radius, robot.model)  # noqa: E731
        a = conn(q)
        da = jax.jacfwd(conn)(q)  # [twist, i, j] = d A_i / d q_j
        curl = jnp.swapaxes(da, -1, -2) - da  # [twist, j, i] = d_j A_i - d_i A_j
        br = se2_bracket(a.T[:, None, :], a.T[None, :, :])  # [j, i, twist] = [A_j, A_i]
        f = curl + jnp.moveaxis(br, -1, 0)
        return Connection(A=a, F=f, G=dissipation_metric(q, robot.radius, robot.model))

    mean = jnp.asarray(mean, jnp.float64)
    fn = one
    for _ in mean.shape[:-1]:
        fn = jax.vmap(fn)
    return fn(mean)


class SmallAmplitude(eqx.Module):
    """Second-order (in amplitude) prediction, exact in `delta`, any mean triangle/model.
    Body-frame components at `tau = 0`, as `trijax.mean_motion`."""

    twist: Float[Array, "... 3"]  # xi_bar = (V_x, V_y, Omega)
    velocity: Float[Array, "... 2"]
    omega: Float[Array, "..."]
    speed: Float[Array, "..."]
    radius: Float[Array, "..."]
    mean_power: Float[Array, "..."]
    net: Float[Array, "... 3"]  # exp(2 pi xi_bar): the predicted per-period map


def small_amplitude(gait: Gait, robot: Robot, conn: Connection | None = None) -> SmallAmplitude:
    """The generalised small-amplitude theory for `gait` (module docstring). `conn` may be
    passed to reuse a precomputed `connection(gait.mean, robot)` across many gaits."""
    return _small_amplitude(gait, robot, connection(gait.mean, robot) if conn is None else conn)


@jax.jit
def _small_amplitude(gait: Gait, robot: Robot, conn: Connection) -> SmallAmplitude:
    from .._core._se2 import exp

    w = averages(gait)
    twist = 0.5 * jnp.einsum("...xji,...ji->...x", conn.F, w)
    n2 = jnp.arange(1, gait.harmonics + 1, dtype=jnp.float64) ** 2
    power = 0.5 * (
        jnp.einsum("n,...in,...ij,...jn->...", n2, gait.cos, conn.G, gait.cos)
        + jnp.einsum("n,...in,...ij,...jn->...", n2, gait.sin, conn.G, gait.sin)
    )
    speed = jnp.hypot(twist[..., 0], twist[..., 1])
    return SmallAmplitude(
        twist=twist,
        velocity=twist[..., :2],
        omega=twist[..., 2],
        speed=speed,
        radius=speed / jnp.abs(twist[..., 2]),
        mean_power=power,
        net=exp(2.0 * jnp.pi * twist),
    )


# --------------------------------------------------------------------------------------
# Closed-form optimal strokes at small amplitude
# --------------------------------------------------------------------------------------

OBJECTIVES = ("speed", "speed-zero-rotation", "rotation", "pure-rotation")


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
      (or, with `direction = (e_x, e_y)` in body axes, `u ~ e_x m_x + e_y m_y`; when the top
      singular value is double, as for the equilateral triangle, every direction is optimal
      and the one along the body x-axis is returned);
    - `"speed-zero-rotation"`: the same restricted to `u _|_ m_Omega`;
    - `"rotation"`: `u ~ m_Omega`;
    - `"pure-rotation"`: `u ~ m_x x m_y` (no translation).

    Returns the gait at peak relative side amplitude `amplitude` and the optimal ratio.
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {OBJECTIVES}")
    mean = jnp.asarray(mean, jnp.float64)
    if mean.shape != (3,):
        raise ValueError(f"mean must be the three mean sides, got shape {mean.shape}")
    d = None if direction is None else jnp.asarray(direction, jnp.float64)
    return _optimal_stroke(mean, robot, jnp.asarray(amplitude, jnp.float64), d, objective)


@functools.partial(jax.jit, static_argnames=("objective",))
def _optimal_stroke(mean, robot, amplitude, direction, objective):
    conn = connection(mean, robot)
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
    pred = small_amplitude(gait, robot, conn)
    value = (jnp.abs(pred.omega) if objective in ("rotation", "pure-rotation") else pred.speed) / pred.mean_power
    return OptimalStroke(gait=gait, value=value, twist=pred.twist, mean_power=pred.mean_power, objective=objective)


# --------------------------------------------------------------------------------------
# Where the surrogates can be trusted
# --------------------------------------------------------------------------------------


class SurrogateErrors(eqx.Module):
    """Relative errors of the surrogates against the full simulation on an `(eps, delta)`
    grid (`[i, j]` is `eps[i]`, `delta[j]`). `*_velocity`: `|V_pred - V_sim| / |V_sim|`;
    `*_omega`: `|Omega_pred - Omega_sim| / |Omega_sim|`, or NaN where the simulated rotation
    vanishes by symmetry (`|Omega_sim| < 1e-9 eps^2`); `seed` / `theory`: the larger of the
    two. The seed surrogate is compared in its mean axes (`velocity_mean_axes`), the
    generalised theory in the body axes at `tau = 0`. `seed` is NaN for a non-equilateral
    mean triangle."""

    eps: Float[Array, " E"]
    delta: Float[Array, " D"]
    seed_velocity: Float[Array, "E D"]
    seed_omega: Float[Array, "E D"]
    theory_velocity: Float[Array, "E D"]
    theory_omega: Float[Array, "E D"]

    @property
    def seed(self):
        return jnp.fmax(self.seed_velocity, self.seed_omega)

    @property
    def theory(self):
        return jnp.fmax(self.theory_velocity, self.theory_omega)


def surrogate_errors(shape: Gait, eps, delta, model: str = "oseen-linear", *, nodes: int | None = None) -> SurrogateErrors:
    """Relative error of `paper_surrogate` and `small_amplitude` against `period_summary`
    for the gait `shape` rescaled to peak relative amplitude `eps[i]`, robot with
    `delta[j] = 3R/(4L)`, all in one vmapped evaluation."""
    from .._core._period import _period_summary, _prepare
    from .._core._validate import validate

    eps = jnp.asarray(eps, jnp.float64)
    delta = jnp.asarray(delta, jnp.float64)
    unit = jnp.asarray(shape.amplitude(4096))
    factor = (eps / unit)[:, None, None]
    gaits = Gait(jnp.broadcast_to(shape.mean, eps.shape + (3,)), factor * shape.cos, factor * shape.sin)
    length = shape.length_scale
    radii = 4.0 * delta * length / 3.0
    validate(gaits, Robot(float(jnp.max(radii)), model))
    nodes = _prepare(gaits, Robot(float(jnp.max(radii)), model), nodes)
    equilateral = bool(np.ptp(np.asarray(shape.mean)) <= 1e-9 * float(np.max(np.asarray(shape.mean))))
    floor = 1e-9 * (eps / length) ** 2  # below this a simulated rotation is zero by symmetry

    def for_radius(gaits, radius):
        robot = Robot(radius, model)
        sim = _period_summary(gaits, robot, nodes)
        th = small_amplitude(gaits, robot)
        vs = sim.mean.velocity
        om = sim.mean.omega
        rel_v = lambda p, v: jnp.linalg.norm(p - v, axis=-1) / jnp.linalg.norm(v, axis=-1)  # noqa: E731
        rel_o = lambda p: jnp.where(jnp.abs(om) > floor, jnp.abs(p - om) / jnp.abs(om), jnp.nan)  # noqa: E731
        out = [rel_v(th.velocity, vs), rel_o(th.omega)]
        if equilateral:
            sp = paper_surrogate(gaits, robot)
            out = [rel_v(sp.velocity, sim.velocity_mean_axes), rel_o(sp.omega)] + out
        else:
            out = [jnp.full_like(out[0], jnp.nan)] * 2 + out
        return out

    batched = jax.jit(jax.vmap(for_radius, in_axes=(None, 0)))
    sv, so, tv, to = (x.T for x in batched(gaits, radii))
    return SurrogateErrors(eps=eps, delta=delta, seed_velocity=sv, seed_omega=so, theory_velocity=tv, theory_omega=to)
