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
from ._precision import as_float64
from ._robot import Robot
from ._se2 import PERIOD, compose as se2_compose, inverse as se2_inverse, power as se2_power
from ._solve import solve_components
from ._typing import Array, Float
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
            f"simulate takes one gait; got a batch {gait.batch_shape} (use jax.vmap over it)"
        )
    for name, value in (("periods", periods), ("samples_per_period", samples_per_period)):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if not (0 < rtol < 1 and 0 < atol < 1):
        raise ValueError(f"rtol and atol must lie in (0, 1), got {rtol}, {atol}")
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
