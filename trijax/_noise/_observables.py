"""Observables of Brownian ensembles: mean-square displacement, orientation correlation,
effective diffusivity with its error bar, Peclet number, and their SI values.

Inputs are ensembles of poses `(..., R, T, 3)` sampled at times `times` `(T,)` (from
`brownian_trajectories` or `random_walk`); `R` independent robots, so the standard error of
an average over robots is the sample standard deviation over `sqrt(R)` (error bars
below), whatever the correlations along each trajectory.

- `msd`: `<|X(t) - X(0)|^2>` over robots.
- `time_averaged_msd`: for equally spaced samples, the average over robots and over every
  time origin of `|X(t0 + lag) - X(t0)|^2`. The motion is invariant under rigid motions of
  the lab, so increments are stationary and this estimates the same MSD with more data.
- `effective_diffusivity`: `MSD(lag) / (4 lag)` at a long lag (`>> 1/D_r`), with the
  standard error over robots: the long-time diffusivity `D_eff = lim MSD / 4t`, which
  does not depend on the body point followed (two points differ by a bounded distance).
- `orientation_correlation`: `<exp(i (theta(t) - theta(0)))>`, which is
  `exp(-D_r t + i Omega t)` for rotational diffusion `D_r` about a mean rate `Omega`.
- `peclet`: `Pe = V L / D` (lengths in `L`, so `Pe = V / D` in the robot's units).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core._units import Units
from .._typing import Array, Float


class PoseEnsemble(eqx.Module):
    """Poses of many realisations: `times` `(T,)` (in `1/omega`), `poses` `(..., R, T, 3)`,
    `(X, Y, theta)` with the gaits' batch axes, then the realisations, then time; what the
    observables below take (`poses`)."""

    times: Float[Array, " T"]
    poses: Float[Array, "... R T 3"]

    @property
    def positions(self):
        return self.poses[..., :2]

    @property
    def theta(self):
        return self.poses[..., 2]


def _poses(poses, what: str, robots: int = 1):
    """`poses` as a float64 array `(..., R, T, 3)`, or a `ValueError` naming `what`."""
    x = jnp.asarray(poses, jnp.float64)
    if x.ndim < 3 or x.shape[-1] != 3:
        raise ValueError(f"{what}: poses must have shape (..., robots, times, 3) (X, Y, theta), got {x.shape}")
    if x.shape[-3] < robots:
        raise ValueError(f"{what}: the standard error needs at least {robots} robots, got {x.shape[-3]}")
    if not isinstance(x, jax.core.Tracer):
        finite = np.isfinite(np.asarray(x)).all(axis=-1)
        if not finite.all():  # NaN statistics otherwise, silently
            at = np.argwhere(~finite)[0]
            raise ValueError(f"{what}: non-finite pose at robot {at[-2]}, sample {at[-1]}"
                             + (f" (batch index {tuple(int(i) for i in at[:-2])})" if len(at) > 2 else ""))
    return x


def _positions(poses):
    return poses[..., :2]


def msd(poses):
    """`(mean, standard error)` over robots of `|X(t) - X(0)|^2`, shape `(..., T)` each
    (`poses` `(..., R, T, 3)`, `R >= 2`)."""
    x = _positions(_poses(poses, "msd", robots=2))
    d2 = jnp.sum((x - x[..., :1, :]) ** 2, axis=-1)  # (..., R, T)
    n = d2.shape[-2]
    return jnp.mean(d2, axis=-2), jnp.std(d2, axis=-2, ddof=1) / np.sqrt(n)


def time_averaged_msd(poses, lags):
    """`(mean, standard error)` of `|X(t0 + lag) - X(t0)|^2`, averaged over all origins `t0`
    of each robot, then over robots (error bar from the spread over robots); `lags` in
    samples (integers `>= 1`). Shapes `(..., len(lags))`."""
    x = _positions(_poses(poses, "time_averaged_msd", robots=2))
    means, errors = [], []
    if np.ndim(lags) != 1 or isinstance(lags, str):
        raise ValueError(f"time_averaged_msd: lags must be a sequence of integers >= 1, got {lags!r}")
    for lag in lags:
        lag = checks.integer("lag", lag)
        if not 1 <= lag < x.shape[-2]:
            raise ValueError(f"lag {lag} out of range 1..{x.shape[-2] - 1}")
        d2 = jnp.mean(jnp.sum((x[..., lag:, :] - x[..., :-lag, :]) ** 2, axis=-1), axis=-1)  # (..., R)
        means.append(jnp.mean(d2, axis=-1))
        errors.append(jnp.std(d2, axis=-1, ddof=1) / np.sqrt(d2.shape[-1]))
    return jnp.stack(means, axis=-1), jnp.stack(errors, axis=-1)


def effective_diffusivity(poses, times, lag: int):
    """`(D_eff, standard error)`: `MSD(lag) / (4 lag)` from `time_averaged_msd` at `lag`
    samples (choose `lag dt >> 1/D_r`)."""
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size < 2 or not (np.isfinite(t).all() and (np.diff(t) > 0).all()):
        raise ValueError(f"effective_diffusivity: times must be increasing finite sample times (T,), "
                         f"got shape {t.shape}")
    samples = np.shape(poses)[-2] if np.ndim(poses) >= 3 else None
    if samples is not None and samples != t.size:
        raise ValueError(f"effective_diffusivity: {t.size} times for {samples} samples of the poses")
    m, e = time_averaged_msd(poses, [lag])
    dt = float(t[1] - t[0])
    return m[..., 0] / (4.0 * lag * dt), e[..., 0] / (4.0 * lag * dt)


def orientation_correlation(poses):
    """`(mean, standard error)` over robots of `exp(i (theta(t) - theta(0)))` (complex mean;
    the error of its real and imaginary parts combined)."""
    th = _poses(poses, "orientation_correlation", robots=2)[..., 2]
    z = jnp.exp(1j * (th - th[..., :1]))
    n = z.shape[-2]
    return jnp.mean(z, axis=-2), jnp.sqrt(jnp.var(z.real, axis=-2, ddof=1) + jnp.var(z.imag, axis=-2, ddof=1)) / np.sqrt(n)


def peclet(speed, diffusivity, length=1.0):
    """`Pe = V L / D`: directed against diffusive transport over one body size. Called
    eagerly, the speed must be finite and `>= 0`, the diffusivity and length finite and
    positive."""
    checks.values("peclet", ">= 0", speed=speed)
    checks.values("peclet", "> 0", diffusivity=diffusivity, length=length)
    return speed * length / diffusivity


class ThermalSI(eqx.Module):
    """SI values of a gait's thermal motion (`in_si`)."""

    speed: float  # m/s
    diffusivity: float  # translational D, m^2/s
    rotational_diffusivity: float  # D_r, 1/s
    effective_diffusivity: float  # D_eff, m^2/s
    peclet: float  # V L / D


def in_si(units: Units, speed, diffusivity, rotational_diffusivity, effective) -> ThermalSI:
    """Convert robot-unit values (`L omega`, `L^2 omega`, `omega`) with `units`."""
    if not isinstance(units, Units):
        raise ValueError(f"in_si needs a trijax.Units first, got {type(units).__name__}")
    checks.number("in_si: speed", speed, ">= 0")
    checks.number("in_si: diffusivity", diffusivity, "> 0")
    checks.number("in_si: rotational_diffusivity", rotational_diffusivity, ">= 0")
    checks.number("in_si: effective", effective, "> 0")
    scale = units.length**2 * units.omega
    return ThermalSI(
        speed=float(units.speed_m_per_s(speed)),
        diffusivity=float(diffusivity) * scale,
        rotational_diffusivity=float(units.rate_rad_per_s(rotational_diffusivity)),
        effective_diffusivity=float(effective) * scale,
        peclet=float(peclet(speed, diffusivity)),
    )
