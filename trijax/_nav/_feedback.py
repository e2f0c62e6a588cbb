"""Feedback: the next period's gait chosen from the measured pose, under noise and mismatch.

**Rule** (receding horizon of one period, planned on the small-amplitude theory). At the
start of each period the error `e = g^-1 g*` (the target seen from the measured pose `g`)
is the per-period map wanted; the controller asks for the constant twist
`xi = gain log(e) / 2 pi`, which would reach the target in `1/gain` periods along the arc
of the constant-twist flow, and strokes the theory's cheapest member of that twist
(`StrokeModel.stroke`), scaled to `limit` (default half) of the family's amplitude bound
when it is beyond it (far from the target: the robot then moves along the same arc at its
largest stroke). The theory errs most at large, rotation-dominated strokes (the full
model's translation then differs in direction), so the half bound arrives sooner than the
whole one: 93 against 121 periods to `(0.004, 0, -pi/2)`, with a smaller detour. A robot
within `tol_position` and `tol_angle` of the target at a period start has arrived; its
first-passage time is recorded and it stops.

**Execution** on the family's robot, the full model: the exact per-period map `G` of the
chosen gait, and, at thermal energy `kT`, the per-period stochastic map of the noise issue
(`trijax.period_noise`: `g -> g exp(eta) G`, `eta ~ N(0, Sigma)` of that gait). The
controller never sees the full model: the mismatch between the theory it plans with and
the model that moves the robot is part of what is evaluated, and noise is the other part.

`open_loop` executes a fixed sequence (a `plan`) the same way, without feedback.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core._period import check_nodes, period_summary
from .._core._se2 import PERIOD, compose, exp as se2_exp, inverse, log as se2_log, wrap_angle
from .._noise._map import period_noise
from .._precision import as_float64, stack_on_host
from .._typing import Array, Float
from ._family import Family
from ._library import _pose, coefficients_of
from ._stroke import StrokeModel


class Run(eqx.Module):
    """Poses of `R` robots at the period starts, `poses` `(R, T + 1, 3)`; `reached` `(R,)`;
    `arrival` `(R,)` the period count at first arrival (`T + 1` if never); `energy` `(R,)`
    spent until then (units `6 pi eta R L^2 omega`)."""

    poses: Float[Array, "R T 3"]
    reached: Array
    arrival: Array
    energy: Float[Array, "R"]

    @property
    def success_rate(self) -> float:
        return float(np.mean(np.asarray(self.reached)))

    def mean_arrival(self) -> float:
        """Mean arrival time over the robots that arrived, in periods (`nan` if none)."""
        r = np.asarray(self.reached)
        return float(np.mean(np.asarray(self.arrival)[r])) if r.any() else float("nan")


@jax.jit  # also called eagerly (the start, a run's arrivals): one program, not one per operation
def _arrived(pose, target, tols):
    return (jnp.hypot(pose[..., 0] - target[0], pose[..., 1] - target[1]) <= tols[0]) & (
        jnp.abs(wrap_angle(pose[..., 2] - target[2])) <= tols[1])


def _execute(family: Family, cos, sin, pose, root_kt, key, nodes):
    """One period of the gaits `(cos, sin)` (`(R, 3, H)`) from `pose` `(R, 3)` on the full model."""
    gait = family.gait(cos, sin)
    noise = period_noise(gait, family.robot, 1.0, nodes=nodes, validate=False, check=False)
    power = period_summary(gait, family.robot, validate=False, check=False, refine=False).mean_power
    z = jax.random.normal(key, pose.shape)
    eta = root_kt * jnp.einsum("...ij,...j->...i", noise.cholesky, z)
    return compose(compose(pose, se2_exp(eta)), noise.net), PERIOD * power


@functools.partial(jax.jit, static_argnames=("nodes",))
def _feedback_step(model: StrokeModel, pose, done, arrival, energy, t, target, tols, gain, limit, root_kt, key,
                   nodes):
    """Period `t + 1` of `feedback`, and its bookkeeping (arrivals, energy, whether all have
    arrived), in one program: the host loop dispatches one call per period."""
    wanted = gain * se2_log(compose(inverse(pose), target[None])) / PERIOD
    wanted = jnp.where(done[:, None], 0.0, wanted)
    cos, sin, _ = model._stroke(wanted, limit)
    new, spent = _execute(model.family, cos, sin, pose, root_kt, jax.random.fold_in(key, t), nodes)
    new = jnp.where(done[:, None], pose, new)
    energy = energy + jnp.where(done, 0.0, spent)
    now = _arrived(new, target, tols) & ~done
    arrival = jnp.where(now, t + 1, arrival)
    done = done | now
    return new, done, arrival, energy, jnp.all(done)


def _check_common(robots, periods, kT, tol_position, tol_angle):
    checks.integer("robots", robots)
    checks.integer("periods", periods)
    checks.number("tol_position", tol_position, "> 0")
    checks.number("tol_angle", tol_angle, "> 0")
    checks.number("kT", kT, ">= 0", hint="0: no noise")


def feedback(model: StrokeModel, start, target, *, periods: int, robots: int = 1, kT: float = 0.0, key=0,
             tol_position: float = 1e-4, tol_angle: float = 1e-2, gain: float = 1.0, limit: float = 0.5,
             nodes: int | None = None) -> Run:
    """`robots` robots steered from `start` (a pose, or one per robot) to `target` by the
    feedback rule (module docstring) for at most `periods` periods, at thermal energy `kT` (in
    `6 pi eta R L^2 omega`, `trijax.thermal_energy`; 0 for none), seeded by `key`."""
    if not isinstance(model, StrokeModel):
        raise ValueError(f"feedback needs a trijax.StrokeModel (the controller's theory), got {type(model).__name__}")
    target = _pose(target, "target")
    _check_common(robots, periods, kT, tol_position, tol_angle)
    start = as_float64(start, "start")
    if start.shape not in ((3,), (robots, 3)) or not np.all(np.isfinite(np.asarray(start))):
        raise ValueError(f"start must be a finite pose (x, y, theta) or one per robot ({robots}, 3), got shape "
                         f"{start.shape}")
    checks.number("gain", gain, "(0, 1]")
    checks.number("limit", limit, "(0, 1]", hint="of the family's amplitude bound")
    k = checks.key(key)
    family = model.family
    nodes = check_nodes(nodes, family.harmonics)
    tols = jnp.array([tol_position, tol_angle])
    pose, done, arrival, energy = _feedback_start(start, target, tols, periods, robots)
    poses = [pose]
    args = (target, tols, jnp.asarray(gain, jnp.float64), jnp.asarray(limit, jnp.float64),
            jnp.sqrt(jnp.asarray(kT, jnp.float64)))
    for t in range(periods):
        pose, done, arrival, energy, all_done = _feedback_step(model, pose, done, arrival, energy, t, *args, k, nodes)
        poses.append(pose)
        if bool(all_done):
            break
    return Run(poses=stack_on_host(poses, axis=1), reached=done, arrival=arrival, energy=energy)


@functools.partial(jax.jit, static_argnames="robots")
def _feedback_start(start, target, tols, periods, robots):
    pose = jnp.broadcast_to(start, (robots, 3))
    done = _arrived(pose, target, tols)
    return pose, done, jnp.where(done, 0, periods + 1), jnp.zeros(robots)


@functools.partial(jax.jit, static_argnames=("nodes", "robots"))
def _open_loop(family, cos, sin, start, root_kt, key, nodes, robots):
    gait = family.gait(cos, sin)
    noise = period_noise(gait, family.robot, 1.0, nodes=nodes, validate=False, check=False)

    def step(pose, x):
        net, chol, k = x
        eta = root_kt * jnp.einsum("ij,rj->ri", chol, jax.random.normal(k, pose.shape))
        pose = compose(compose(pose, se2_exp(eta)), net[None])
        return pose, pose

    keys = jax.random.split(key, cos.shape[0])
    pose0 = jnp.broadcast_to(start, (robots, 3))
    _, poses = jax.lax.scan(step, pose0, (noise.net, noise.cholesky, keys))
    return jnp.concatenate([pose0[None], poses], axis=0).swapaxes(0, 1)


def open_loop(family: Family, sequence, start, target, *, robots: int = 1, kT: float = 0.0, key=0,
              tol_position: float = 1e-4, tol_angle: float = 1e-2, nodes: int | None = None) -> Run:
    """`robots` robots executing the fixed `sequence` (a `Sequence` or `(cos, sin)`) on the
    full model from `start`, at thermal energy `kT`; arrival as for `feedback`, judged at
    every period start."""
    if not isinstance(family, Family):
        raise ValueError(f"open_loop needs a trijax.Family, got {type(family).__name__}")
    cos, sin = coefficients_of(sequence, "open_loop: sequence", family.harmonics)
    start, target = _pose(start, "start"), _pose(target, "target")
    _check_common(robots, int(cos.shape[0]), kT, tol_position, tol_angle)
    nodes = check_nodes(nodes, family.harmonics)
    k = checks.key(key)
    poses = _open_loop(family, cos, sin, start, jnp.sqrt(jnp.asarray(kT, jnp.float64)), k, nodes, int(robots))
    tols = jnp.array([tol_position, tol_angle])
    summ = period_summary(family.gait(cos, sin), family.robot, validate=False)
    reached, arrival, energy = _arrival_and_energy(poses, target, tols, summ.mean_power)
    return Run(poses=poses, reached=reached, arrival=arrival, energy=energy)


@jax.jit
def _arrival_and_energy(poses, target, tols, mean_power):
    """Whether and when (`T + 1` if never) each robot arrived, and the energy it spent up to
    then (`poses` `(R, T + 1, 3)`, `mean_power` `(T,)`)."""
    periods = mean_power.shape[0]
    at = _arrived(poses, target, tols)  # (R, T + 1)
    reached = jnp.any(at, axis=1)
    arrival = jnp.where(reached, jnp.argmax(at, axis=1), periods + 1)
    cum = jnp.concatenate([jnp.zeros(1), jnp.cumsum(PERIOD * mean_power)])
    return reached, arrival, jnp.where(reached, cum[jnp.minimum(arrival, periods)], cum[-1])
