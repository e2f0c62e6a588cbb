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

from .. import _checks as checks
from .._compile import QUICK_CPU_COMPILE, cpu_jit
from ._gait import Gait
from ._geometry import lab_positions
from .._precision import as_float64, on_host, require_float64, xp_of
from ._robot import Robot
from ._se2 import PERIOD, compose as se2_compose, inverse as se2_inverse, power as se2_power
from . import _fourier
from ._sharding import batch_size, equal_chunks, flatten_batch, local_part, over_devices, pad_rows
from ._adjoint import twist_and_power
from ._trig import cos_sin
from .._typing import Array, Float
from ._guard import _default_nodes, checked_zero, diagnose_nodes, kernel_mode, mode_for, raise_invalid
from ._validate import is_traced, validate as validate_gait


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
        return _poses(self.centroid, self.theta)


@jax.jit  # one program, not one per operation, where the property is read eagerly
def _poses(centroid, theta):
    return jnp.concatenate([centroid, theta[..., None]], axis=-1)


def _check_options(rtol, atol, **counts):
    for name, value in counts.items():
        checks.integer(name, value)
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not isinstance(value, jax.core.Tracer):  # a leaf of the integrator: may be traced
            checks.number(name, value, "(0, 1)")


def _max_rms(error):
    """Step-size norm for a batch integrated as one system, state `(X, Y, theta)` of `(B,)`
    arrays: the worst gait's RMS scaled error, so that every gait meets the tolerance it
    would meet alone."""
    return jnp.max(jnp.sqrt((error[0] ** 2 + error[1] ** 2 + error[2] ** 2) / 3.0))


@jax.jit
def _batch_vector_field(tau, y, args):
    """`d(X, Y, theta)/dtau` for the batch, each a `(B,)` array; coefficients batch-last.

    The state is a tuple, not a stacked array (XLA evaluates a stacked result row by row,
    recomputing what the rows share), and `cos(theta)`, `sin(theta)` are the vectorised
    `_trig.cos_sin` (libm's are scalar calls on the CPU, repeated in every kernel that
    reads them). One nested `jit`: the solver evaluates the field at every stage of every
    step, and its transformations (the adjoint's linearisation and transpose) are then
    traced once per program, not once per stage."""
    mean, cos, sin, robot = args
    sides, rates = _fourier.at_time(mean, cos, sin, tau)
    vx, vy, omega, _ = twist_and_power(sides, rates, robot)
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
        robot,
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_batch_vector_field),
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


_STATICS = ("periods", "samples", "solver", "max_steps", "adjoint", "compose", "chunk", "mode", "single", "squeeze")


def _integrate_fn(gait, robot, pose0, rtol, atol, chunk, mode, single=False, squeeze=False, **static):
    batch = gait.batch_shape
    flat_gait, flat_pose = flatten_batch((gait, pose0), len(batch))
    diag = diagnose_nodes(flat_gait, robot)  # (B,)
    bad = diag.bad
    if mode == "raise":
        # The solve depends on the checked scalar, so an invalid gait stops the program
        # before the integration, not after max_steps steps. The diagnosis in the caller's
        # batch shape, so that the message names the caller's row.
        shown = jax.tree_util.tree_map(lambda x: x.reshape(() if single else batch), diag)
        flat_pose = flat_pose + checked_zero(shown, robot.radius, _default_nodes(gait.harmonics), "simulate")
    # Invalid rows integrate a rigid stand-in (no stroke) and come out as NaN.
    stand_in = jnp.maximum(1.0, 10.0 * robot.radius)
    keep = lambda x, y: jnp.where(bad.reshape((-1,) + (1,) * (x.ndim - 1)), y, x)  # noqa: E731
    flat_gait = Gait(keep(flat_gait.mean, stand_in), keep(flat_gait.cos, 0.0), keep(flat_gait.sin, 0.0))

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

    poses, steps = over_devices(chunked)((flat_gait, flat_pose))
    periods, samples = static["periods"], static["samples"]
    ts = jnp.linspace(0.0, PERIOD * periods, samples * periods + 1)
    sides = gait.sides(ts).reshape((-1,) + ts.shape + (3,))  # (B, T, 3), the gaits as given
    # NaN in every output of an invalid gait's row (under mode "raise" it never returns).
    poses, sides = (jnp.where(bad.reshape((-1,) + (1,) * (x.ndim - 1)), jnp.nan, x) for x in (poses, sides))
    unflat = lambda x: x.reshape(batch + x.shape[1:])  # noqa: E731
    traj = Trajectory(
        times=jnp.broadcast_to(ts, batch + ts.shape),
        centroid=unflat(poses[..., :2]),
        theta=unflat(poses[..., 2]),
        spheres=unflat(lab_positions(sides, poses, robot.collinear)),
        sides=unflat(sides),
        steps=unflat(steps),
    )
    # One gait called eagerly: its batch of one dropped here, not by eager indexing after
    # the call (each would compile a program).
    return jax.tree_util.tree_map(lambda x: x[0], traj) if squeeze else traj


_integrate = jax.jit(_integrate_fn, static_argnames=_STATICS)
# One trajectory, called eagerly: compiling is most of its cost, so it is compiled quickly
# (trijax/_compile.py; a batch ran slower so compiled, one gait about as fast).
_integrate_one = cpu_jit(_integrate_fn, QUICK_CPU_COMPILE, static_argnames=_STATICS)


def _integrator(rows: int):
    """The compiled integration for an eager call of `rows` gaits."""
    return _integrate_one if rows == 1 else _integrate


_diagnose_jit = jax.jit(diagnose_nodes)


def _prepare(gaits, robot, periods, samples_per_period, rtol, atol, chunk, initial_pose, validate, max_steps):
    """Check the options and the gaits; the initial poses broadcast to `batch + (3,)`."""
    require_float64()
    _check_options(rtol, atol, periods=periods, samples_per_period=samples_per_period, chunk=chunk,
                   max_steps=max_steps)
    batch = gaits.batch_shape
    pose0 = as_float64(initial_pose, "initial_pose")
    if pose0.shape == (3,):
        pose0 = on_host(lambda a: xp_of(a).broadcast_to(a, batch + (3,)), pose0)
    if pose0.shape != batch + (3,):
        raise ValueError(f"initial_pose must be (3,) or {batch + (3,)}, got shape {pose0.shape}")
    checks.values(None, None, initial_pose=pose0)
    if validate and not is_traced(gaits, robot, pose0):  # `validate` checked by `_simulate`
        validate_gait(local_part(gaits), robot)
    return pose0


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
    validate: bool = True,
    check: bool = True,
) -> Trajectory:
    """Integrate the poses of a batch of gaits over `periods` periods with an adaptive
    diffrax solver: a `Trajectory` with the gaits' batch axes in front of every field.

    Each pose starts at `initial_pose = (X, Y, theta)` at `tau = 0` (`(3,)` or one pose per
    gait, `batch + (3,)`; default the origin, as `net_motion`). Returns the pose and the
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
    - `chunk`: the batch is integrated in chunks of at most `chunk` gaits, each chunk as one
      ODE system (the poses of its gaits side by side) under one step-size sequence. The
      error norm is the worst gait's RMS scaled error, so every gait meets `rtol`/`atol` as
      it would alone, and the chunk takes the steps its hardest gait needs (as under
      `vmap`). The solver's stage buffers then need no per-step transposes and the time
      basis `cos(n tau)` is evaluated once per stage for the whole chunk. With several
      devices the batch is split over them (`trijax._core._sharding`).
    - `validate`: certify the gaits first when called eagerly (as `net_motion`).
    - `check`: the sides at the per-period map's nodes are checked before integrating, and
      an invalid gait raises instead of running the solver into its step limit: eagerly a
      `ValueError`, under `jit`/`vmap`/`grad` a `jax.errors.JaxRuntimeError`, both naming
      the row, the side and the time (`_guard`); `check=False` gives NaN poses, sphere
      centres and sides for an invalid gait's row and integrates the others.
    """
    if not isinstance(gaits, Gait) or not isinstance(robot, Robot):
        raise ValueError("simulate_batch(gaits, robot, ...) needs a trijax.Gait and a trijax.Robot")
    if not gaits.batch_shape:
        raise ValueError("simulate_batch takes a batch of gaits (leading batch axes); use simulate for one")
    return _simulate(gaits, robot, periods, samples_per_period, rtol, atol, solver, max_steps, adjoint, compose,
                     initial_pose, chunk, validate, check, single=False)


def _simulate(gaits, robot, periods, samples_per_period, rtol, atol, solver, max_steps, adjoint, compose,
              initial_pose, chunk, validate, check, single, squeeze=False):
    """`simulate_batch`'s one path; `single`: a batch of one standing for one gait (its
    messages say "gait", not "gait[0]"); `squeeze`: the batch of one dropped from the
    outputs."""
    if not isinstance(solver, diffrax.AbstractSolver):
        raise ValueError(f"solver must be a diffrax solver (e.g. diffrax.Dopri8()), got {solver!r}")
    if not isinstance(adjoint, diffrax.AbstractAdjoint):
        raise ValueError(f"adjoint must be a diffrax adjoint, got {adjoint!r}")
    checks.flag("compose", compose)
    checks.flag("validate", validate)  # also where the gaits are traced and nothing is certified
    pose0 = _prepare(gaits, robot, periods, samples_per_period, rtol, atol, chunk, initial_pose, validate,
                     max_steps)
    mode = mode_for(check, gaits, robot, pose0)
    if mode == "flag":  # eagerly: refuse an invalid gait before integrating anything
        raise_invalid(local_part(gaits), robot, jax.tree_util.tree_map(local_part, _diagnose_jit(gaits, robot)),
                      _default_nodes(gaits.harmonics), label=(lambda i: "gait") if single else None)
    call = functools.partial(
        _integrator(int(np.prod(gaits.batch_shape))),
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
        mode=kernel_mode(mode),
        single=bool(single),
        squeeze=bool(squeeze),
    )
    if mode != "flag":
        return call()
    try:  # eagerly, diffrax's step budget is a ValueError, not a runtime error of the program
        return jax.block_until_ready(call())
    except jax.errors.JaxRuntimeError as e:
        if "maximum number of solver steps" not in str(e):
            raise
        raise ValueError(f"simulate: the integration needed more than max_steps = {int(max_steps)} solver steps "
                         f"(rtol = {float(rtol):g}, atol = {float(atol):g}); allow more max_steps") from None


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
    validate: bool = True,
    check: bool = True,
) -> Trajectory:
    """Integrate the pose of one gait over `periods` periods: `simulate_batch` on a batch of
    one (same options; `Trajectory` fields without batch axes). For many gaits use
    `simulate_batch`, which integrates them together; `jax.vmap(simulate)` works too."""
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError("simulate(gait, robot, ...) needs a trijax.Gait and a trijax.Robot")
    if gait.batch_shape:
        raise ValueError(
            f"simulate takes one gait; got a batch {gait.batch_shape} (use tj.simulate_batch, or jax.vmap over it)"
        )
    if checks.flag("validate", validate) and not is_traced(gait, robot):
        validate_gait(gait, robot)  # here, so that messages name the gait, not a batch of one
    one = jax.tree_util.tree_map(lambda x: on_host(lambda a: a[None], x), gait)
    traced = is_traced(gait, robot)
    traj = _simulate(one, robot, periods, samples_per_period, rtol, atol, solver, max_steps, adjoint, compose,
                     _one_pose(initial_pose), 1, False, check, single=True, squeeze=not traced)
    return jax.tree_util.tree_map(lambda x: x[0], traj) if traced else traj


def _one_pose(initial_pose):
    pose = as_float64(initial_pose, "initial_pose")
    if pose.shape != (3,):
        raise ValueError(f"initial_pose must be (X, Y, theta), got shape {pose.shape}")
    return on_host(lambda a: a[None], pose)
