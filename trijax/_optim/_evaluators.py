"""Evaluators: a (batched) gait -> `Measures`, by the full model or a surrogate.

An evaluator is a small `eqx.Module` whose class is the optimiser's static structure: the
optimiser calls `evaluator(gait, robot)` inside its jitted step. The gaits of a `GaitSpace`
are valid by construction, so evaluators skip the eager validation (`validate=False`) and
the in-program check (`check=False`; the report certifies the result).

**Adding one** is a subclass with a `name` (registered in `EVALUATORS`, accepted by
`OptimizeConfig(evaluator=name)` and `--evaluator`) and a `__call__`. The built-ins:

- `FullEvaluator` (`"full"`): the exact per-period map and mean power
  (`trijax.period_summary`);
- `TheoryEvaluator` (`"theory"`): the generalised small-amplitude theory
  (`trijax.small_amplitude`), any mean triangle;
- `SeedEvaluator` (`"seed"`): the corrected seed surrogate (`trijax.paper_surrogate`) for
  velocity and rotation, equilateral mean only, with the small-amplitude mean power (the
  seed gives none).

Measures are in the seed's units: velocity in `L omega` (body axes at `tau = 0`), `Omega`
in `omega`, mean power `<P>` in `6 pi eta R L^2 omega^2`.
"""

from __future__ import annotations

import abc
import types
from typing import ClassVar

import equinox as eqx

from .._registry import register
from .._core._gait import Gait
from .._core._robot import Robot
from .._typing import Array, Float

_REGISTRY: dict[str, type] = {}
EVALUATORS = types.MappingProxyType(_REGISTRY)  # name -> class, live


class Measures(eqx.Module):
    velocity: Float[Array, "... 2"]  # mean velocity, body axes
    omega: Float[Array, "..."]
    speed: Float[Array, "..."]
    power: Float[Array, "..."]  # <P>


class Evaluator(eqx.Module):
    """`evaluator(gait, robot) -> Measures` (module docstring)."""

    name: ClassVar[str]
    needs_equilateral: ClassVar[bool] = False  # only for an equilateral (fixed) mean triangle

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        register(_REGISTRY, cls, "an evaluator")

    @abc.abstractmethod
    def __call__(self, gait: Gait, robot: Robot) -> Measures:
        """The measures of `gait` (leading axes: batch axes)."""


class FullEvaluator(Evaluator):
    """The full model: `period_summary` with `nodes` quadrature nodes (default for `H`).

    Without refinement (`period_summary`'s `refine`): refining inside the optimiser's
    program doubles its compile time and slows its steps (README, "Per-period map"). The
    command line's report evaluates the best gait eagerly, with refinement, as
    `trijax.period_summary(gait, robot)` does from a script."""

    name: ClassVar[str] = "full"
    nodes: int | None = eqx.field(static=True, default=None)

    def __check_init__(self):
        from .._core._period import check_nodes

        if self.nodes is not None:
            check_nodes(self.nodes, 1)  # the per-period map's one rule (multiple of 4, >= 8)

    def __call__(self, gait, robot):
        from .._core._period import period_summary

        # The space's gaits are valid by construction, and the report certifies the result;
        # the in-program check (a host callback) would keep the compiled step out of JAX's
        # persistent cache.
        s = period_summary(gait, robot, nodes=self.nodes, validate=False, check=False, refine=False)
        return Measures(velocity=s.mean.velocity, omega=s.mean.omega, speed=s.mean.speed, power=s.mean_power)


class TheoryEvaluator(Evaluator):
    """The generalised small-amplitude theory (`small_amplitude`)."""

    name: ClassVar[str] = "theory"

    def __call__(self, gait, robot):
        from .._theory._small_amplitude import small_amplitude

        t = small_amplitude(gait, robot, validate=False, check=False)
        return Measures(velocity=t.velocity, omega=t.omega, speed=t.speed, power=t.mean_power)


class SeedEvaluator(Evaluator):
    """The corrected seed surrogate for velocity and `Omega`, small-amplitude power."""

    name: ClassVar[str] = "seed"
    needs_equilateral: ClassVar[bool] = True

    def __call__(self, gait, robot):
        from .._theory._seed import paper_surrogate
        from .._theory._small_amplitude import small_amplitude

        p = paper_surrogate(gait, robot, validate=False, check=False)
        power = small_amplitude(gait, robot, validate=False, check=False).mean_power
        return Measures(velocity=p.velocity, omega=p.omega, speed=p.speed, power=power)


def make_evaluator(kind: str, nodes: int | None = None) -> Evaluator:
    """The evaluator named `kind` (`EVALUATORS`); `nodes` goes to evaluators with a `nodes`
    field (the full model's quadrature)."""
    if kind not in _REGISTRY:
        raise ValueError(f"unknown evaluator {kind!r}; choose one of {tuple(_REGISTRY)}")
    cls = _REGISTRY[kind]
    return cls(nodes=nodes) if "nodes" in cls.__dataclass_fields__ else cls()
