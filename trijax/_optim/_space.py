"""Unconstrained parameters -> gaits that are valid at every instant of the period.

Constraints (issue: gait optimisation): each side stays within `mean_i (1 +- eps_max)`; no
two spheres closer than `2R + gap`; the triangle inequalities hold with margin
`margin * (kbar + lbar + mbar)`. Mechanism: **reparametrisation**, so every iterate of any
optimiser is a valid gait by construction, with no penalty to tune.

1. *Amplitude.* Side `i`'s oscillation is `p_i(tau) = sum_n a_in cos(n tau) + b_in sin(n tau)`
   for raw coefficients `(a, b)`. Let `U_i >= max_tau |p_i|` be the certified bound "grid
   maximum + h^2 M2 / 8" (`trijax._core._fourier.peak_bound`). The gait's coefficients are
   `(a, b) * eps_max mean_i tanh(U_i) / U_i`, so `max_tau |side_i - mean_i| <=
   eps_max mean_i tanh(U_i) < eps_max mean_i` exactly, for every `tau`. (For one harmonic
   `U_i = |(a, b)|` exactly.)
2. *Contact and triangle.* Given (1), every side lies in the box
   `[mean_i (1 - eps_max), mean_i (1 + eps_max)]`. The constructor checks that the *whole
   box* consists of valid triangles (`mean_i (1 - eps_max) >= 2R + gap` and
   `mean_j (1 - eps_max) + mean_k (1 - eps_max) - mean_i (1 + eps_max) >= margin P`) and
   raises a `ValueError` with the largest feasible `eps_max` otherwise.
3. *Free mean shape* (optional, perimeter `P` fixed): the mean moves in the largest disk,
   within the plane `kbar + lbar + mbar = P`, on which the box of (2) stays valid:
   `mean = centre + rho * tanh(|z|) z/|z|` for two raw parameters `z`.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._compile import RUN_ONCE_CPU, cpu_jit
from .._core import _fourier
from .._core._gait import Gait, check_finite
from .._core._robot import Robot

# In-plane orthonormal basis of {x : x1 + x2 + x3 = 0}.
_PLANE = np.array([[2.0, -1.0, -1.0], [0.0, 1.0, -1.0]]) / np.array([[np.sqrt(6.0)], [np.sqrt(2.0)]])


def box_limits(eps_max: float, radius: float, gap: float, margin: float, perimeter: float):
    """`(lo, hi)` such that mean sides in `[lo, hi]` (summing to `perimeter`) keep the whole
    amplitude box valid."""
    lo = (2.0 * radius + gap) / (1.0 - eps_max)
    hi = perimeter * (1.0 - eps_max - margin) / 2.0
    return lo, hi


def max_feasible_eps(mean, robot: Robot, gap: float = 0.0, margin: float = 0.01) -> float:
    """Largest `eps_max` for which the amplitude box around `mean` is all valid triangles
    for `robot`'s spheres (module docstring, point 2); negative where `mean` itself is not
    one (its spheres overlap, or its triangle is flatter than `margin`): no amplitude is
    feasible, which `GaitSpace` and the command line then say."""
    mean = np.asarray(mean, float)
    if not isinstance(robot, Robot):
        raise ValueError(f"max_feasible_eps needs a trijax.Robot, got {type(robot).__name__}")
    if mean.shape != (3,) or not (np.isfinite(mean).all() and (mean > 0).all()):
        raise ValueError(f"max_feasible_eps: mean must be three positive finite sides, got {mean.tolist()}")
    gap = checks.number("max_feasible_eps: gap", gap, ">= 0")
    margin = checks.number("max_feasible_eps: margin", margin, ">= 0")
    p = mean.sum()
    contact = 1.0 - (2.0 * float(robot.radius) + gap) / mean.min()
    if robot.collinear:  # a straight robot: contact only (k = l + m is tied, not bounded)
        return float(1.0 - (2.0 * float(robot.radius) + gap) / mean[1:].min())
    # mean_j (1-e) + mean_k (1-e) - mean_i (1+e) >= margin p  <=>  e <= (p - 2 mean_i - margin p) / p
    tri = min((p - 2.0 * m - margin * p) / p for m in mean)
    return float(min(contact, tri))


def _leaf(x) -> jax.Array:
    return jnp.asarray(x, jnp.float64)


class GaitSpace(eqx.Module):
    """The map from raw parameters to valid gaits of `robot` (module docstring).

    Raw parameters are a dict `{"coef": (..., 3, 2, H)}` (`[side, cos/sin, harmonic]`) plus
    `{"shape": (..., 2)}` when `free_mean`. Any real values give a valid gait.

    The robot is the source of the sphere radius (and the model the optimiser evaluates).
    Numbers (the robot's radius, `mean`, `eps_max`, `gap`, `margin`) are array leaves, so
    spaces that differ only in them share compiled code; `harmonics` and `free_mean` are
    structure.
    """

    robot: Robot
    mean: jax.Array  # (3,): the fixed mean, or the centre of the free-mean disk
    eps_max: jax.Array
    disk: jax.Array  # radius of the free-mean disk (0 if fixed)
    gap: jax.Array
    margin: jax.Array
    harmonics: int = eqx.field(static=True)
    free_mean: bool = eqx.field(static=True)
    grid: int = eqx.field(static=True)

    def __init__(self, robot: Robot, mean=(1.0, 1.0, 1.0), harmonics: int = 2, eps_max: float = 0.2,
                 gap: float = 0.0, margin: float = 0.01, free_mean: bool = False):
        if not isinstance(robot, Robot):
            raise ValueError(f"GaitSpace(robot, ...) needs a trijax.Robot first, got {type(robot).__name__}")
        free_mean = checks.flag("free_mean", free_mean)
        try:
            mean_np = np.asarray(mean, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"mean must be three positive finite side lengths, got {mean!r:.60}") from None
        if mean_np.shape != (3,) or not np.all(np.isfinite(mean_np)) or np.any(mean_np <= 0):
            raise ValueError(f"mean must be three positive finite side lengths, got {mean}")
        checks.integer("harmonics", harmonics)
        eps_max = checks.number("eps_max", eps_max, "(0, 1)")
        gap, margin = checks.number("gap", gap, ">= 0"), checks.number("margin", margin, ">= 0")
        radius = float(robot.radius)
        feasible = max_feasible_eps(mean_np, robot, gap, margin)
        if eps_max > feasible:
            raise ValueError(
                f"eps_max = {eps_max:g} allows sides outside the valid triangles for mean {mean_np.tolist()}, "
                f"R = {radius:g}, gap = {gap:g}, margin = {margin:g}: the largest feasible eps_max is {feasible:.4g}"
            )
        disk = 0.0
        if free_mean:
            lo, hi = box_limits(eps_max, radius, gap, margin, mean_np.sum())
            centre = np.full(3, mean_np.sum() / 3.0)
            # In-plane distance from the centre to the faces mean_i = lo, hi.
            disk = float(min(hi - centre[0], centre[0] - lo) * np.sqrt(6.0) / 2.0)
            mean_np = centre
        self.robot = robot
        self.mean = _leaf(mean_np)
        self.eps_max = _leaf(eps_max)
        self.disk = _leaf(disk)
        self.gap = _leaf(gap)
        self.margin = _leaf(margin)
        self.harmonics = int(harmonics)
        self.free_mean = bool(free_mean)
        self.grid = max(64, 32 * int(harmonics))

    def options(self) -> dict:
        """The space as JSON values (for run fingerprints and reports; the robot apart)."""
        return {"mean": np.asarray(self.mean).tolist(), "harmonics": self.harmonics, "eps_max": float(self.eps_max),
                "gap": float(self.gap), "margin": float(self.margin), "free_mean": self.free_mean}

    # -- raw parameters ----------------------------------------------------------------
    # The maps below are jitted (module-level functions of the space): called eagerly, as
    # the driver, callbacks and tests do, they compile once per structure and shape instead
    # of once per primitive; inside a jit they are inlined.
    def init(self, key, starts: int | None = None, scale=1.0):
        """Random raw parameters (`starts` of them along a leading axis, or one). Harmonic `n`
        gets standard deviation `scale / n` so that low harmonics dominate."""
        starts = checks.integer("starts", starts, optional=True)
        scale = checks.leaf("scale", scale, lambda v: v >= 0, "finite and >= 0")
        return _init(self, checks.key(key), starts, scale)

    def params_shape(self, key, starts: int | None = None):
        """The shapes and dtypes of `init(key, starts)`'s parameters, without computing them
        (and without tracing again once traced)."""
        starts = checks.integer("starts", starts, optional=True)
        return _init.trace(self, checks.key(key), starts, jnp.asarray(1.0, jnp.float64)).out_info

    def mean_of(self, params):
        if not self.free_mean:
            return jnp.broadcast_to(self.mean, params["coef"].shape[:-3] + (3,))
        z = params["shape"]
        r = jnp.sqrt(jnp.sum(z * z, axis=-1, keepdims=True) + 1e-30)
        return self.mean + self.disk * (jnp.tanh(r) / r * z) @ jnp.asarray(_PLANE)

    def amplitude_bound(self, cos, sin):
        """Certified upper bound of `max_tau |sum_n cos_n cos(n tau) + sin_n sin(n tau)|` on this
        space's grid (last axis harmonics)."""
        return _fourier.peak_bound(cos, sin, self.grid, xp=jnp)

    def gait(self, params) -> Gait:
        """The valid gait of raw parameters `params` (leading axes are batch axes)."""
        keys = {"coef", "shape"} if self.free_mean else {"coef"}
        if not (isinstance(params, dict) and set(params) == keys
                and jnp.shape(params["coef"])[-3:] == (3, 2, self.harmonics)):
            raise ValueError(f"GaitSpace.gait needs the parameters of init or params_from_gait: a dict with "
                             f"{sorted(keys)}, coef (..., 3, 2, {self.harmonics})")
        return _gait(self, params)

    def params_from_gait(self, gait: Gait, fraction=0.9):
        """Raw parameters that reproduce the shape of `gait` (fixed mean only), scaled so that
        its relatively largest side uses `fraction` of its amplitude bound.

        With `B_i` the bound of side `i`'s coefficients `c_i` and `rel_i = B_i/(eps_max mean_i)`,
        raw `x_i = beta_i c_i` maps to `c_i eps_max mean_i tanh(beta_i B_i)/B_i`; choosing
        `tanh(beta_i B_i) = fraction rel_i / max(rel)` gives `fraction / max(rel) * c_i`.
        """
        if self.free_mean:
            raise ValueError("params_from_gait supports a fixed mean only")
        if not isinstance(gait, Gait):
            raise ValueError(f"params_from_gait: expected a trijax.Gait, got {type(gait).__name__}")
        if gait.harmonics > self.harmonics:
            raise ValueError(f"gait has {gait.harmonics} harmonics, the space {self.harmonics}")
        checks.number("fraction", fraction, "(0, 1)")
        check_finite(gait, "params_from_gait: gait")
        return _params_from_gait(self, gait, jnp.asarray(fraction, jnp.float64))


# The maps between parameters and gaits run once or a few times per run, eagerly (inside
# the optimiser's step they are inlined): compiled quickly (trijax/_compile.py).
@functools.partial(cpu_jit, cpu_options=RUN_ONCE_CPU, static_argnames=("starts",))
def _init(space: GaitSpace, key, starts, scale):
    shape = () if starts is None else (starts,)
    k1, k2 = jax.random.split(key)
    n = _fourier.harmonics_range(space.harmonics, jnp)
    coef = jax.random.normal(k1, shape + (3, 2, space.harmonics), dtype=jnp.float64) * (scale / n)
    params = {"coef": coef}
    if space.free_mean:
        params["shape"] = 0.5 * jax.random.normal(k2, shape + (2,), dtype=jnp.float64)
    return params


def _peak(space: GaitSpace, a, b):
    """`u` of the map `c -> eps_max mean tanh(u(c))/u(c) c`: the exact peak
    `sqrt(a^2 + b^2)` for one harmonic, the certified grid bound otherwise. Degree-1
    homogeneous, so `params_from_gait` inverts the map with the same `u`."""
    if space.harmonics == 1:
        return jnp.sqrt(a[..., 0] ** 2 + b[..., 0] ** 2 + 1e-300)
    return space.amplitude_bound(a, b)


@functools.partial(cpu_jit, cpu_options=RUN_ONCE_CPU)
def _gait(space: GaitSpace, params) -> Gait:
    mean = space.mean_of(params)
    a, b = params["coef"][..., 0, :], params["coef"][..., 1, :]
    u = _peak(space, a, b)
    factor = (space.eps_max * mean * jnp.tanh(u) / u)[..., None]
    cos, sin = factor * a, factor * b
    if space.robot.collinear:  # a straight robot: k = l + m (its k parameters are unused)
        tie = lambda x: x.at[..., 0, :].set(x[..., 1, :] + x[..., 2, :])  # noqa: E731
        mean = mean.at[..., 0].set(mean[..., 1] + mean[..., 2])
        cos, sin = tie(cos), tie(sin)
    return Gait(mean, cos, sin)


@functools.partial(cpu_jit, cpu_options=RUN_ONCE_CPU)
def _params_from_gait(space: GaitSpace, gait: Gait, fraction):
    cos = _fourier.pad_harmonics(gait.cos, space.harmonics)
    sin = _fourier.pad_harmonics(gait.sin, space.harmonics)
    bound = _peak(space, cos, sin)  # the map's own `u` (one harmonic: the certified bound distorted the shape)
    rel = bound / (space.eps_max * space.mean)
    # Below 1 also where rounding puts a side at the edge (a gait of the space at `tanh(u)`
    # within an ulp of 1): `arctanh(1)` is infinite, that of the largest double below 1 is
    # 18.7, whose `tanh` gives the gait back to rounding.
    t = jnp.minimum(fraction * rel / jnp.max(rel, axis=-1, keepdims=True), np.nextafter(1.0, 0.0))
    beta = jnp.where(bound > 0, jnp.arctanh(t) / jnp.where(bound > 0, bound, 1.0), 0.0)
    return {"coef": jnp.stack([cos, sin], axis=-2) * beta[..., None, None]}
