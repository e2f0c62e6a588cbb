"""Gaits that can follow one another: a family through a base shape, and transitions.

The rods cannot jump, so a gait may follow another only where their shapes meet. A
`Family` holds the gaits whose sides at `tau = 0` (hence at `tau = 2 pi`) equal a chosen
base shape `q0`:

    side_i(tau) = mean_i + sum_n c_in cos(n tau) + s_in sin(n tau),
    mean_i = q0_i - sum_n c_in                  (so side_i(0) = q0_i for any c, s).

The mean is shifted rather than the coefficients constrained: any `(c, s)` is a member,
and a single harmonic already spans every ellipse through `q0` (six parameters; its area
vector sets the three components of the mean twist at second order, `_stroke`).

**Composition.** The pose `g` obeys `dg/dtau = g xi(q, q_dot)`: the body twist depends on
the current shape and its rate only. A sequence of whole periods of member gaits has a
continuous shape (`q = q0` at every period boundary; the rate may jump, which changes
nothing for the pose, a solution of a first-order equation with bounded right-hand side).
Starting each period at `q0` in the body frame of `q0`, period `k` maps the pose by the
per-period rigid motion `G_k` of its gait (`trijax.net_motion`, the seed's eqs.
eqn-X-2, eqn-theta-2 integrated exactly), so

    g_N = g_0 G_1 G_2 ... G_N         (`trijax.compose_motions`, left to right),

exactly: no averaging over periods, no small-amplitude assumption. `continuity_gap`
measures the shape jump between two gaits (zero for members), and the tests check the
product against a diffrax integration of the same sequence.

**Amplitude bound.** `Family.bounded` maps raw parameters to coefficients with
`sum_n |(c_in, s_in)| < eps q0_i` (a `tanh` squashing, as `GaitSpace`), so the side stays
within `q0_i (1 +- 2 eps)` (`|c (cos - 1) + s sin| <= 2 |(c, s)|` per harmonic); the
constructor checks that this whole box is valid triangles of the robot's spheres.

**Transitions** between gaits that do not share a shape (`transition`): the sides move
along the straight segment from one shape to the other, `q(tau) = (qa + qb)/2 +
(qa - qb)/2 cos tau`, for half a period (`tau` in `[0, pi]`). The set of valid sides (each
above `2R`, triangle inequalities with margin) is convex, so the segment between two valid
shapes is valid. The pose change is integrated with `trijax.simulate` (sampled at
`tau = pi`); the energy is half the energy of the reciprocal full period, since the power
`q_dot^T G(q) q_dot` is the same on the way back (time reversal), which `period_summary`
gives.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core._gait import Gait
from .._core._period import period_summary
from .._core._robot import Robot
from .._core._se2 import PERIOD, compose
from .._core._validate import is_traced
from .._optim._space import max_feasible_eps
from .._precision import as_float64, on_host, xp_of
from .._typing import Array, Float, Motion


class Family(eqx.Module):
    """Gaits of `robot` through the base shape `base` (sides `(k, l, m)` at `tau = 0`),
    `harmonics` harmonics, coefficients bounded by `sum_n |(c_in, s_in)| < eps base_i`
    (module docstring).

    `base`, `eps` and the robot's radius are array leaves (changing them does not
    recompile); `harmonics` is structure.
    """

    robot: Robot
    base: Float[Array, "3"]
    eps: Float[Array, ""]
    harmonics: int = eqx.field(static=True)

    def __init__(self, robot: Robot, base=(1.0, 1.0, 1.0), eps: float = 0.1, harmonics: int = 1,
                 margin: float = 0.01, gap: float = 0.0):
        if not isinstance(robot, Robot):
            raise ValueError(f"robot must be a trijax.Robot, got {type(robot).__name__}")
        checks.integer("harmonics", harmonics)
        base = as_float64(base, "base")
        eps = as_float64(eps, "eps")
        if not is_traced(base, eps, robot):
            b = np.asarray(base)
            if b.shape != (3,) or not np.all(np.isfinite(b)) or np.any(b <= 0):
                raise ValueError(f"base must be three positive finite sides (k, l, m), got {b.tolist()}")
            e = checks.number("eps", eps, "(0, 0.5)")
            feasible = max_feasible_eps(b, robot, gap, margin)
            if 2.0 * e > feasible:
                raise ValueError(
                    f"eps = {e:g} lets the sides reach base (1 +- {2 * e:g}), outside the valid triangles of "
                    f"this robot (R = {float(robot.radius):.4g}) about base {b.tolist()}: the largest eps is "
                    f"{max(feasible, 0.0) / 2:.4g}")
        self.robot = robot
        self.base = base
        self.eps = eps
        self.harmonics = int(harmonics)

    def gait(self, cos, sin) -> Gait:
        """The member with coefficients `cos`, `sin` (`(..., 3, H)`): mean `base - sum_n cos_n`."""
        cos, sin = as_float64(cos, "cos"), as_float64(sin, "sin")
        if cos.ndim < 2 or cos.shape[-2] != 3 or sin.shape != cos.shape:
            raise ValueError(f"Family.gait: cos and sin must both be (..., 3, H), got {cos.shape} and {sin.shape}")
        return Gait(_mean_through(self.base, cos), cos, sin)

    def member(self, gait: Gait) -> Gait:
        """A gait's oscillation moved into the family: the same `cos`, `sin` (padded to
        `harmonics`), the mean shifted so that the sides at `tau = 0` are `base`. At small
        amplitude `a` this changes the per-period motion by `O(a)` relative (the mean moves
        by `O(a)`); `trijax.match_motion` restores it exactly."""
        if not isinstance(gait, Gait):
            raise ValueError(f"Family.member needs a trijax.Gait, got {type(gait).__name__}")
        g = gait.with_harmonics(max(gait.harmonics, self.harmonics))
        if g.harmonics != self.harmonics:
            raise ValueError(f"the gait has {gait.harmonics} harmonics, the family {self.harmonics}")
        return self.gait(g.cos, g.sin)

    def bounded(self, raw) -> tuple[jax.Array, jax.Array]:
        """Raw parameters `(..., 3, 2, H)` (side, cos/sin, harmonic) -> `(cos, sin)` with
        `sum_n |(c_in, s_in)| = eps base_i tanh(rho_i) < eps base_i`, `rho_i = sum_n |raw_in|`."""
        raw = as_float64(raw, "raw")
        if raw.shape[-3:] != (3, 2, self.harmonics):
            raise ValueError(f"Family.bounded: raw must be (..., 3, 2, {self.harmonics}), got {raw.shape}")
        return _bounded(self.eps, self.base, raw)

    def unbounded(self, cos, sin) -> jax.Array:
        """The inverse of `bounded` (coefficients beyond the bound are pulled to 0.999 of it)."""
        return _unbounded(self.eps, self.base, as_float64(cos, "cos"), as_float64(sin, "sin"))

    def relative_amplitude(self, cos, sin) -> jax.Array:
        """`max_i sum_n |(c_in, s_in)| / (eps base_i)`: below 1 inside the bound."""
        return _relative_amplitude(self.eps, self.base, as_float64(cos, "cos"), as_float64(sin, "sin"))


# The family's arithmetic, one compiled program each: called eagerly (planning, the
# library, figures), its operations written out would each be compiled on their own.


@jax.jit
def _mean_through(base, cos):
    return base - jnp.sum(cos, axis=-1)


@jax.jit
def _bounded(eps, base, raw):
    norms = jnp.sqrt(jnp.sum(raw * raw, axis=-2) + 1e-300)  # (..., 3, H)
    rho = jnp.sum(norms, axis=-1, keepdims=True)[..., None]  # (..., 3, 1, 1)
    scale = eps * base[:, None, None] * jnp.tanh(rho) / rho
    coef = scale * raw
    return coef[..., 0, :], coef[..., 1, :]


@jax.jit
def _unbounded(eps, base, cos, sin):
    coef = jnp.stack([cos, sin], axis=-2)
    r = jnp.sum(jnp.sqrt(jnp.sum(coef * coef, axis=-2)), axis=-1)[..., None, None] / (eps * base[:, None, None])
    r_c = jnp.clip(r, 1e-300, 0.999)
    return coef * (jnp.arctanh(r_c) / (r_c * eps * base[:, None, None])) * jnp.where(r > 0, 1.0, 0.0)


@jax.jit
def _relative_amplitude(eps, base, cos, sin):
    norms = jnp.sqrt(cos ** 2 + sin ** 2)
    return jnp.max(jnp.sum(norms, axis=-1) / (eps * base), axis=-1)


def continuity_gap(first: Gait, second: Gait) -> Float[Array, "..."]:
    """`max_i |side_i of first at tau = 2 pi - side_i of second at tau = 0|`: the jump in
    shape when `second` follows `first` (zero for two members of one family)."""
    if not isinstance(first, Gait) or not isinstance(second, Gait):
        raise ValueError(f"continuity_gap(first, second) needs two trijax.Gait, got {type(first).__name__} "
                         f"and {type(second).__name__}")
    end = first.sides(jnp.array([PERIOD]))[..., 0, :]
    start = second.sides(jnp.array([0.0]))[..., 0, :]
    return jnp.max(jnp.abs(end - start), axis=-1)


class Chain(eqx.Module):
    """A sequence of periods: `poses` `(..., N + 1, 3)` at the period starts (the first
    the start pose), `nets` `(..., N, 3)` the per-period motions, `energy` `(..., N)` the
    energy of each period, `2 pi <P>` (units `6 pi eta R L^2 omega`)."""

    poses: Float[Array, "... N+1 3"]
    nets: Motion
    energy: Float[Array, "... N"]

    @property
    def end(self) -> Motion:
        return self.poses[..., -1, :]


@jax.jit  # one compiled scan per length, not one per call (an eager scan traces its body anew)
def compose_chain(start, nets) -> jax.Array:
    """Poses at the period starts, `start G_1 ... G_k` for `k = 0..N` (`nets` `(N, 3)`)."""
    def step(g, net):
        g = compose(g, net)
        return g, g

    _, poses = jax.lax.scan(step, start, nets)
    return jnp.concatenate([start[None], poses], axis=0)


def members(cos, sin, what: str, harmonics: int | None = None):
    """`(cos, sin)` of a sequence of members as float64 arrays `(N, 3, H)` (with `harmonics`,
    `H` that), finite where concrete, or a `ValueError` naming `what`, the entry and its period."""
    cos, sin = as_float64(cos, f"{what}: cos"), as_float64(sin, f"{what}: sin")
    if cos.ndim != 3 or cos.shape[1] != 3 or cos.shape[0] < 1 or sin.shape != cos.shape or (
            harmonics is not None and cos.shape[2] != harmonics):
        want = f"(N, 3, {harmonics})" if harmonics is not None else "(N, 3, H)"
        raise ValueError(f"{what}: cos and sin must both be {want} (one member per period), got {cos.shape} and "
                         f"{sin.shape}")
    for name, x in (("cos", cos), ("sin", sin)):
        if not isinstance(x, jax.core.Tracer) and not np.isfinite(np.asarray(x)).all():
            bad = np.argwhere(~np.isfinite(np.asarray(x)))[0]
            raise ValueError(f"{what}: {name}[{', '.join(map(str, bad))}] (period {bad[0]}) is not finite")
    return cos, sin


def chain(family: Family, cos, sin, start=(0.0, 0.0, 0.0), *, check: bool = True) -> Chain:
    """The exact motion of `N` consecutive periods of the members `(cos[k], sin[k])`
    (`(N, 3, H)`) from the pose `start` (module docstring: a product of per-period maps).
    Differentiable in `cos`, `sin` and `start`."""
    if not isinstance(family, Family):
        raise ValueError(f"chain needs a trijax.Family, got {type(family).__name__}")
    start = jnp.asarray(start, jnp.float64)
    if start.ndim < 1 or start.shape[-1] != 3:
        raise ValueError(f"chain: start must be a pose (x, y, theta), got shape {start.shape}")
    checks.values("chain", None, start=start)  # when concrete
    # Padded with idle periods (zero strokes: the base shape held, whose per-period map is
    # exactly the identity and whose energy is exactly zero) to a power of two, or a
    # multiple of 256: chains of 17 to 32 periods share one compiled kernel and one scan
    # instead of compiling each length anew; the results are sliced back, unchanged.
    cos, sin = members(cos, sin, "chain")
    n = cos.shape[0]
    size = 1 << max(0, n - 1).bit_length() if n <= 256 else 256 * -(-n // 256)
    pad = [(0, size - n)] + [(0, 0)] * (cos.ndim - 1)
    padded = lambda a: xp_of(a).pad(a, pad)  # noqa: E731
    summary = period_summary(family.gait(on_host(padded, cos), on_host(padded, sin)), family.robot, check=check,
                             validate=False)
    poses, energy = _chain_of(start, summary.net, summary.mean_power)
    return Chain(poses=on_host(lambda a: a[: n + 1], poses), nets=on_host(lambda a: a[:n], summary.net),
                 energy=on_host(lambda a: a[:n], energy))


@jax.jit
def _chain_of(start, nets, mean_power):
    return compose_chain(start, nets), PERIOD * mean_power


class Transition(eqx.Module):
    """A transition between two shapes (`transition`): the rigid motion over it (starting
    frame), its energy and its duration (`pi`)."""

    motion: Motion
    energy: Float[Array, ""]
    duration: Float[Array, ""]
    gait: Gait  # the reciprocal stroke whose first half is the transition


def transition(first: Gait, second: Gait, robot: Robot, **simulate_options) -> Transition:
    """The straight-line change of shape from the sides of `first` at `tau = 0` to those of
    `second` at `tau = 0`, over half a period (module docstring), integrated with
    `trijax.simulate` (options passed on)."""
    if not isinstance(first, Gait) or not isinstance(second, Gait) or not isinstance(robot, Robot):
        raise ValueError(f"transition(first, second, robot) needs two trijax.Gait and a trijax.Robot, got "
                         f"{type(first).__name__}, {type(second).__name__} and {type(robot).__name__}")
    qa = first.sides(jnp.array([0.0]))[0]
    qb = second.sides(jnp.array([0.0]))[0]
    if first.batch_shape or second.batch_shape:
        raise ValueError("transition takes two single gaits, not batches")
    h = first.harmonics
    cos = jnp.zeros((3, h)).at[:, 0].set(0.5 * (qa - qb))
    stroke = Gait(0.5 * (qa + qb), cos, jnp.zeros((3, h)))
    from .._core._integrate import simulate  # diffrax, only when integrating (trijax/__init__.py)

    samples = simulate_options.pop("samples_per_period", 2)
    taken = {"periods", "gait", "robot"} & set(simulate_options)
    if taken:
        raise ValueError(f"transition: {', '.join(sorted(taken))} cannot be chosen (one half period of the stroke "
                         "is integrated); the other options of trijax.simulate can")
    traj = simulate(stroke, robot, periods=1, samples_per_period=samples, **simulate_options)
    half = traj.poses[samples // 2]
    summary = period_summary(stroke, robot, validate=False)
    return Transition(motion=half, energy=0.5 * PERIOD * summary.mean_power, duration=jnp.asarray(np.pi),
                      gait=stroke)
