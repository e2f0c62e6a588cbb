"""The robot: sphere radius and hydrodynamic model."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._precision import as_float64
from .._typing import Array, Float
from ._models import HydroModel, as_model

# The seed's setting delta = 3R/(4L) = 0.1 for L = 1: the one default sphere radius of the
# API, the command line and the optimiser.
DEFAULT_DELTA = 0.1
DEFAULT_RADIUS = 4.0 * DEFAULT_DELTA / 3.0


class Robot(eqx.Module):
    """Three equal rigid spheres of radius `radius` (in the gait's length unit) in Stokes flow.

    `model` is a `trijax.HydroModel` (`tj.RPY()`, `tj.Oseen()`, `tj.OseenLinear()`,
    `tj.Stokes()`, or a user subclass), or its alias from `CONVENTIONS.md` (`"rpy"`,
    `"oseen"`, `"oseen-linear"`, `"stokes"`). The model's class is static structure;
    `radius` is a differentiable leaf, so changing it does not recompile. The default radius
    is the seed's `delta = 3R/(4L) = 0.1` for `L = 1`.
    """

    radius: Float[Array, ""]
    model: HydroModel

    def __init__(self, radius=DEFAULT_RADIUS, model="rpy"):
        model = as_model(model)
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
    def from_delta(cls, delta=DEFAULT_DELTA, model="rpy", length_scale=1.0) -> "Robot":
        """The robot with the seed's `delta = 3R/(4L)` (eq. small-par) for mean size `L`."""
        return cls(radius=4.0 * jnp.asarray(delta, jnp.float64) * length_scale / 3.0, model=model)

    def delta(self, gait) -> Float[Array, "..."]:
        """The seed's `delta = 3R/(4L)` with `3L = kbar + lbar + mbar`."""
        return 0.75 * self.radius / gait.length_scale

    def with_radius(self, radius) -> "Robot":
        """The same model with another sphere radius."""
        return Robot(radius, self.model)
