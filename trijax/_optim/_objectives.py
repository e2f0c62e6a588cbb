"""What to optimise: evaluators (full model or surrogates), objectives and constraints.

An *evaluator* maps a (batched) gait to `Measures` (mean velocity, `Omega`, speed, mean
power). An *objective* is a scalar to maximise; *constraints* are residuals that must vanish
(`"eq"`) or be non-positive (`"ineq"`). The optimiser (`trijax._optimize`) handles them by
an augmented Lagrangian, so a constraint is met to a stated tolerance instead of being a
penalty weight to tune.

All quantities are normalised by the problem's scales (`Scales`): speed by
`delta eps_max^2 L`, rotation rate and power by `eps_max^2`, so that values are O(1) for
any robot size and amplitude; tolerances are stated in these normalised units.

**Efficiency.** trijax maximises the scale-free *speed per unit power*
`e = |V_bar| / <P>` (seed units: `V` in `L omega`, `P` in `6 pi eta R L^2 omega^2`; multiply
by `6 pi eta R L omega` for a dimensionless number). At small amplitude both `|V_bar|` and
`<P>` are quadratic in the amplitude, so `e` does not depend on the stroke size: it is the
ratio that `trijax.optimal_stroke` maximises in closed form. Lighthill's efficiency
`eta_L = c |V_bar|^2 / <P>` (`c` the drag coefficient of the rigid mean triangle towed
along `V_bar`) is reported alongside; it grows as `eps^2`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core._gait import Gait
from .._core._robot import Robot
from .._typing import Array, Float

EVALUATORS = ("full", "theory", "seed")
OBJECTIVES = ("speed", "speed-along", "efficiency", "rotation", "rotation-efficiency", "power")


class Measures(eqx.Module):
    velocity: Float[Array, "... 2"]  # mean velocity, body axes
    omega: Float[Array, "..."]
    speed: Float[Array, "..."]
    power: Float[Array, "..."]  # <P>


class Scales(eqx.Module):
    """Normalisation of the measures (array leaves: no recompilation across sizes)."""

    speed: jax.Array
    omega: jax.Array
    power: jax.Array

    @classmethod
    def of(cls, eps_max: float, radius: float, length: float) -> "Scales":
        delta = 0.75 * radius / length
        f = lambda x: jnp.asarray(float(x))  # noqa: E731
        return cls(speed=f(delta * eps_max**2 * length), omega=f(eps_max**2), power=f(eps_max**2))


def make_evaluator(kind: str, nodes: int | None = None):
    """`evaluate(gait, robot) -> Measures` for `kind` in `EVALUATORS`:

    - `"full"`: the exact per-period map and mean power (`period_summary`);
    - `"theory"`: the generalised small-amplitude theory (`small_amplitude`), any triangle;
    - `"seed"`: the corrected seed surrogate for velocity and rotation (equilateral mean
      only), with the small-amplitude power (the seed gives none).
    """
    if kind not in EVALUATORS:
        raise ValueError(f"unknown evaluator {kind!r}; choose one of {EVALUATORS}")

    def full(gait: Gait, robot: Robot) -> Measures:
        from .._core._period import _period_summary, default_nodes

        s = _period_summary(gait, robot, nodes or default_nodes(gait.harmonics))
        return Measures(velocity=s.mean.velocity, omega=s.mean.omega, speed=s.mean.speed, power=s.mean_power)

    def theory(gait: Gait, robot: Robot) -> Measures:
        from .._theory._theory import small_amplitude

        t = small_amplitude(gait, robot)
        return Measures(velocity=t.velocity, omega=t.omega, speed=t.speed, power=t.mean_power)

    def seed(gait: Gait, robot: Robot) -> Measures:
        from .._theory._theory import paper_surrogate, small_amplitude

        p = paper_surrogate(gait, robot)
        return Measures(velocity=p.velocity, omega=p.omega, speed=p.speed, power=small_amplitude(gait, robot).mean_power)

    return {"full": full, "theory": theory, "seed": seed}[kind]


class Problem(eqx.Module):
    """An objective to maximise and its constraints (all static configuration).

    - `objective`: `"speed"` (`|V_bar|`), `"speed-along"` (`V_bar . e` along body-axis angle
      `direction`), `"efficiency"` (`|V_bar| / <P>`), `"rotation"` (`Omega`),
      `"rotation-efficiency"` (`Omega / <P>`), `"power"` (minimise `<P>`).
    - `zero_rotation`: `Omega = 0`. `no_translation`: `V_bar = 0` (a pure rotor).
    - `target_omega`: `Omega = target_omega`. `target_radius`: turn on a circle of this
      radius (in `L`; positive: counter-clockwise), `r Omega - |V_bar| = 0`.
    - `min_speed`: `|V_bar| >= min_speed` (in `L omega`), e.g. with `objective="power"`.
    - `tol`: feasibility tolerance on every normalised residual.
    """

    objective: str = eqx.field(static=True, default="efficiency")
    direction: float = eqx.field(static=True, default=0.0)
    zero_rotation: bool = eqx.field(static=True, default=False)
    no_translation: bool = eqx.field(static=True, default=False)
    target_omega: float | None = eqx.field(static=True, default=None)
    target_radius: float | None = eqx.field(static=True, default=None)
    min_speed: float | None = eqx.field(static=True, default=None)
    tol: float = eqx.field(static=True, default=1e-6)

    def __check_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; choose one of {OBJECTIVES}")
        if self.zero_rotation and (self.target_omega is not None or self.target_radius is not None):
            raise ValueError("zero_rotation contradicts a target rotation or radius")
        if self.no_translation and (self.target_radius is not None or self.min_speed is not None
                                    or self.objective in ("speed", "speed-along", "efficiency")):
            raise ValueError("no_translation contradicts a speed objective, radius or minimum speed")
        if self.target_radius is not None and not self.target_radius != 0:
            raise ValueError("target_radius must be non-zero")
        if self.min_speed is not None and not self.min_speed > 0:
            raise ValueError("min_speed must be positive")
        if not self.tol > 0:
            raise ValueError("tol must be positive")

    @property
    def n_eq(self) -> int:
        return int(self.zero_rotation) + 2 * int(self.no_translation) + int(self.target_omega is not None) + int(
            self.target_radius is not None
        )

    @property
    def n_ineq(self) -> int:
        return int(self.min_speed is not None)

    def value(self, m: Measures, s: Scales):
        """The normalised objective to maximise."""
        o = self.objective
        if o == "speed":
            return m.speed / s.speed
        if o == "speed-along":
            e = jnp.array([jnp.cos(self.direction), jnp.sin(self.direction)])
            return m.velocity @ e / s.speed
        if o == "efficiency":
            return (m.speed / m.power) / (s.speed / s.power)
        if o == "rotation":
            return m.omega / s.omega
        if o == "rotation-efficiency":
            return (m.omega / m.power) / (s.omega / s.power)
        return -m.power / s.power

    def equality(self, m: Measures, s: Scales):
        res = []
        if self.zero_rotation:
            res.append(m.omega / s.omega)
        if self.no_translation:
            res += [m.velocity[..., 0] / s.speed, m.velocity[..., 1] / s.speed]
        if self.target_omega is not None:
            res.append((m.omega - self.target_omega) / s.omega)
        if self.target_radius is not None:
            res.append((self.target_radius * m.omega - m.speed) / s.speed)
        return jnp.stack(res, axis=-1) if res else jnp.zeros(m.speed.shape + (0,))

    def inequality(self, m: Measures, s: Scales):
        if self.min_speed is None:
            return jnp.zeros(m.speed.shape + (0,))
        return ((self.min_speed - m.speed) / s.speed)[..., None]

    def violation(self, m: Measures, s: Scales):
        """Largest normalised constraint violation (0 when feasible exactly)."""
        eq = jnp.abs(self.equality(m, s))
        ineq = jnp.maximum(self.inequality(m, s), 0.0)
        both = jnp.concatenate([eq, ineq, jnp.zeros(m.speed.shape + (1,))], axis=-1)
        return jnp.max(both, axis=-1)

    def describe(self) -> str:
        parts = [self.objective + (f" along {self.direction:g} rad" if self.objective == "speed-along" else "")]
        if self.zero_rotation:
            parts.append("zero rotation")
        if self.no_translation:
            parts.append("no translation")
        if self.target_omega is not None:
            parts.append(f"Omega = {self.target_omega:g}")
        if self.target_radius is not None:
            parts.append(f"circle radius {self.target_radius:g} L")
        if self.min_speed is not None:
            parts.append(f"speed >= {self.min_speed:g}")
        return ", ".join(parts)


def towing_drag(sides, robot: Robot, direction) -> Float[Array, "..."]:
    """Drag coefficient `c = e^T R_tt e` of the rigid triangle `sides` towed along the body
    direction `e` (`R_tt` the 2x2 translational block of the rigid-body resistance, units
    `6 pi eta R`): the `c` of Lighthill's efficiency. Three non-interacting spheres: `c = 3`."""
    from .._core._geometry import body_positions
    from .._core._models import resistance_matrix

    res = resistance_matrix(body_positions(sides), robot.radius, robot.model)
    blocks = res.reshape(res.shape[:-2] + (3, 2, 3, 2))
    rtt = jnp.sum(blocks, axis=(-4, -2))
    e = direction / jnp.linalg.norm(direction, axis=-1, keepdims=True)
    return jnp.einsum("...i,...ij,...j->...", e, rtt, e)
