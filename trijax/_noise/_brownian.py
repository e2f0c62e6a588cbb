"""Resolved Brownian trajectories: the pose SDE of the swimming robot, integrated by diffrax.

**The SDE.** At shape `q(tau)` the body twist is the deterministic one of the constraint
solve plus the rigid-body thermal noise (`_mobility`): in the body frame, about a body
point `p` (default the centroid),

    g^-1 o dg = xi_p(tau) dtau + sqrt(2 kT) B_p(tau) o dW,    B_p B_p^T = M_p(q(tau)),

(Stratonovich, `o`), i.e. in lab coordinates `dX = Rot(theta) (V_p dtau + sqrt(2 kT)
(B_p o dW)_v)`, `dtheta = Omega dtau + sqrt(2 kT) (B_p o dW)_theta`. The lab-frame mobility
`M_lab = Q(theta) M_p Q(theta)^T` (`Q = diag(Rot(theta), 1)`) depends on the state only
through `theta`. Converting to Ito adds `(1/2) sum_k sigma_jk d_j sigma_ik = kT d_theta
(Q M_p)_(i theta)`, which is exactly the divergence drift `kT d_j M_lab,ij` (the other half
of the divergence, `(1/2) sigma_ik d_j sigma_jk`, vanishes: the `theta` row of `Q` is
constant). So the Ito form is

    dX = Rot(theta) (V_p + kT J c_p) dtau + sqrt(2 kT) Rot(theta) (B_p dW)_v,
    c_p = (M_p)_(v theta),

with the spurious drift `kT Rot(theta) J c_p`, zero exactly about the centre of mobility.
**Reference point.** Moving the point to `p' = p + d` gives `X' = X + Rot(theta) d`, whose
Ito differential adds `Rot J d dtheta - kT M_thth Rot d dtau`; with `c_p' = c_p + M_thth J d`
the drift becomes `kT Rot J c_p' = kT Rot J c_p - kT M_thth Rot d`: the same process. In the
Stratonovich body form the change of point is the constant right translation `g' = g h`,
exact by the ordinary chain rule. The equilibrium density is uniform in `(X, Y, theta)`
(the Haar measure; the Fixman metric `det K^T K` depends on the shape only).

**Numerics.** Fixed steps (`StepTo`, periods split into `steps_per_period`), the Brownian
motion of shape `(3, gaits, realisations)` drawn from `key` (the same key gives the same
paths, whatever is saved): a `diffrax.VirtualBrownianTree` (`brownian="tree"`, independent
of the steps) or one draw per step (`"grid"`, cheaper). `calculus="stratonovich"`
(default): Heun's method on the body form; `"ito"`: Euler-Maruyama with the divergence
drift. Both are weak order one; both are differentiable pathwise (`jax.grad` of a function
of the poses through diffrax's `RecursiveCheckpointAdjoint`, or `jax.jvp` with
`adjoint=diffrax.ForwardMode()`).
"""

from __future__ import annotations

import functools

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from .. import _checks as checks
from .._core import _fourier
from .._core._gait import Gait
from .._core._guard import _default_nodes, checked_zero, diagnose_nodes, kernel_mode, mode_for, raise_invalid
from .._core._robot import Robot
from .._core._se2 import PERIOD
from .._core._sharding import local_part
from .._core._solve import solve_components
from .._core._validate import is_traced, validate as validate_gait
from .._precision import as_float64, require_float64
from .._typing import Array
from ._mobility import cholesky3, rigid_mobility_components, shift_components
from ._observables import PoseEnsemble

CALCULI = ("stratonovich", "ito")
BROWNIAN = ("tree", "grid")


class BrownianTrajectory(PoseEnsemble):
    """Poses of the reference point along the resolved SDE: `times` `(T,)`; `poses`
    `(..., R, T, 3)`, `(X, Y, theta)` with the gaits' batch axes, then the realisations,
    then time."""


def _body(tau, args):
    """Per gait at time `tau`: body twist about `p` (three `(G,)` arrays), the scaled noise
    factor `sqrt(2 kT) B_p` (3x3 nested list) and `kT c_p` (two arrays)."""
    mean, cos, sin, robot, point, kT = args
    sides, rates = _fourier.at_time(mean, cos, sin, tau)
    vx, vy, om = solve_components(sides, rates, robot)[0]
    px, py = point[:, 0], point[:, 1]
    vx, vy = vx - om * py, vy + om * px  # v_p = v + Omega J p
    mob = shift_components(rigid_mobility_components(sides, robot), (px, py))
    scale = jnp.sqrt(2.0 * kT)
    b = [[scale * x for x in row] for row in cholesky3(mob)]
    return (vx, vy, om), b, (kT * mob[0][2], kT * mob[1][2])


class _GridBrownian(diffrax.AbstractPath):
    """Brownian increments on a fixed grid of step `dt`: the increment of step `k` is
    `sqrt(dt) N(0, 1)` drawn from `fold_in(key, k)`, a pure function of the key and the
    step, so recomputing it (checkpointed reverse mode) gives the same path. Only whole
    steps can be evaluated (the solver's fixed steps)."""

    key: Array
    dt: float
    end: float
    shape: tuple = eqx.field(static=True)

    @property
    def t0(self):
        return 0.0

    @property
    def t1(self):
        return self.end

    def evaluate(self, t0, t1=None, left=True, use_levy=False):
        k = jnp.round(t0 / self.dt).astype(jnp.int32)
        z = jax.random.normal(jax.random.fold_in(self.key, k), self.shape, jnp.float64)
        return jnp.sqrt(t1 - t0) * z


class _PoseTerm(diffrax.AbstractTerm):
    """The whole right-hand side `f dtau + sigma dW` as one term, so that each solver stage
    solves the shape once for both: `vf` returns `(f, sigma)` (`f` three `(G, R)` arrays,
    `sigma` a 3x3 nested tuple of them), the control is `(dtau, dW)` with `dW` of shape
    `(3, G, R)`, and the products are written out (no batched matrix)."""

    path: diffrax.AbstractPath
    calculus: str = eqx.field(static=True)
    extra: Array  # factor of the drift kT Rot J c_p added: 1 for Ito, 0 for Stratonovich

    def vf(self, t, y, args):
        (vx, vy, om), b, kc = _body(t, args)
        vx, vy = vx - self.extra * kc[1], vy + self.extra * kc[0]  # + kT J c_p, body frame
        c, s = jnp.cos(y[2]), jnp.sin(y[2])
        f = (c * vx[:, None] - s * vy[:, None], s * vx[:, None] + c * vy[:, None],
             jnp.broadcast_to(om[:, None], y[2].shape))
        col = lambda i, j: b[i][j][:, None]  # noqa: E731
        sigma = (
            tuple(c * col(0, j) - s * col(1, j) for j in range(3)),
            tuple(s * col(0, j) + c * col(1, j) for j in range(3)),
            tuple(jnp.broadcast_to(col(2, j), y[2].shape) for j in range(3)),
        )
        return f, sigma

    def contr(self, t0, t1, **kwargs):
        return t1 - t0, self.path.evaluate(t0, t1, **kwargs)

    def prod(self, vf, control):
        (f, sigma), (dt, dw) = vf, control
        return tuple(f[i] * dt + sum(sigma[i][j] * dw[j] for j in range(3)) for i in range(3))


@functools.partial(
    jax.jit,
    static_argnames=("periods", "realisations", "steps", "samples", "calculus", "brownian", "adjoint", "mode", "batch"),
)
def _solve(gait, robot, kT, key, point, pose0, extra, periods, realisations, steps, samples, calculus, brownian, adjoint,
           mode, batch):
    n = gait.mean.shape[0]
    # The run-time guard of `simulate` (`_guard`): an invalid gait raises before the solve
    # (`mode="raise"`), or its rows integrate a rigid stand-in and come out as NaN.
    diag = diagnose_nodes(gait, robot)
    if mode == "raise":
        shown = jax.tree_util.tree_map(lambda x: x.reshape(batch), diag)
        pose0 = pose0 + checked_zero(shown, robot.radius, _default_nodes(gait.harmonics), "brownian_trajectories")
    bad = diag.bad
    keep = lambda x, y: jnp.where(bad.reshape((-1,) + (1,) * (x.ndim - 1)), y, x)  # noqa: E731
    gait = Gait(keep(gait.mean, jnp.maximum(1.0, 10.0 * robot.radius)), keep(gait.cos, 0.0), keep(gait.sin, 0.0))
    t1 = PERIOD * periods
    grid = jnp.linspace(0.0, t1, periods * steps + 1)
    shape = jax.ShapeDtypeStruct((3, n, realisations), jnp.float64)
    if brownian == "tree":
        bm = diffrax.VirtualBrownianTree(0.0, t1, tol=0.5 * PERIOD / steps, shape=shape, key=key)
    else:
        bm = _GridBrownian(key, PERIOD / steps, t1, shape.shape)
    terms = _PoseTerm(bm, calculus, extra)
    solver = diffrax.Heun() if calculus == "stratonovich" else diffrax.Euler()
    y0 = tuple(jnp.broadcast_to(pose0[:, None, i], (n, realisations)) for i in range(3))
    args = (gait.mean.T, jnp.moveaxis(gait.cos, 0, -1), jnp.moveaxis(gait.sin, 0, -1), robot, point, kT)
    sol = diffrax.diffeqsolve(
        terms, solver, t0=0.0, t1=t1, dt0=None, y0=y0, args=args,
        saveat=diffrax.SaveAt(ts=grid[:: steps // samples]),
        stepsize_controller=diffrax.StepTo(ts=grid),
        adjoint=adjoint, max_steps=periods * steps,
    )
    poses = jnp.stack([jnp.moveaxis(x, 0, -1) for x in sol.ys], axis=-1)  # (G, R, T, 3)
    return sol.ts, jnp.where(bad[:, None, None, None], jnp.nan, poses), diag


def brownian_trajectories(
    gait: Gait,
    robot: Robot,
    kT,
    key,
    *,
    periods: int = 1,
    realisations: int = 1,
    steps_per_period: int = 64,
    samples_per_period: int = 1,
    point=None,
    initial_pose=(0.0, 0.0, 0.0),
    calculus: str = "stratonovich",
    brownian: str = "tree",
    adjoint: diffrax.AbstractAdjoint = diffrax.RecursiveCheckpointAdjoint(),
    validate: bool = True,
    check: bool = True,
    _extra_drift=None,
) -> BrownianTrajectory:
    """Brownian trajectories of the robot swimming with `gait` (one gait or a batch) at
    thermal energy `kT` (`6 pi eta R L^2 omega`, `trijax.thermal_energy`), `realisations`
    independent noise paths per gait from the PRNG `key`.

    - `steps_per_period`: fixed steps per period (a multiple of `samples_per_period`);
      `samples_per_period`: saved poses per period (period starts always included).
    - `point`: the reference point, body coordinates from the centroid (`(2,)` or one per
      gait); its pose is returned (module docstring: the law does not depend on it).
    - `calculus`: `"stratonovich"` (Heun, body form) or `"ito"` (Euler-Maruyama with the
      divergence drift); the same process.
    - `initial_pose`: `(3,)` or one per gait.
    - `brownian`: `"tree"` (default), a `diffrax.VirtualBrownianTree`: the Brownian path is
      a function of the key alone, the same for every step size (convergence studies);
      each increment costs `log2(duration / step)` draws. `"grid"`: one draw per step from
      `fold_in(key, step)`, reproducible from the key for the same steps only; cheaper
      for long runs. Both are differentiable pathwise.
    - `validate`, `check`: as for `simulate` (certify the gait first when called eagerly;
      the run-time check of its sides at the nodes, also under `jit`; `check=False`: NaN
      poses for an invalid gait).
    Returns poses `(..., R, T, 3)` with the gaits' batch axes first."""
    require_float64()
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError("brownian_trajectories(gait, robot, kT, key) needs a trijax.Gait and a trijax.Robot")
    if calculus not in CALCULI:
        raise ValueError(f"calculus must be one of {CALCULI}, got {calculus!r}")
    if not isinstance(adjoint, diffrax.AbstractAdjoint):
        raise ValueError(f"adjoint must be a diffrax adjoint, got {adjoint!r}")
    if brownian not in BROWNIAN:
        raise ValueError(f"brownian must be one of {BROWNIAN}, got {brownian!r}")
    for name, v in (("periods", periods), ("realisations", realisations), ("steps_per_period", steps_per_period),
                    ("samples_per_period", samples_per_period)):
        checks.integer(name, v)
    if steps_per_period % samples_per_period:
        raise ValueError(f"steps_per_period ({steps_per_period}) must be a multiple of samples_per_period "
                         f"({samples_per_period})")
    kT = checks.leaf("kT", kT, lambda v: v > 0, "a positive finite scalar")
    key = checks.key(key)
    if checks.flag("validate", validate) and not is_traced(gait, robot):
        validate_gait(gait, robot)
    batch = gait.batch_shape
    flat = jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[len(batch):]), gait)
    n = flat.mean.shape[0]

    def per_gait(x, size, name):
        x = as_float64(x, name)
        checks.values("brownian_trajectories", None, **{name: x})
        if x.shape == (size,):
            return jnp.broadcast_to(x, (n, size))
        if x.shape == batch + (size,):
            return x.reshape(n, size)
        shapes = f"({size},)" + (f" or {batch + (size,)} (one per gait)" if batch else "")
        raise ValueError(f"brownian_trajectories: {name} must have shape {shapes}, got {x.shape}")

    point = per_gait(jnp.zeros(2) if point is None else point, 2, "point")
    pose0 = per_gait(initial_pose, 3, "initial_pose")
    # The divergence drift is part of the Ito form and implied by the Stratonovich one;
    # `_extra_drift` overrides its factor (tests: left out or counted twice, both wrong).
    extra = jnp.float64((1.0 if calculus == "ito" else 0.0) if _extra_drift is None else _extra_drift)
    mode = mode_for(check, gait, robot, kT)
    ts, poses, diag = _solve(flat, robot, kT, key, point, pose0, extra, int(periods), int(realisations),
                             int(steps_per_period), int(samples_per_period), calculus, brownian, adjoint,
                             kernel_mode(mode), batch)
    if mode == "flag":
        raise_invalid(local_part(gait), robot, jax.tree_util.tree_map(lambda x: x.reshape(batch), diag),
                      _default_nodes(gait.harmonics))
    return BrownianTrajectory(times=ts, poses=poses.reshape(batch + poses.shape[1:]))
