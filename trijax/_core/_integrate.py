"""Trajectories: integrate the pose `(X, Y, theta)` in time with diffrax.

`dX/dtau = Rot(theta) V(q(tau), q_dot(tau))`, `dtheta/dtau = Omega(...)`, the twist from
the constraint solve at the prescribed shape. This is the initial-value counterpart of the
per-period quadrature (`net_motion`); both must agree, and the tests check they do to 1e-9
per period. For many periods, `compose=True` integrates one period and maps it forward with
the exact per-period rigid motion (`g(tau + 2 pi n) = G^n g(tau)`).
"""

from __future__ import annotations

import functools

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._gait import Gait
from ._geometry import lab_positions
from .._precision import as_float64
from ._robot import Robot
from ._se2 import PERIOD, compose as se2_compose, inverse as se2_inverse, power as se2_power
from ._sharding import batch_size, equal_chunks, flatten_batch, local_part, over_devices, pad_rows
from ._solve import solve_components
from ._trig import cos_sin
from .._typing import Array, Float
from ._validate import is_traced, validate


class Trajectory(eqx.Module):
    """Sampled trajectory. `times` `(T,)`; `centroid` `(T, 2)`; `theta` `(T,)`;
    `spheres` `(T, 3, 2)` lab-frame centres; `sides` `(T, 3)`; `steps` solver steps taken."""

    times: Float[Array, "... T"]
    centroid: Float[Array, "... T 2"]
    theta: Float[Array, "... T"]
    spheres: Float[Array, "... T 3 2"]
    sides: Float[Array, "... T 3"]
    steps: Array

    @property
    def poses(self) -> Float[Array, "... T 3"]:
        return jnp.concatenate([self.centroid, self.theta[..., None]], axis=-1)


def _sides_and_rates(gait: Gait, tau):
    n = jnp.arange(1, gait.harmonics + 1, dtype=jnp.float64)
    c, s = jnp.cos(n * tau), jnp.sin(n * tau)
    sides = gait.mean + gait.cos @ c + gait.sin @ s
    rates = gait.sin @ (n * c) - gait.cos @ (n * s)
    return sides, rates


def _vector_field(tau, y, args):
    gait, robot = args
    sides, rates = _sides_and_rates(gait, tau)
    vx, vy, omega = solve_components(
        tuple(sides[i] for i in range(3)), tuple(rates[i] for i in range(3)), robot.radius, robot.model
    )[0]
    c, s = jnp.cos(y[2]), jnp.sin(y[2])
    return jnp.stack([c * vx - s * vy, s * vx + c * vy, omega])


@functools.partial(
    jax.jit,
    static_argnames=("periods", "samples", "solver", "max_steps", "adjoint", "compose"),
)
def _simulate(gait, robot, pose0, rtol, atol, *, periods, samples, solver, max_steps, adjoint, compose):
    integrate_periods = 1 if compose else periods
    n_samples = samples * integrate_periods
    ts = jnp.linspace(0.0, PERIOD * integrate_periods, n_samples + 1)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field),
        solver,
        t0=0.0,
        t1=PERIOD * integrate_periods,
        dt0=None,
        y0=pose0,
        args=(gait, robot),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.ClipStepSizeController(
            diffrax.PIDController(rtol=rtol, atol=atol),
            # Land steps on the period boundaries, so per-period poses are not interpolated.
            step_ts=PERIOD * jnp.arange(1, integrate_periods + 1, dtype=jnp.float64),
        ),
        adjoint=adjoint,
        max_steps=max_steps,
    )
    poses = sol.ys
    if compose and periods > 1:
        # Lab-frame per-period map L = g(2 pi) g(0)^-1; then g(tau + 2 pi n) = L^n g(tau).
        lab_map = se2_compose(poses[-1], se2_inverse(pose0))
        shifts = se2_power(lab_map, jnp.arange(periods + 1))  # (P + 1, 3)
        first = se2_compose(shifts[:-1, None, :], poses[None, :-1, :]).reshape(-1, 3)
        poses = jnp.concatenate([first, se2_compose(shifts[-1], pose0)[None]], axis=0)
        ts = jnp.linspace(0.0, PERIOD * periods, samples * periods + 1)
    sides = jax.vmap(lambda t: _sides_and_rates(gait, t)[0])(ts)
    return Trajectory(
        times=ts,
        centroid=poses[:, :2],
        theta=poses[:, 2],
        spheres=lab_positions(sides, poses),
        sides=sides,
        steps=sol.stats["num_steps"],
    )


def _check_options(rtol, atol, **counts):
    for name, value in counts.items():
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if not (0 < rtol < 1 and 0 < atol < 1):
        raise ValueError(f"rtol and atol must lie in (0, 1), got {rtol}, {atol}")


def simulate(
    gait: Gait,
    robot: Robot,
    periods: int = 1,
    *,
    samples_per_period: int = 128,
    rtol: float = 1e-12,
    atol: float = 1e-13,
    solver: diffrax.AbstractSolver = diffrax.Dopri8(),
    max_steps: int = 100_000,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    compose: bool = False,
    initial_pose=(0.0, 0.0, 0.0),
) -> Trajectory:
    """Integrate the pose over `periods` periods with an adaptive diffrax solver.

    Starts at `initial_pose = (X, Y, theta)` at `tau = 0` (default the origin, as
    `net_motion`). Returns the pose and the
    three lab-frame sphere centres at `samples_per_period` equispaced times per period
    (period ends included exactly: the step controller lands on them).

    - `rtol`, `atol`: tolerances of the `PIDController` (defaults tight enough for 1e-9
      agreement with `net_motion` per period).
    - `solver`: any diffrax ODE solver (default `Dopri8`).
    - `adjoint`: gradients use `RecursiveCheckpointAdjoint` by default: it differentiates
      the solver's own operations (discretise-then-optimise), so `jax.grad` of a trajectory
      is the exact derivative of the computed trajectory, with checkpointing to bound
      memory. (`BacksolveAdjoint` would re-integrate backwards and only approximate it.)
    - `compose`: integrate a single period and obtain the others from the exact per-period
      rigid motion, `g(tau + 2 pi n) = G^n g(tau)`: the fast way to long horizons.
    """
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError("simulate(gait, robot, ...) needs a trijax.Gait and a trijax.Robot")
    if gait.batch_shape:
        raise ValueError(
            f"simulate takes one gait; got a batch {gait.batch_shape} (use tj.simulate_batch, or jax.vmap over it)"
        )
    _check_options(rtol, atol, periods=periods, samples_per_period=samples_per_period)
    pose0 = as_float64(initial_pose, "initial_pose")
    if pose0.shape != (3,):
        raise ValueError(f"initial_pose must be (X, Y, theta), got shape {pose0.shape}")
    if not is_traced(gait, robot, pose0):
        if not np.isfinite(np.asarray(pose0)).all():
            raise ValueError(f"initial_pose must be finite, got {np.asarray(pose0)}")
        validate(gait, robot)
    return _simulate(
        gait,
        robot,
        pose0,
        rtol,
        atol,
        periods=int(periods),
        samples=int(samples_per_period),
        solver=solver,
        max_steps=int(max_steps),
        adjoint=adjoint,
        compose=bool(compose),
    )


def _max_rms(error):
    """Step-size norm for a batch integrated as one system, state `(X, Y, theta)` of `(B,)`
    arrays: the worst gait's RMS scaled error, so that every gait meets the tolerance it
    would meet alone."""
    return jnp.max(jnp.sqrt((error[0] ** 2 + error[1] ** 2 + error[2] ** 2) / 3.0))


def _batch_vector_field(tau, y, args):
    """`d(X, Y, theta)/dtau` for the batch, each a `(B,)` array; coefficients batch-last.

    The state is a tuple, not a stacked array (XLA evaluates a stacked result row by row,
    recomputing what the rows share), and `cos(theta)`, `sin(theta)` are the vectorised
    `_trig.cos_sin` (libm's are scalar calls on the CPU, repeated in every kernel that
    reads them)."""
    mean, cos, sin, radius, model = args
    n = jnp.arange(1, cos.shape[1] + 1, dtype=jnp.float64)
    c, s = jnp.cos(n * tau), jnp.sin(n * tau)  # once for the whole batch
    sides, rates = [], []
    for i in range(3):
        side, rate = mean[i], jnp.zeros_like(mean[i])
        for h in range(cos.shape[1]):
            side = side + cos[i, h] * c[h] + sin[i, h] * s[h]
            rate = rate + n[h] * (sin[i, h] * c[h] - cos[i, h] * s[h])
        sides.append(side)
        rates.append(rate)
    vx, vy, omega = solve_components(tuple(sides), tuple(rates), radius, model)[0]
    ct, st = cos_sin(y[2])
    return (ct * vx - st * vy, st * vx + ct * vy, omega)


def _integrate_batch(gait, robot, pose0, rtol, atol, *, periods, samples, solver, max_steps, adjoint, compose):
    """Poses `(B, T, 3)` and steps for a flat batch, integrated as one system."""
    integrate_periods = 1 if compose else periods
    ts = jnp.linspace(0.0, PERIOD * integrate_periods, samples * integrate_periods + 1)
    coefficients = (
        gait.mean.T,
        jnp.moveaxis(gait.cos, 0, -1),  # (3, H, B): the batch is the fast axis
        jnp.moveaxis(gait.sin, 0, -1),
        robot.radius,
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: _batch_vector_field(t, y, (*a, robot.model))),
        solver,
        t0=0.0,
        t1=PERIOD * integrate_periods,
        dt0=None,
        y0=tuple(pose0[:, i] for i in range(3)),
        args=coefficients,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.ClipStepSizeController(
            diffrax.PIDController(rtol=rtol, atol=atol, norm=_max_rms),
            step_ts=PERIOD * jnp.arange(1, integrate_periods + 1, dtype=jnp.float64),
        ),
        adjoint=adjoint,
        max_steps=max_steps,
    )
    poses = jnp.stack([jnp.moveaxis(x, -1, 0) for x in sol.ys], axis=-1)  # (B, T, 3)
    if compose and periods > 1:
        lab_map = se2_compose(poses[:, -1], se2_inverse(pose0))  # (B, 3)
        shifts = se2_power(lab_map[:, None, :], jnp.arange(periods + 1))  # (B, P + 1, 3)
        first = se2_compose(shifts[:, :-1, None, :], poses[:, None, :-1, :])
        first = first.reshape(poses.shape[0], -1, 3)
        poses = jnp.concatenate([first, se2_compose(shifts[:, -1], pose0)[:, None]], axis=1)
    steps = jnp.broadcast_to(sol.stats["num_steps"], poses.shape[:1])
    return poses, steps


@functools.partial(
    jax.jit,
    static_argnames=("periods", "samples", "solver", "max_steps", "adjoint", "compose", "chunk"),
)
def _simulate_batch(gait, robot, pose0, rtol, atol, chunk, **static):
    batch = gait.batch_shape
    flat = flatten_batch((gait, pose0), len(batch))

    def chunked(gp):
        # Equal chunks of at most `chunk` gaits (padded with copies of the last gait), each
        # integrated as one system, one after the other.
        size = batch_size(gp)
        chunks, per = equal_chunks(size, chunk)
        parts = jax.tree_util.tree_map(lambda x: x.reshape((chunks, per) + x.shape[1:]), pad_rows(gp, per))
        poses, steps = jax.lax.map(
            lambda p: _integrate_batch(p[0], robot, p[1], rtol, atol, **static), parts
        )
        return poses.reshape((-1,) + poses.shape[2:])[:size], steps.reshape(-1)[:size]

    poses, steps = over_devices(chunked)(flat)
    periods, samples = static["periods"], static["samples"]
    ts = jnp.linspace(0.0, PERIOD * periods, samples * periods + 1)
    g = flat[0]
    sides = jax.vmap(lambda t: _sides_and_rates(g, t)[0], out_axes=1)(ts)  # (B, T, 3)
    unflat = lambda x: x.reshape(batch + x.shape[1:])  # noqa: E731
    return Trajectory(
        times=jnp.broadcast_to(ts, batch + ts.shape),
        centroid=unflat(poses[..., :2]),
        theta=unflat(poses[..., 2]),
        spheres=unflat(lab_positions(sides, poses)),
        sides=unflat(sides),
        steps=unflat(steps),
    )


def simulate_batch(
    gaits: Gait,
    robot: Robot,
    periods: int = 1,
    *,
    samples_per_period: int = 128,
    rtol: float = 1e-12,
    atol: float = 1e-13,
    solver: diffrax.AbstractSolver = diffrax.Dopri8(),
    max_steps: int = 100_000,
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    compose: bool = False,
    initial_pose=(0.0, 0.0, 0.0),
    chunk: int = 1024,
) -> Trajectory:
    """`simulate` for a batch of gaits in one solve: a `Trajectory` with the gaits' batch
    axes in front of every field (as `jax.vmap(simulate)` gives).

    The batch is integrated in chunks of at most `chunk` gaits, each chunk as one ODE
    system (the poses of its gaits side by side) under one step-size sequence: the error
    norm is the worst gait's RMS scaled error, so every gait meets `rtol`/`atol` as it would
    alone, and the chunk takes the steps its hardest gait needs (as under `vmap`). Compared
    with `vmap` over `simulate`, the solver's stage buffers then need no per-step transposes
    and the time basis `cos(n tau)` is evaluated once per stage for the whole chunk; small
    chunks keep those buffers in cache. With several devices the batch is split over them
    (`trijax._sharding`; each device steps its own chunks). `initial_pose` is `(3,)` or one
    pose per gait (`batch + (3,)`); the other arguments as for `simulate`.
    """
    if not isinstance(gaits, Gait) or not isinstance(robot, Robot):
        raise ValueError("simulate_batch(gaits, robot, ...) needs a trijax.Gait and a trijax.Robot")
    batch = gaits.batch_shape
    if not batch:
        raise ValueError("simulate_batch takes a batch of gaits (leading batch axes); use simulate for one")
    _check_options(rtol, atol, periods=periods, samples_per_period=samples_per_period, chunk=chunk)
    pose0 = as_float64(initial_pose, "initial_pose")
    if pose0.shape == (3,):
        pose0 = jnp.broadcast_to(pose0, batch + (3,))
    if pose0.shape != batch + (3,):
        raise ValueError(f"initial_pose must be (3,) or {batch + (3,)}, got shape {pose0.shape}")
    if not is_traced(gaits, robot, pose0):
        if not np.isfinite(np.asarray(pose0)).all():
            raise ValueError("initial_pose must be finite")
        validate(local_part(gaits), robot)
    return _simulate_batch(
        gaits,
        robot,
        pose0,
        rtol,
        atol,
        periods=int(periods),
        samples=int(samples_per_period),
        solver=solver,
        max_steps=int(max_steps),
        adjoint=adjoint,
        compose=bool(compose),
        chunk=int(chunk),
    )
