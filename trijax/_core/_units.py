"""Physical units: convert trijax's dimensionless results to SI.

trijax works in the seed's dimensionless variables (`CONVENTIONS.md`): lengths in `L`
(`3L = kbar + lbar + mbar`), time in `1/omega` (one stroke period is `2 pi`), forces in
`6 pi eta R L omega`, torques in `6 pi eta R L^2 omega`, power in `6 pi eta R L^2 omega^2`.
Here `omega` is the seed's angular frequency of the stroke (`tau = omega t`), so the stroke
frequency is `f = omega / (2 pi)` and a period lasts `1/f`. A `Units` fixes `L`, `R`,
`omega`, the viscosity `eta` and the temperature `T`, so that

    speed [m/s] = v * L omega,          rate [rad/s] = Omega * omega,
    force [N]   = F * 6 pi eta R L omega,  power [W] = P * 6 pi eta R L^2 omega^2,

and the thermal energy in the robot's units is `kT / (6 pi eta R L^2 omega)`.

Example, the seed's discussion (vi): `omega = 30 1/s`, `eps = delta = 0.2` and
`V ~ omega L eps^2 delta` give about a tenth of a body size per second
(`Units.seed_estimate`).
"""

from __future__ import annotations

import math

import equinox as eqx

from .. import _checks as checks
from ._gait import Gait
from ._robot import Robot

WATER_20C = 1.0016e-3  # Pa s, dynamic viscosity of water at 20 C
ROOM_TEMPERATURE = 293.15  # K
BOLTZMANN = 1.380649e-23  # J/K (exact, SI 2019)


class Units(eqx.Module):
    """SI values of the scales (module docstring). Build with `Units.of(robot, ...)`."""

    length: float  # L [m]
    radius: float  # R [m]
    omega: float  # angular stroke frequency [1/s]
    viscosity: float = WATER_20C  # eta [Pa s]
    temperature: float = ROOM_TEMPERATURE  # T [K]

    def __check_init__(self):
        for name in ("length", "radius", "omega", "viscosity", "temperature"):
            checks.number(f"Units.{name}", getattr(self, name), "> 0")

    @classmethod
    def of(cls, robot, *, length=None, radius=None, omega=None, frequency=None, gait=None,
           viscosity: float = WATER_20C, temperature: float = ROOM_TEMPERATURE) -> "Units":
        """The units of `robot` (its radius `R/L` in units of `L`; with `gait`, of that gait's
        `L`) for a robot of side `length` [m] or sphere `radius` [m] (exactly one), stroke
        angular frequency `omega` [1/s] or frequency `frequency` [Hz] (exactly one)."""
        if not isinstance(robot, Robot) or not (gait is None or isinstance(gait, Gait)):
            raise ValueError(f"Units.of(robot, gait=...) needs a trijax.Robot and a trijax.Gait (or no gait), got "
                             f"{type(robot).__name__} and {type(gait).__name__}")
        ratio = float(robot.radius) / (1.0 if gait is None else float(gait.length_scale))
        if (length is None) == (radius is None):
            raise ValueError("give exactly one of length= (L in m) and radius= (R in m)")
        if (omega is None) == (frequency is None):
            raise ValueError("give exactly one of omega= (1/s) and frequency= (Hz)")
        if length is not None:
            length = checks.number("length", length)
        else:
            length = checks.number("radius", radius) / ratio
        if omega is not None:
            omega = checks.number("omega", omega)
        else:
            omega = 2.0 * math.pi * checks.number("frequency", frequency)
        return cls(length=length, radius=ratio * length, omega=omega, viscosity=checks.number("viscosity", viscosity),
                   temperature=checks.number("temperature", temperature))

    # -- scales ---------------------------------------------------------------------
    @property
    def frequency(self) -> float:
        """Stroke frequency `omega / 2 pi` [Hz]."""
        return self.omega / (2.0 * math.pi)

    @property
    def period(self) -> float:
        """Duration of one stroke [s]."""
        return 2.0 * math.pi / self.omega

    @property
    def force_scale(self) -> float:
        """`6 pi eta R L omega` [N]."""
        return 6.0 * math.pi * self.viscosity * self.radius * self.length * self.omega

    # -- conversions (arrays welcome; NaN entries stay NaN, as in any arithmetic) -----------
    def length_m(self, x):
        return checks.real("Units.length_m", x) * self.length

    def time_s(self, t):
        return checks.real("Units.time_s", t) / self.omega

    def speed_m_per_s(self, v):
        return checks.real("Units.speed_m_per_s", v) * self.length * self.omega

    def speed_body_lengths_per_s(self, v):
        """Speed in body sizes `L` per second."""
        return checks.real("Units.speed_body_lengths_per_s", v) * self.omega

    def rate_rad_per_s(self, w):
        return checks.real("Units.rate_rad_per_s", w) * self.omega

    def force_n(self, f):
        return checks.real("Units.force_n", f) * self.force_scale

    def torque_n_m(self, q):
        return checks.real("Units.torque_n_m", q) * self.force_scale * self.length

    def power_w(self, p):
        return checks.real("Units.power_w", p) * self.force_scale * self.length * self.omega

    @property
    def kT(self) -> float:
        """Thermal energy `k_B T` [J]."""
        return BOLTZMANN * self.temperature

    @property
    def kT_dimensionless(self) -> float:
        """`k_B T` in the robot's energy unit `6 pi eta R L^2 omega`."""
        return self.kT / (self.force_scale * self.length)

    def describe(self) -> str:
        return (f"L = {self.length:.4g} m, R = {self.radius:.4g} m, omega = {self.omega:.4g} 1/s "
                f"({self.frequency:.4g} Hz), eta = {self.viscosity:.4g} Pa s, T = {self.temperature:.4g} K")

    @staticmethod
    def seed_estimate(eps: float = 0.2, delta: float = 0.2, omega: float = 30.0) -> float:
        """The seed's order-of-magnitude speed `omega eps^2 delta` in body sizes per second
        (its discussion (vi): `0.24` at its values, "about 10%" with the prefactors)."""
        eps = checks.number("eps", eps, "(0, 1)")
        delta = checks.number("delta", delta, "(0, 0.375)")
        return checks.number("omega", omega) * eps * eps * delta
