"""The robot: sphere radius and the hydrodynamic model."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._precision import as_float64
from .._typing import Array, Float

MODELS = ("stokes", "oseen-linear", "oseen", "rpy")


class Robot(eqx.Module):
    """Three equal rigid spheres of radius `radius` (in the gait's length unit) in Stokes flow.

    `model` (static) picks the hydrodynamic interaction, see `trijax.MODELS`:

    - `"stokes"`: each sphere feels only its own drag `-v` (no interactions);
    - `"oseen-linear"`: the seed's eq. (forces-Stokes), `F = -v + delta * Pi`, as printed;
    - `"oseen"`: the Oseen (point-force) mobility, inverted exactly;
    - `"rpy"`: the Rotne-Prager-Yamakawa mobility for non-overlapping equal spheres.

    `radius` is a differentiable leaf; changing it does not recompile.
    """

    radius: Float[Array, ""]
    model: str = eqx.field(static=True)

    def __init__(self, radius=0.05, model: str = "rpy"):
        if model not in MODELS:
            raise ValueError(f"unknown hydrodynamic model {model!r}; choose one of {MODELS}")
        radius = as_float64(radius, "robot.radius")
        if radius.shape != ():
            raise ValueError(f"robot.radius must be a scalar, got shape {radius.shape}")
        if not isinstance(radius, jax.core.Tracer):
            r = float(radius)
            if not (r > 0.0 and r < float("inf")):
                raise ValueError(f"robot.radius must be positive and finite, got {r}")
        self.radius = radius
        self.model = model

    @classmethod
    def from_delta(cls, delta, model: str = "rpy", length_scale=1.0) -> "Robot":
        """The robot with the seed's `delta = 3R/(4L)` (eq. small-par) for mean size `L`."""
        return cls(radius=4.0 * jnp.asarray(delta, jnp.float64) * length_scale / 3.0, model=model)

    def delta(self, gait) -> Float[Array, "..."]:
        """The seed's `delta = 3R/(4L)` with `3L = kbar + lbar + mbar`."""
        return 0.75 * self.radius / gait.length_scale
