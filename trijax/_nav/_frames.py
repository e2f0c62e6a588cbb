"""The robot within the periods of a sequence: poses and shapes at chosen instants, for
figures and animations.

A sequence of whole periods of members of a `Family` has its poses at the period starts
from the exact product of per-period maps (`Chain.poses`, `g_k = g_0 G_1 ... G_k`). Within
period `k` the pose is `g_k h_k(tau)`, where `h_k(tau)` is the motion from the period's
start (in its body frame) to fast time `tau`: the same left-invariant equation
`dh/dtau = h xi(q, q_dot)` started at the identity. `h_k` is not a per-period map (the
spectral quadrature gives the whole period only), so it comes from a short integration:
`trijax.simulate` of the period alone from the identity, sampled at `samples` equispaced
instants (`within_periods`; diffrax, `rtol = 1e-12`). The frames (`frames`) compose the two:

    pose(k + j / f) = g_k h_k(2 pi j / f),   sides(k + j / f) = sides of gait k at 2 pi j / f,

the shapes exact from the gait coefficients, the poses at the period starts (`j = 0`, and
the end `k = N`) exactly the chain's, so the frames never drift from the exact motion. The
spheres are the lab-frame centres `trijax.lab_positions(sides, pose)`.
"""

from __future__ import annotations

import equinox as eqx
import numpy as np

from .. import _checks as checks
from .._core._geometry import lab_positions
from .._core._se2 import PERIOD, compose
from .._precision import to_device
from .._typing import Array, Float
from ._family import Family


def within_periods(family: Family, cos, sin, samples: int = 16) -> np.ndarray:
    """`(N, samples + 1, 3)`: `[k, j]` the motion `h_k(2 pi j / samples)` from the start of
    period `k` (coefficients `cos[k]`, `sin[k]`, `(N, 3, H)`) to the `j`-th instant, in the
    body frame of that start (module docstring), by `trijax.simulate` from the identity.
    One compiled integration serves every period (the same shapes), and a gait that recurs
    (a plan repeats its primitives for hundreds of periods) is integrated once."""
    checks.integer("samples", samples)
    from .._core._integrate import simulate  # diffrax, only when integrating (trijax/__init__.py)

    cos, sin = np.asarray(cos), np.asarray(sin)
    n = int(cos.shape[0])
    rows = np.concatenate([cos.reshape(n, -1), sin.reshape(n, -1)], axis=1)
    distinct, which = np.unique(rows, axis=0, return_index=True, return_inverse=True)[1:]
    out = [np.asarray(simulate(family.gait(cos[k], sin[k]), family.robot, periods=1, samples_per_period=int(samples),
                               validate=False).poses) for k in distinct]
    return np.stack(out)[np.reshape(which, -1)]


class Frames(eqx.Module):
    """Instants of a sequence (`frames`): `times` `(F,)` in periods from the start,
    `period` `(F,)` the period each lies in (`N` for the end), `poses` `(F, 3)` (centroid
    and orientation), `sides` `(F, 3)`, `spheres` `(F, 3, 2)` lab-frame sphere centres."""

    times: Float[Array, "F"]
    period: Array
    poses: Float[Array, "F 3"]
    sides: Float[Array, "F 3"]
    spheres: Float[Array, "F 3 2"]

    @property
    def count(self) -> int:
        return int(self.times.shape[0])


def frames(family: Family, cos, sin, poses, within, per_period: int = 4, max_frames: int = 200) -> Frames:
    """The robot at `per_period` equispaced instants of each period and at the end
    (module docstring): `poses` `(N + 1, 3)` the chain's poses at the period starts, `within`
    `(N, S + 1, 3)` from `within_periods` with `S` a multiple of `per_period`. At most
    `max_frames` frames: a longer sequence shows an evenly spaced subset of its periods
    (always the first and the last), each whole, so `1 + per_period x` (periods shown)
    frames."""
    poses, within = np.asarray(poses, float), np.asarray(within, float)
    n = int(np.shape(cos)[0])
    checks.integer("per_period", per_period)
    checks.integer("max_frames", max_frames)
    if poses.shape != (n + 1, 3) or within.ndim != 3 or within.shape[0] != n or within.shape[2] != 3:
        raise ValueError(f"poses must be ({n + 1}, 3) and within ({n}, S + 1, 3) for {n} periods, got "
                         f"{poses.shape} and {within.shape}")
    samples = within.shape[1] - 1
    if samples % per_period:
        raise ValueError(f"within has {samples} samples per period, not a multiple of per_period = {per_period}")
    if max_frames < per_period + 1:
        raise ValueError(f"max_frames = {max_frames} leaves no whole period of {per_period} frames and the end")
    shown = n if n * per_period + 1 <= max_frames else (max_frames - 1) // per_period
    ks = np.unique(np.round(np.linspace(0, n - 1, shown)).astype(int)) if shown < n else np.arange(n)
    j = np.arange(per_period)
    k_f = np.repeat(ks, per_period)
    j_f = np.tile(j, len(ks))
    rel = within[k_f, j_f * (samples // per_period)]
    pose_f = np.asarray(compose(to_device(poses[k_f]), to_device(rel)))
    tau = PERIOD * j / per_period
    gaits = family.gait(to_device(np.asarray(cos)[ks]), to_device(np.asarray(sin)[ks]))
    sides_f = np.asarray(gaits.sides(tau)).reshape(-1, 3)  # (periods shown, per_period, 3), period-major
    # The end: the last period's end pose (the chain's), the shape back at the base.
    pose_f = np.concatenate([pose_f, poses[-1:]])
    sides_f = np.concatenate([sides_f, np.asarray(family.base)[None]])
    times = np.concatenate([k_f + j_f / per_period, [float(n)]])
    spheres = np.asarray(lab_positions(to_device(sides_f), to_device(pose_f)))
    return Frames(times=times, period=np.concatenate([k_f, [n]]), poses=pose_f, sides=sides_f, spheres=spheres)
