"""How the spheres turn: the spin modes of a `Robot` (static structure, like the model).

- `FreeSpin` (`"free"`, the default and the seed's assumption): every sphere is free to
  spin on its rod ends, so it carries no torque, `T_nu = 0`, and turns at whatever rate the
  flow gives it.
- `BodySpin` (`"body"`): every sphere is glued to the body frame and turns with it,
  `w_nu = Omega`. The body frame of `CONVENTIONS.md` follows sphere 1 (its x-axis points
  from the centroid to sphere 1), so while the triangle deforms its rate depends on which
  sphere is called 1: relabelling the spheres changes the physics of this mode.
  `BodySpin(frame="mean")` glues the spheres instead to the triangle's mean orientation,
  the mean angle of its three rods, `w_nu = Omega + (phi_k' + phi_l' + phi_m')/3`, which no
  labelling changes (README, "Sphere spin").
- `RodSpin(rods)` (`"rod"`): sphere `nu` is fixed to one of the two rods that meet at it,
  `rods[nu]`, and turns with that rod's direction, `w_nu = Omega + dphi_{rods[nu]}/dtau`
  (`phi_s` the angle of side `s` in the body frame). Sphere 1 touches `k` and `l`, sphere 2
  `l` and `m`, sphere 3 `m` and `k`; the default is the rod leaving each sphere
  counter-clockwise, `("l", "m", "k")`.

Angular velocities in the plane are scalars (`z`-components), the same in the body and the
lab frame. In the two constrained modes the spheres exert torques on the fluid, which enter
the torque balance of the robot, `sum_nu (rho_nu x F_nu + T_nu) = 0`, and dissipate
`T_nu w_nu` (`trijax._core._solve` has the solve, `trijax._core._models` the rotational
mobility blocks). The spheres' rotational drag is `(4/3) R^2 = (64/27) delta^2` in the seed's
units, so all three modes agree at the seed's first order in `delta`.
"""

from __future__ import annotations

import inspect
from typing import ClassVar

import equinox as eqx
import numpy as np

from .._registry import instance, register

_REGISTRY: dict[str, type] = {}
_SIDE_NAMES = ("k", "l", "m")
# The two sides that meet at each sphere (k = 1-3, l = 1-2, m = 2-3).
SPHERE_SIDES = ((0, 1), (1, 2), (2, 0))
BODY_FRAMES = ("sphere1", "mean")  # the frames BodySpin glues the spheres to


class SpinMode(eqx.Module):
    """Abstract spin mode (module docstring); subclasses are registered under `name`."""

    name: ClassVar[str]
    constrained: ClassVar[bool] = True  # the sphere rates are prescribed (torques unknown)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        register(_REGISTRY, cls, "a spin mode")

    def relative_rates(self, side_rates):
        """The spheres' angular velocities relative to the body frame, a 3-tuple, from the
        body-frame angle rates `side_rates` of the sides `(k, l, m)`."""
        raise NotImplementedError

    def options(self) -> dict:
        """The mode's settings as plain values (its constructor's keyword arguments) for run
        folders and gait files; `{}` where they are the defaults, so that such records stay
        as they were. `spin_from_record` rebuilds the mode from them."""
        return {}

    def __repr__(self):
        return f"{type(self).__name__}()"


class FreeSpin(SpinMode):
    """Torque-free spheres, each spinning freely on its rod ends (the seed's model)."""

    name: ClassVar[str] = "free"
    constrained: ClassVar[bool] = False


class BodySpin(SpinMode):
    """Every sphere turns with one frame of the triangle: `frame="sphere1"` (default) the body
    frame of `CONVENTIONS.md`, `w_nu = Omega`; `frame="mean"` the mean orientation of the
    three rods, `w_nu = Omega + (phi_k' + phi_l' + phi_m')/3` (`phi_s'` the body-frame angle
    rates of the sides), the same for every labelling of the spheres (module docstring)."""

    name: ClassVar[str] = "body"
    frame: str = eqx.field(static=True)

    def __init__(self, frame="sphere1"):
        if not isinstance(frame, str) or frame not in BODY_FRAMES:
            raise ValueError(f"BodySpin: frame must be one of {BODY_FRAMES}, got {frame!r}")
        self.frame = frame

    def relative_rates(self, side_rates):
        if self.frame == "mean":
            mean = (side_rates[0] + side_rates[1] + side_rates[2]) / 3.0
            return (mean, mean, mean)
        zero = 0.0 * side_rates[0]
        return (zero, zero, zero)

    def options(self) -> dict:
        return {} if self.frame == "sphere1" else {"frame": self.frame}

    def __repr__(self):
        return "BodySpin()" if self.frame == "sphere1" else f"BodySpin(frame={self.frame!r})"


class RodSpin(SpinMode):
    """Sphere `nu` is fixed to the rod `rods[nu]` (a side name `"k"`, `"l"`, `"m"` or
    index 0, 1, 2, one of the two meeting at that sphere) and turns with it."""

    name: ClassVar[str] = "rod"
    rods: tuple = eqx.field(static=True)

    def __init__(self, rods=("l", "m", "k")):
        rods = tuple(rods) if isinstance(rods, (tuple, list)) else rods
        if not isinstance(rods, tuple) or len(rods) != 3:
            raise ValueError(f"RodSpin(rods=...) needs one rod per sphere (3 entries), got {rods!r}")
        out = []
        for nu, rod in enumerate(rods):
            s = _SIDE_NAMES.index(rod) if isinstance(rod, str) and rod in _SIDE_NAMES else rod
            if (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s not in (0, 1, 2)
                    or s not in SPHERE_SIDES[nu]):
                ok = " or ".join(repr(_SIDE_NAMES[i]) for i in SPHERE_SIDES[nu])
                raise ValueError(f"RodSpin: sphere {nu + 1} can be fixed to rod {ok}, got {rod!r}")
            out.append(int(s))
        self.rods = tuple(out)

    def relative_rates(self, side_rates):
        return tuple(side_rates[s] for s in self.rods)

    def options(self) -> dict:
        return {"rods": [_SIDE_NAMES[s] for s in self.rods]}

    def __repr__(self):
        return f"RodSpin(rods={tuple(_SIDE_NAMES[s] for s in self.rods)!r})"


SPIN_MODES = ("free", "body", "rod")


def spin_from_record(entry: dict):
    """The spin mode of a record written from `Robot.structure_options` (`{"spin": name,
    **options}`): the registered class built from its options; a name that is not
    registered is returned as it is, for `as_spin` to refuse with its message."""
    name = entry.get("spin", "free")
    cls = _REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        return name
    accepted = inspect.signature(cls).parameters  # the mode's own keywords; the record holds the robot's too
    return cls(**{k: v for k, v in entry.items() if k in accepted})


def as_spin(spin) -> SpinMode:
    """A spin mode from an instance, a subclass or a registered name (`SPIN_MODES`)."""
    return instance(_REGISTRY, spin, SpinMode, "spin mode", "trijax.SpinMode")
