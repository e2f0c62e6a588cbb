"""What to optimise: objectives, constraints and the `Problem` that combines them.

An *objective* is a scalar to maximise; a *constraint* is a residual that must vanish
(equality) or be non-positive (inequality). Both are functions of the `Measures` of a gait
(`trijax._optim._evaluators`: mean velocity, `Omega`, speed, mean power) and are small
`eqx.Module` classes: the class is the static structure of the optimiser's compiled code,
and every number it carries (a direction, a target) is an array leaf, so changing the
number does not recompile. The optimiser (`trijax._optim._optimize`) meets the
constraints by an augmented Lagrangian to a stated tolerance, not by a penalty weight.

All quantities are normalised by the problem's scales (`Scales`): speed by
`delta eps_max^2 L`, rotation rate and power by `eps_max^2`, so that values are O(1) for
any robot size and amplitude; tolerances are stated in these normalised units.

**Directions** are angles in radians in the body frame at `tau = 0`, counter-clockwise
from the body x-axis (centroid to sphere 1), here and on the command line.

**Efficiency.** trijax maximises the scale-free *speed per unit power*
`e = |V_bar| / <P>` (seed units: `V` in `L omega`, `P` in `6 pi eta R L^2 omega^2`; multiply
by `6 pi eta R L omega` for a dimensionless number). At small amplitude both `|V_bar|` and
`<P>` are quadratic in the amplitude, so `e` does not depend on the stroke size: it is the
ratio that `trijax.optimal_stroke` maximises in closed form. Lighthill's efficiency
`eta_L = c |V_bar|^2 / <P>` (`c` the drag coefficient of the rigid mean triangle towed
along `V_bar`) is reported alongside; it grows as `eps^2`.

**Adding an objective** is one subclass of `Objective` in any file: a `name` (registered
in `OBJECTIVES`, so `Problem(name)` and `trijax optimize --objective name` accept it), and
`value(m, s)`, the normalised quantity to maximise. Optional: array fields for its numbers,
`strokes` (its closed-form small-amplitude counterpart, for the warm start), `moves = True`
if it needs the robot to translate (then a constraint with `still = True`, no translation,
contradicts it). A constraint is a subclass of `Constraint` the same way.
"""

from __future__ import annotations

import abc
import types
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._registry import register
from .._core._robot import Robot
from .._precision import as_float64
from .._typing import Array, Float
from ._evaluators import Measures

_OBJECTIVES: dict[str, type] = {}
_CONSTRAINTS: dict[str, type] = {}
OBJECTIVES = types.MappingProxyType(_OBJECTIVES)  # name -> class: exactly what Problem accepts
CONSTRAINTS = types.MappingProxyType(_CONSTRAINTS)


class Scales(eqx.Module):
    """Normalisation of the measures (array leaves: no recompilation across sizes)."""

    speed: jax.Array
    omega: jax.Array
    power: jax.Array

    @classmethod
    def of(cls, eps_max, radius, length) -> "Scales":
        """Speed `delta eps_max^2 L` (`delta = 3R/(4L)`), rate and power `eps_max^2`."""
        return cls(*_scales(eps_max, radius, length))


@jax.jit  # called eagerly (the optimiser's set-up): one program, not one per operation
def _scales(eps_max, radius, length):
    eps2 = jnp.asarray(eps_max, jnp.float64) ** 2
    delta = 0.75 * jnp.asarray(radius, jnp.float64) / length
    return delta * eps2 * length, eps2, eps2


# -- objectives ----------------------------------------------------------------------------
class Objective(eqx.Module):
    """A normalised scalar of the measures to maximise (module docstring)."""

    name: ClassVar[str]
    moves: ClassVar[bool] = False  # needs translation (contradicts no-translation)
    # The closed-form counterpart (`trijax.optimal_stroke` objective) for each set of
    # constraint names, sorted; none: no warm start.
    strokes: ClassVar[dict[tuple[str, ...], str]] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        register(_OBJECTIVES, cls, "an objective")

    @abc.abstractmethod
    def value(self, m: Measures, s: Scales):
        """The normalised objective, to maximise."""

    def describe(self) -> str:
        return self.name

    def options(self) -> dict:
        return {"name": self.name}


class Speed(Objective):
    """`|V_bar|`."""

    name: ClassVar[str] = "speed"
    moves: ClassVar[bool] = True
    strokes: ClassVar[dict] = {(): "speed", ("zero-rotation",): "speed-zero-rotation"}

    def value(self, m, s):
        return m.speed / s.speed


class SpeedAlong(Objective):
    """`V_bar . e`, `e = (cos direction, sin direction)` in body axes (module docstring)."""

    name: ClassVar[str] = "speed-along"
    moves: ClassVar[bool] = True
    direction: jax.Array

    def __init__(self, direction=0.0):
        self.direction = checks.leaf("direction", direction)

    def value(self, m, s):
        return (m.velocity[..., 0] * jnp.cos(self.direction) + m.velocity[..., 1] * jnp.sin(self.direction)) / s.speed

    def describe(self):
        return f"{self.name} along {float(self.direction):g} rad"

    def options(self):
        return {"name": self.name, "direction": float(self.direction)}


class Efficiency(Objective):
    """Speed per unit power `|V_bar| / <P>`."""

    name: ClassVar[str] = "efficiency"
    moves: ClassVar[bool] = True
    strokes: ClassVar[dict] = Speed.strokes

    def value(self, m, s):
        return (m.speed / m.power) / (s.speed / s.power)


class Rotation(Objective):
    """`Omega` (counter-clockwise positive)."""

    name: ClassVar[str] = "rotation"
    strokes: ClassVar[dict] = {(): "rotation", ("no-translation",): "pure-rotation"}

    def value(self, m, s):
        return m.omega / s.omega


class RotationEfficiency(Objective):
    """`Omega / <P>`."""

    name: ClassVar[str] = "rotation-efficiency"
    strokes: ClassVar[dict] = Rotation.strokes

    def value(self, m, s):
        return (m.omega / m.power) / (s.omega / s.power)


class Power(Objective):
    """`-<P>`: the least mean power (with a constraint that asks for motion)."""

    name: ClassVar[str] = "power"

    def value(self, m, s):
        return -m.power / s.power


# -- constraints ---------------------------------------------------------------------------
class Constraint(eqx.Module):
    """A normalised residual of the measures: `= 0` (`equality`) or `<= 0` (module docstring)."""

    name: ClassVar[str]
    equality: ClassVar[bool] = True
    size: ClassVar[int] = 1  # residual components
    excludes: ClassVar[tuple[str, ...]] = ()  # names of constraints it contradicts
    still: ClassVar[bool] = False  # forbids translation: contradicts objectives that move

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        register(_CONSTRAINTS, cls, "a constraint")

    @abc.abstractmethod
    def residual(self, m: Measures, s: Scales):
        """Shape `m.speed.shape + (size,)`."""

    def describe(self) -> str:
        return self.name.replace("-", " ")

    def options(self) -> dict:
        return {"name": self.name}


class ZeroRotation(Constraint):
    """`Omega = 0`: a straight swimmer."""

    name: ClassVar[str] = "zero-rotation"
    excludes: ClassVar[tuple[str, ...]] = ("target-omega", "target-radius")

    def residual(self, m, s):
        return (m.omega / s.omega)[..., None]


class NoTranslation(Constraint):
    """`V_bar = 0`: a pure rotor."""

    name: ClassVar[str] = "no-translation"
    size: ClassVar[int] = 2
    still: ClassVar[bool] = True
    excludes: ClassVar[tuple[str, ...]] = ("target-radius", "min-speed")

    def residual(self, m, s):
        return m.velocity / s.speed


class TargetOmega(Constraint):
    """`Omega = omega`."""

    name: ClassVar[str] = "target-omega"
    omega: jax.Array

    def __init__(self, omega):
        self.omega = checks.leaf("target_omega", omega)

    def residual(self, m, s):
        return ((m.omega - self.omega) / s.omega)[..., None]

    def describe(self):
        return f"Omega = {float(self.omega):g}"

    def options(self):
        return {"name": self.name, "omega": float(self.omega)}


class TargetRadius(Constraint):
    """Turn on a circle of radius `radius` (in `L`; positive: counter-clockwise):
    `r Omega - |V_bar| = 0`."""

    name: ClassVar[str] = "target-radius"
    radius: jax.Array

    def __init__(self, radius):
        self.radius = checks.leaf("target_radius", radius, lambda v: v != 0, "non-zero and finite")

    def residual(self, m, s):
        return ((self.radius * m.omega - m.speed) / s.speed)[..., None]

    def describe(self):
        return f"circle radius {float(self.radius):g} L"

    def options(self):
        return {"name": self.name, "radius": float(self.radius)}


class MinSpeed(Constraint):
    """`|V_bar| >= speed` (in `L omega`)."""

    name: ClassVar[str] = "min-speed"
    equality: ClassVar[bool] = False
    speed: jax.Array

    def __init__(self, speed):
        self.speed = checks.leaf("min_speed", speed, lambda v: v > 0, "positive and finite")

    def residual(self, m, s):
        return ((self.speed - m.speed) / s.speed)[..., None]

    def describe(self):
        return f"speed >= {float(self.speed):g}"

    def options(self):
        return {"name": self.name, "speed": float(self.speed)}


# -- the problem ---------------------------------------------------------------------------
class Problem(eqx.Module):
    """An objective to maximise, its constraints, and the feasibility tolerance.

    `Problem(objective, *, direction=None, zero_rotation=False, no_translation=False,
    target_omega=None, target_radius=None, min_speed=None, constraints=(), tol=1e-6)`:

    - `objective`: a name in `OBJECTIVES` or an `Objective`: `"speed"` (`|V_bar|`),
      `"speed-along"` (`V_bar . e` along the body-frame angle `direction`, radians),
      `"efficiency"` (`|V_bar| / <P>`), `"rotation"` (`Omega`), `"rotation-efficiency"`
      (`Omega / <P>`), `"power"` (minimise `<P>`).
    - `zero_rotation`: `Omega = 0`. `no_translation`: `V_bar = 0` (a pure rotor).
    - `target_omega`: `Omega = target_omega`. `target_radius`: turn on a circle of this
      radius (in `L`; positive: counter-clockwise), `r Omega - |V_bar| = 0`.
    - `min_speed`: `|V_bar| >= min_speed` (in `L omega`), e.g. with `objective="power"`.
    - `constraints`: further `Constraint` instances.
    - `tol`: feasibility tolerance on every normalised residual.

    Which objective and which constraints is static structure; their numbers and `tol` are
    array leaves (changing them does not recompile).
    """

    objective: Objective
    constraints: tuple
    tol: jax.Array

    def __init__(self, objective="efficiency", *, direction=None, zero_rotation: bool = False,
                 no_translation: bool = False, target_omega=None, target_radius=None, min_speed=None,
                 constraints=(), tol=1e-6):
        if isinstance(objective, str):
            if objective not in _OBJECTIVES:
                raise ValueError(f"unknown objective {objective!r}; choose one of {tuple(_OBJECTIVES)}")
            cls = _OBJECTIVES[objective]
            if direction is not None and "direction" not in getattr(cls, "__dataclass_fields__", {}):
                raise ValueError(f"direction applies to the speed-along objective, not to {objective!r}")
            objective = cls() if direction is None else cls(direction=direction)
        elif not isinstance(objective, Objective):
            raise ValueError(f"objective must be a name in OBJECTIVES or an Objective, got {objective!r}")
        elif direction is not None:
            raise ValueError("direction is a field of the objective; pass it to its class")
        for flag, value in (("zero_rotation", zero_rotation), ("no_translation", no_translation)):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{flag} must be True or False, got {value!r}")
        if isinstance(constraints, (str, Constraint)) or not hasattr(constraints, "__iter__"):
            raise ValueError(f"constraints must be a sequence of Constraint instances, got {constraints!r}")
        listed = []
        if zero_rotation:
            listed.append(ZeroRotation())
        if no_translation:
            listed.append(NoTranslation())
        if target_omega is not None:
            listed.append(TargetOmega(target_omega))
        if target_radius is not None:
            listed.append(TargetRadius(target_radius))
        if min_speed is not None:
            listed.append(MinSpeed(min_speed))
        for c in constraints:
            if not isinstance(c, Constraint):
                raise ValueError(f"constraints must be Constraint instances, got {c!r}")
            listed.append(c)
        names = [c.name for c in listed]
        for c in listed:
            if names.count(c.name) > 1:
                raise ValueError(f"the constraint {c.name!r} is given twice")
            clash = [n for n in c.excludes if n in names] + ([objective.name] if c.still and objective.moves else [])
            if clash:
                raise ValueError(f"{c.describe()} contradicts {' and '.join(clash)}")
        self.objective = objective
        self.constraints = tuple(listed)
        self.tol = checks.leaf("tol", tol, lambda v: v > 0, "positive and finite")

    # -- structure -----------------------------------------------------------------------
    @property
    def n_eq(self) -> int:
        return sum(c.size for c in self.constraints if c.equality)

    @property
    def n_ineq(self) -> int:
        return sum(c.size for c in self.constraints if not c.equality)

    def stroke(self) -> str | None:
        """The `trijax.optimal_stroke` objective that solves this problem at small amplitude,
        if there is one (the optimiser's warm start)."""
        return type(self.objective).strokes.get(tuple(sorted(c.name for c in self.constraints)))

    # -- values --------------------------------------------------------------------------
    def value(self, m: Measures, s: Scales):
        """The normalised objective to maximise."""
        return self.objective.value(m, s)

    def _residuals(self, m, s, equality):
        res = [c.residual(m, s) for c in self.constraints if c.equality == equality]
        return jnp.concatenate(res, axis=-1) if res else jnp.zeros(m.speed.shape + (0,))

    def equality(self, m: Measures, s: Scales):
        return self._residuals(m, s, True)

    def inequality(self, m: Measures, s: Scales):
        return self._residuals(m, s, False)

    def violation(self, m: Measures, s: Scales):
        """Largest normalised constraint violation (0 when feasible exactly)."""
        eq = jnp.abs(self.equality(m, s))
        ineq = jnp.maximum(self.inequality(m, s), 0.0)
        both = jnp.concatenate([eq, ineq, jnp.zeros(m.speed.shape + (1,))], axis=-1)
        return jnp.max(both, axis=-1)

    def describe(self) -> str:
        return ", ".join([self.objective.describe()] + [c.describe() for c in self.constraints])

    def options(self) -> dict:
        """The problem as JSON values (for run fingerprints and reports)."""
        return {"objective": self.objective.options(), "constraints": [c.options() for c in self.constraints],
                "tol": float(self.tol)}


def towing_drag(sides, robot: Robot, velocity, *, validate: bool = True) -> Float[Array, "..."]:
    """Drag coefficient `c = e^T R_tt e` of the rigid triangle `sides` towed along the body
    frame vector `velocity` (`e = velocity / |velocity|`; `R_tt` the 2x2 translational block
    of the rigid-body resistance, units `6 pi eta R`): the `c` of Lighthill's efficiency.
    Three non-interacting spheres: `c = 3`. `validate`: called eagerly, check the shapes
    first (`_core/_shapes.py`)."""
    from .._core._geometry import _body_positions  # the sides are checked here, or not at all
    from .._core._models import resistance_matrix
    from .._core._shapes import check_sides

    sides = check_sides(sides, robot, "towing_drag", values=validate)
    velocity = as_float64(velocity, "towing_drag: velocity")
    if velocity.ndim < 1 or velocity.shape[-1] != 2:
        raise ValueError(f"towing_drag: velocity must have shape (..., 2), got {velocity.shape}")
    if not isinstance(velocity, jax.core.Tracer):
        speed = np.hypot(*np.moveaxis(np.asarray(velocity), -1, 0))
        if not (np.isfinite(speed).all() and (speed > 0).all()):
            raise ValueError("towing_drag: velocity must be finite and non-zero (only its direction is used), "
                             f"got {np.asarray(velocity).tolist()}")
    res = resistance_matrix(_body_positions(sides), robot, validate=False)
    blocks = res.reshape(res.shape[:-2] + (3, 2, 3, 2))
    rtt = jnp.sum(blocks, axis=(-4, -2))
    e = velocity / jnp.linalg.norm(velocity, axis=-1, keepdims=True)
    return jnp.einsum("...i,...ij,...j->...", e, rtt, e)
