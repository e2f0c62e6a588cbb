"""The coarse-grained per-period stochastic map: long Brownian trajectories, period by period.

Over one period the deterministic motion is the exact per-period rigid motion `G`
(`trijax.net_motion`; the body twist is periodic and left-invariant, so
`g(tau + 2 pi) = g(tau) G` whatever `g(tau)`). To first order in `kT`, a body-frame noise
kick `delta` at time `s` of the period, `g0(s) exp(delta)`, is carried to the period's end
by the same left-invariant flow, `g0(s) exp(delta) g0(s)^-1 G = exp(Ad_g0(s) delta) G`, so
over the period

    g_(k+1) = g_k exp(eta_k) G,     eta_k ~ N(0, Sigma),
    Sigma = 2 kT int_0^(2 pi) Ad_g0(s) M_b(q(s)) Ad_g0(s)^T ds,

with `g0(s) = (Z(s), theta(s))` the deterministic pose within the period (from the start
pose), `Ad_(x, theta) = [[Rot(theta), -J x], [0, 1]]` and `M_b` the body-frame rigid
mobility (`_mobility`): the stroke-averaged mobility seen from the frame at the period's
start. The group exponential of a zero-mean Gaussian reproduces the Ito drift
(`E[exp(eta)]` translates by `J Sigma_vtheta / 2`, the `kT Rot J c` drift of the resolved
SDE integrated over the period), so the map needs no separate drift term.

**Validity.** The map keeps the noise to first order inside a period: the rotation it
neglects within a period is the rotational variance per period, `Sigma_thth = 4 pi D_r`,
so the map's moments are off by `O(Sigma_thth)` relative (the orientation of the stroke
smeared within a period); `PeriodNoise.rotation_variance` reports it and it must be small
(the benchmark and the tests measure the error against the resolved SDE).

**Quadrature.** `theta(s)` and `Z(s) = int_0^s exp(i Omega_bar u) g(u) du` (`g` periodic,
`_period`) are exact on the nodes for a band-limited twist (`Z_j = sum_n g_n
E(Omega_bar + n, tau_j)`, `E(a, t) = t exp(i a t/2) sinc(a t / 2 pi)`); the integrand of
`Sigma` is periodic up to the transport `Ad_g0`, so the trapezoidal rule on `[0, 2 pi]`
(end value `Ad_G M_b(0) Ad_G^T`) has an error `O(h^2 |xi_bar|)`, far below `O(Sigma_thth)`.

**Long-time motion** (`PeriodNoise.abp`): about the centre of mobility of `Sigma` the
rotation noise is uncorrelated with the translation noise and the map is an active
Brownian particle with `D = tr Sigma_vv / (8 pi)`, `D_r = Sigma_thth / (4 pi)`, speed
`V` and rotation rate `Omega` of the mean motion about that point, whose long-time
diffusivity is `D + V^2 D_r / (2 (D_r^2 + Omega^2))` (straight: `D + V^2 / (2 D_r)`).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core import _fourier
from .._core._gait import Gait
from .._core._guard import diagnose, guard, kernel_mode, mode_for, raise_invalid
from .._core._period import _antiderivative, _over_batch, check_nodes, motion_from_twist
from .._core._robot import Robot
from .._core._sharding import local_part
from .._core._se2 import PERIOD, compose, inverse, log as se2_log
from .._core._solve import solve_components
from .._core._trig import cos_sin, sinc
from .._core._validate import is_traced, validate as validate_gait
from .._precision import as_float64, require_float64
from .._typing import Array, Float, Motion
from ._mobility import _centre_of_mobility, rigid_mobility, shift_mobility
from ._observables import PoseEnsemble


class PeriodNoise(eqx.Module):
    """Per-period stochastic map of a gait at temperature `kT` (module docstring)."""

    net: Motion  # (..., 3) exact per-period rigid motion G
    covariance: Float[Array, "... 3 3"]  # Sigma of eta (start frame, about the start centroid)
    cholesky: Float[Array, "... 3 3"]  # lower Cholesky factor of Sigma
    mobility: Float[Array, "... 3 3"]  # stroke average of the body-frame M_b (centroid)
    kT: Float[Array, ""]

    @property
    def rotation_variance(self) -> Float[Array, "..."]:
        """`Sigma_thth = 4 pi D_r`: the map is valid for `Sigma_thth << 1`."""
        return self.covariance[..., 2, 2]

    def abp(self):
        """`(D, D_r, V, Omega)` of the equivalent active Brownian particle, about the centre
        of mobility of `Sigma` (module docstring)."""
        sigma = self.covariance
        p = _centre_of_mobility(sigma)  # unchecked: NaN rows of `check=False` stay NaN
        star = shift_mobility(sigma, p)
        h = jnp.concatenate([p, jnp.zeros_like(p[..., :1])], axis=-1)
        g = compose(compose(inverse(h), self.net), h)
        xi = se2_log(g) / PERIOD
        d = (star[..., 0, 0] + star[..., 1, 1]) / (4.0 * PERIOD)
        return d, sigma[..., 2, 2] / (2.0 * PERIOD), jnp.hypot(xi[..., 0], xi[..., 1]), xi[..., 2]

    def abp_diffusivity(self) -> Float[Array, "..."]:
        """`D + V^2 D_r / (2 (D_r^2 + Omega^2))`: the long-time diffusivity of `abp()` (NaN
        in the rows that `check=False` made NaN)."""
        return _abp_diffusivity(*self.abp())


def _check_abp(what: str, ballistic: bool = False, **values) -> None:
    """Eagerly: `ValueError` unless the diffusivities, speed and time are finite and `>= 0`,
    the rotation rate finite, and, unless `ballistic` is allowed, `D_r` and `Omega` not both
    zero for a moving particle (ballistic: no finite long-time diffusivity)."""
    if any(isinstance(x, jax.core.Tracer) for x in values.values()):
        return
    checks.values(what, ">= 0", **{k: x for k, x in values.items() if k != "omega"})
    checks.values(what, None, omega=values.get("omega"))
    v = {k: np.asarray(x, dtype=np.float64) for k, x in values.items()}
    if not ballistic and ((v["d_r"] == 0) & (v["omega"] == 0) & (v["v"] != 0)).any():
        raise ValueError(f"{what}: d_r and omega are both 0 for a moving particle: it is ballistic, with no "
                         "finite long-time diffusivity")


def abp_diffusivity(d, d_r, v, omega):
    """Long-time diffusivity of a (chiral) active Brownian particle in the plane. Called
    eagerly, `d`, `d_r`, `v` must be finite and `>= 0`, `omega` finite (`_check_abp`)."""
    _check_abp("abp_diffusivity", d=d, d_r=d_r, v=v, omega=omega)
    return _abp_diffusivity(d, d_r, v, omega)


def _abp_diffusivity(d, d_r, v, omega):
    w2 = d_r * d_r + omega * omega
    # D_r = Omega = 0: a still particle diffuses with `d`, a moving one is ballistic (inf).
    return d + jnp.where(w2 == 0, jnp.where(v == 0, 0.0, jnp.inf), v * v * d_r / (2.0 * jnp.where(w2 == 0, 1.0, w2)))


def abp_msd(t, d, d_r, v, omega=0.0):
    """Mean-square displacement of a chiral active Brownian particle in the plane
    (translational diffusivity `d`, rotational `d_r`, speed `v`, rotation rate `omega`):

        4 d t + 2 v^2 / w^4 [w^2 d_r t + omega^2 - d_r^2
                             + exp(-d_r t) ((d_r^2 - omega^2) cos(omega t) - 2 d_r omega sin(omega t))],

    `w^2 = d_r^2 + omega^2` (for `omega = 0`: `4 d t + 2 v^2/d_r^2 (d_r t - 1 + exp(-d_r t))`).
    Called eagerly, the times must be `>= 0` and the rest as for `abp_diffusivity`; at
    `D_r = Omega = 0` the particle is ballistic, `4 d t + v^2 t^2`."""
    _check_abp("abp_msd", ballistic=True, t=t, d=d, d_r=d_r, v=v, omega=omega)
    t = jnp.asarray(t, jnp.float64)
    w2 = d_r * d_r + omega * omega
    e = jnp.exp(-d_r * t)
    active = w2 * d_r * t + omega * omega - d_r * d_r + e * (
        (d_r * d_r - omega * omega) * jnp.cos(omega * t) - 2.0 * d_r * omega * jnp.sin(omega * t))
    # D_r = Omega = 0: ballistic, `v^2 t^2` (0/0 in the general form).
    ballistic = w2 == 0
    w4 = jnp.where(ballistic, 1.0, w2 * w2)
    return 4.0 * d * t + jnp.where(ballistic, v * v * t * t, 2.0 * v * v * active / w4)


def _ad(x, y, theta):
    """`Ad_(x, theta)` as a `(..., 3, 3)` array."""
    c, s = jnp.cos(theta), jnp.sin(theta)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, y], -1), jnp.stack([s, c, -x], -1), jnp.stack([z, z, o], -1)], -2)


def _centroid_path(omega_bar, g_hat, nodes: int):
    """`Z_j = sum_n g_n E(Omega_bar + n, tau_j)` on the `nodes` nodes (module docstring),
    the Nyquist coefficient split evenly between `+-N/2` as in `_period`.

    With `E(a, t) = (exp(i a t) - 1) / (i a)` and `c_n = g_n / (i (Omega_bar + n))`,
    `Z_j = exp(i Omega_bar tau_j) sum_n c_n exp(i n tau_j) - sum_n c_n`: one inverse FFT
    instead of `N^2` values of `E`. The one mode `m` nearest `-Omega_bar` (where
    `Omega_bar + m` may vanish) is left out of `c` and added as `g_m E(Omega_bar + m, tau_j)`
    in the closed form with `sinc`; every other `|Omega_bar + n| >= 1/2`."""
    tau = 2.0 * np.pi * np.arange(nodes) / nodes
    freq = np.fft.fftfreq(nodes, d=1.0 / nodes)
    half = nodes // 2
    a = omega_bar + freq
    near = jnp.argmin(jnp.abs(a))
    is_near = np.arange(nodes) == near
    inv = jnp.where(freq == -half, 0.5 * (1.0 / (1j * (omega_bar - half)) + 1.0 / (1j * (omega_bar + half))),
                    1.0 / (1j * jnp.where(is_near, 1.0, a)))
    c = jnp.where(is_near, 0.0, g_hat * inv)
    a_near = a[near]
    e_near = tau * jnp.exp(0.5j * a_near * tau) * sinc(a_near * tau / (2.0 * np.pi))
    return jnp.exp(1j * omega_bar * tau) * (nodes * jnp.fft.ifft(c)) - jnp.sum(c) + g_hat[near] * e_near


def _one_gait(gait: Gait, robot: Robot, nodes: int):
    """`(net, int Ad M_b Ad^T ds, <M_b>)` of one gait (module docstring), and its run-time
    `Diagnosis` (`_guard`: the sides at the nodes, a finite result)."""
    sides, rates = _fourier.at_nodes(gait.mean, gait.cos, gait.sin, nodes)
    vx, vy, om = solve_components(sides, rates, robot)[0]
    net = motion_from_twist(vx, vy, om)
    tau = 2.0 * np.pi * np.arange(nodes) / nodes
    omega_bar = jnp.mean(om)
    theta_p = _antiderivative(om - omega_bar)
    g = jnp.exp(1j * theta_p) * (vx + 1j * vy)
    z = _centroid_path(omega_bar, jnp.fft.fft(g) / nodes, nodes)
    mob = rigid_mobility(jnp.stack(sides, axis=-1), robot)  # (N, 3, 3)
    ad = _ad(z.real, z.imag, omega_bar * tau + theta_p)
    f = ad @ mob @ jnp.swapaxes(ad, -1, -2)
    ad_end = _ad(net[0], net[1], net[2])
    f_end = ad_end @ mob[0] @ ad_end.T
    h = 2.0 * np.pi / nodes
    integral = h * (jnp.sum(f, axis=0) + 0.5 * (f_end - f[0]))
    out = (net, 0.5 * (integral + integral.T), jnp.mean(mob, axis=0))
    return out, diagnose(gait, sides, robot, result=out[:2])


@functools.partial(jax.jit, static_argnames=("nodes", "mode"))
def _period_noise(gait, robot, kT, nodes, mode):
    (net, integral, mob), diag = _over_batch(lambda g: _one_gait(g, robot, nodes), gait)
    cov = 2.0 * kT * integral
    net, cov, chol, mob = guard((net, cov, jnp.linalg.cholesky(cov), mob), diag, mode, robot.radius, nodes,
                                "period_noise")
    return PeriodNoise(net=net, covariance=cov, cholesky=chol, mobility=mob, kT=kT), diag


def period_noise(gait: Gait, robot: Robot, kT, *, nodes: int | None = None, validate: bool = True,
                 check: bool = True) -> PeriodNoise:
    """The per-period stochastic map of `gait` (any batch shape) for `robot` at thermal energy
    `kT` (in `6 pi eta R L^2 omega`, `trijax.thermal_energy`). `nodes`: quadrature nodes
    (default as `net_motion`); `validate`: certify the gait first when called eagerly;
    `check`: the run-time guard of `net_motion` (an invalid gait raises, also under `jit`;
    `check=False`: NaN in its row of every field)."""
    require_float64()
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError("period_noise(gait, robot, kT) needs a trijax.Gait and a trijax.Robot")
    kT = checks.leaf("kT", kT, lambda v: v > 0, "a positive finite scalar")
    nodes = check_nodes(nodes, gait.harmonics)
    if checks.flag("validate", validate) and not is_traced(gait, robot):
        validate_gait(gait, robot)
    mode = mode_for(check, gait, robot, kT)
    noise, diag = _period_noise(gait, robot, kT, nodes, kernel_mode(mode))
    if mode == "flag":
        raise_invalid(local_part(gait), robot, diag, nodes)
    return noise


def _normals(key, shape):
    """Four independent standard normal arrays of `shape` (Box-Muller on 32-bit uniforms,
    tails cut at 6.7 sigma, probability 3e-11; vectorised trigonometry, `_trig`)."""
    bits = jax.random.bits(key, (4,) + shape, jnp.uint32)
    u = (bits.astype(jnp.float64) + 0.5) * (1.0 / 4294967296.0)  # in (0, 1)
    out = []
    for i in (0, 2):
        r = jnp.sqrt(-2.0 * jnp.log(u[i]))
        c, s = cos_sin(2.0 * np.pi * u[i + 1])
        out += [r * c, r * s]
    return out


def _v_factors(a):
    """`sin(a)/a` and `(1 - cos(a))/a` (series below `|a| = 0.05`, error < 1e-17)."""
    c, s = cos_sin(a)
    small = jnp.abs(a) < 0.05
    safe = jnp.where(small, 1.0, a)
    a2 = a * a
    s1 = jnp.where(small, 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0)), s / safe)
    s2 = jnp.where(small, 0.5 * a * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0))), (1.0 - c) / safe)
    return c, s, s1, s2


def _step(state, net, chol, z):
    """`pose exp(L z) G` in components. `state = (X, Y, theta, cos theta, sin theta)`
    (the rotation carried as a unit complex number, turned by `exp(i (a + G_theta))`, so no
    trigonometry of the growing angle), `z` three normal arrays, `net = (G_x, G_y, G_theta,
    cos G_theta, sin G_theta)` and `chol` (`L`) per gait, broadcast over the robots."""
    x, y, th, c, s = state
    eta = [sum(chol[i][j] * z[j] for j in range(i + 1)) for i in range(3)]
    ca, sa, s1, s2 = _v_factors(eta[2])
    # exp(eta) G: translation V(a) eta_v + Rot(a) G_v, rotation a + G_theta
    tx = s1 * eta[0] - s2 * eta[1] + ca * net[0] - sa * net[1]
    ty = s2 * eta[0] + s1 * eta[1] + sa * net[0] + ca * net[1]
    cr, sr = ca * net[3] - sa * net[4], sa * net[3] + ca * net[4]
    return (x + c * tx - s * ty, y + s * tx + c * ty, th + eta[2] + net[2], c * cr - s * sr, s * cr + c * sr)


@functools.partial(jax.jit, static_argnames=("periods", "robots", "save_every"))
def _walk(net, chol, key, pose0, periods, robots, save_every):
    batch = net.shape[:-1]
    shape = batch + (robots,)
    net_b = [net[..., i, None] for i in range(3)] + [jnp.cos(net[..., 2, None]), jnp.sin(net[..., 2, None])]
    chol_b = [[chol[..., i, j, None] for j in range(3)] for i in range(3)]
    # The fast counter-based generator of XLA, seeded from `key`: reproducible from it.
    rbg = jax.random.wrap_key_data(jax.random.bits(key, (4,), jnp.uint32), impl="rbg")
    state = tuple(jnp.broadcast_to(v, shape) for v in (pose0[0], pose0[1], pose0[2], jnp.cos(pose0[2]), jnp.sin(pose0[2])))

    def one(state, k):
        z = _normals(jax.random.fold_in(rbg, k), shape)
        return _step(state, net_b, chol_b, z), None

    def block(state, j):
        state, _ = jax.lax.scan(one, state, j * save_every + jnp.arange(save_every))
        return state, jnp.stack(state[:3], axis=-1)

    _, saved = jax.lax.scan(block, state, jnp.arange(periods // save_every))
    saved = jnp.concatenate([jnp.stack(state[:3], axis=-1)[None], saved], axis=0)  # (S + 1, ..., R, 3)
    return jnp.moveaxis(saved, 0, -2)  # (..., R, S + 1, 3)


class Walk(PoseEnsemble):
    """Poses of the per-period map at period starts: `times` `(S,)` (in `1/omega`), `poses`
    `(..., R, S, 3)`."""


def random_walk(noise: PeriodNoise, key, periods: int, robots: int, *, save_every: int = 1,
                initial_pose=(0.0, 0.0, 0.0)) -> Walk:
    """`robots` independent realisations of the per-period map over `periods` periods, for
    every gait of `noise`, saved every `save_every` periods (from period 0). Reproducible
    from `key` (period `k` draws from `fold_in(key, k)`, so the saving does not change the
    paths; the draws use XLA's counter-based generator `"rbg"` seeded from `key`)."""
    if not isinstance(noise, PeriodNoise):
        raise ValueError(f"random_walk needs a trijax.PeriodNoise (tj.period_noise), got {type(noise).__name__}")
    for name, v in (("periods", periods), ("robots", robots), ("save_every", save_every)):
        checks.integer(name, v)
    if periods % save_every:
        raise ValueError(f"periods ({periods}) must be a multiple of save_every ({save_every})")
    pose0 = as_float64(initial_pose, "initial_pose")
    if pose0.shape != (3,):
        raise ValueError(f"initial_pose must be one pose (x, y, theta), shape (3,), got {pose0.shape}")
    checks.values("random_walk", None, initial_pose=pose0)
    poses = _walk(noise.net, noise.cholesky, checks.key(key), pose0, int(periods), int(robots), int(save_every))
    times = PERIOD * save_every * jnp.arange(periods // save_every + 1)
    return Walk(times=times, poses=poses)
