"""The robot: sphere radius and hydrodynamic model."""

from __future__ import annotations

import equinox as eqx
import jax
import numpy as np

from .._precision import as_float64, to_device
from .._typing import Array, Float
from ._gait import Gait
from ._models import HydroModel, as_model
from ._spin import SpinMode, as_spin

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

    `spin` says how the spheres turn (`trijax._core._spin`): `"free"` (default: torque-free
    spheres, the seed's model), `"body"` (glued to the body frame, which follows sphere 1;
    `tj.BodySpin(frame="mean")` for the rods' mean orientation, the same for every
    labelling), `"rod"` (each fixed to a rod, `tj.RodSpin(rods)` to choose which), or a
    `trijax.SpinMode`; static structure.
    Constrained spins need a mobility-law model (the seed's first-order `"oseen-linear"` has
    no rotational block: at its order all spin modes agree).

    `collinear=True`: the spheres are held on a line by two arms, `l` (spheres 1-2) and `m`
    (spheres 2-3), sphere 2 between the others: the three-sphere swimmer of Najafi and
    Golestanian (2004), the limit `k = l + m` of the triangle. Its gaits have `k = l + m`
    at every instant (`trijax.collinear_gait` builds them; the optimiser's `GaitSpace` ties
    `k` to `l + m`); it moves along its axis only and does not rotate (`_solve`,
    "Collinear robot"). Static structure.
    """

    radius: Float[Array, ""]
    model: HydroModel
    spin: SpinMode
    collinear: bool = eqx.field(static=True)

    def __init__(self, radius=DEFAULT_RADIUS, model="rpy", spin="free", collinear=False):
        model = as_model(model)
        spin = as_spin(spin)
        if spin.constrained and model.resistance:
            raise ValueError(
                f"spin={spin.name!r} needs a mobility-law model with rotational blocks; {model.name!r} is the "
                "seed's first-order resistance law, at whose order the spheres' spin has no effect "
                "(use spin='free', or model='oseen' or 'rpy')")
        radius = as_float64(radius, "robot.radius")
        if radius.shape != ():
            raise ValueError(f"robot.radius must be a scalar, got shape {radius.shape}")
        if not isinstance(radius, jax.core.Tracer):
            r = float(radius)
            if not (r > 0.0 and r < float("inf")):
                raise ValueError(f"robot.radius must be positive and finite, got {r}")
        self.radius = radius
        self.model = model
        self.spin = spin
        if not isinstance(collinear, bool):
            raise ValueError(f"collinear must be True or False, got {collinear!r}")
        self.collinear = collinear

    @classmethod
    def from_delta(cls, delta=DEFAULT_DELTA, model="rpy", length_scale=1.0, spin="free", collinear=False) -> "Robot":
        """The robot with the seed's `delta = 3R/(4L)` (eq. small-par) for mean size `L`."""
        delta, length_scale = as_float64(delta, "delta"), as_float64(length_scale, "length_scale")
        traced = isinstance(delta, jax.core.Tracer) or isinstance(length_scale, jax.core.Tracer)
        if not traced:  # the same operations on the host: eagerly, each would compile a program
            delta, length_scale = np.asarray(delta), np.asarray(length_scale)
        radius = 4.0 * delta * length_scale / 3.0
        return cls(radius=radius if traced else to_device(radius), model=model, spin=spin, collinear=collinear)

    def delta(self, gait) -> Float[Array, "..."]:
        """The seed's `delta = 3R/(4L)` with `3L = kbar + lbar + mbar`."""
        if not isinstance(gait, Gait):
            raise ValueError(f"Robot.delta(gait) needs a trijax.Gait, got {type(gait).__name__}")
        return 0.75 * self.radius / gait.length_scale

    def with_radius(self, radius) -> "Robot":
        """The same model and spin mode with another sphere radius."""
        return Robot(radius, self.model, self.spin, self.collinear)

    def structure_options(self) -> dict:
        """The robot's structure beyond its model, as plain values for run folders and gait
        files: `{"spin": name, **the mode's options, "collinear": True}` (`SpinMode.options`: the
        rods, a body spin's frame), each only where it differs from the default (so records of
        default robots stay as they were)."""
        out = {}
        if self.spin.name != "free":
            out["spin"] = self.spin.name
            out.update(self.spin.options())
        if self.collinear:
            out["collinear"] = True
        return out

    @staticmethod
    def structure_from(entry: dict) -> dict:
        """`Robot(...)` keyword arguments from a record of `structure_options`."""
        from ._spin import spin_from_record

        return {"spin": spin_from_record(entry), "collinear": bool(entry.get("collinear", False))}

    def with_spin(self, spin) -> "Robot":
        """The same radius and model with another spin mode."""
        return Robot(self.radius, self.model, spin, self.collinear)
