"""trijax: a differentiable JAX simulator of Vladimirov's triangular micro-robot.

Importing trijax switches on float64 in JAX (`jax_enable_x64`); see `trijax._precision`.
The layers, bottom up: `_core` (gait, geometry, hydrodynamic models, constraint solve,
per-period map, trajectories, validation, sampling, units), `_io` (run folders, progress,
gait files), `_theory` (the seed's surrogate and the small-amplitude theory), `_optim`
(gait optimisation), `_scale` (sweeps), `_noise` (thermal noise), `_nav` (navigation),
`_app` (command line, reports, figures). This file only re-exports.
"""

from ._precision import enable_float64 as _enable_float64

_enable_float64()

from ._version import __version__ as __version__
from ._compile import compile_cache_dir as compile_cache_dir, enable_compile_cache as enable_compile_cache
from ._core._gait import Gait as Gait, stack as stack_gaits
from ._core._geometry import body_positions as body_positions, lab_positions as lab_positions
from ._core._models import (
    MODELS as MODELS,
    HydroModel as HydroModel,
    Oseen as Oseen,
    OseenLinear as OseenLinear,
    RPY as RPY,
    Stokes as Stokes,
    grand_mobility_matrix as grand_mobility_matrix,
    mobility_matrix as mobility_matrix,
    registered_models as registered_models,
    resistance_matrix as resistance_matrix,
)
from ._core._robot import DEFAULT_RADIUS as DEFAULT_RADIUS, Robot as Robot
from ._core._spin import (
    SPIN_MODES as SPIN_MODES,
    BodySpin as BodySpin,
    FreeSpin as FreeSpin,
    RodSpin as RodSpin,
    SpinMode as SpinMode,
)
from ._core._library import (
    SEED_GAITS as SEED_GAITS,
    collinear_gait as collinear_gait,
    najafi_golestanian_gait as najafi_golestanian_gait,
    fixed_angle_gait as fixed_angle_gait,
    generic_gait as generic_gait,
    isosceles_gait as isosceles_gait,
    travelling_wave_gait as travelling_wave_gait,
)
from ._core._se2 import (
    MeanMotion as MeanMotion,
    compose_motions as compose_motions,
    inverse_motion as inverse_motion,
    mean_motion_from_net_checked as mean_motion_from_net,
    power_motion as power_motion,
)
from ._core._solve import (
    Solution as Solution,
    dissipation_metric as dissipation_metric,
    local_connection as local_connection,
    solve_shape as solve_shape,
)
from ._core._validate import is_valid as is_valid, validate as validate
from ._core._sampling import random_gaits as random_gaits
from ._core._units import WATER_20C as WATER_20C, Units as Units
from ._io._gaitfile import SavedGait as SavedGait, load_gait as load_gait, save_gait as save_gait
from ._core._period import (
    PeriodSummary as PeriodSummary,
    default_nodes as default_nodes,
    mean_motion as mean_motion,
    net_motion as net_motion,
    net_motion_and_error as net_motion_and_error,
    period_summary as period_summary,
)
from ._core._summed import value_and_grad_of_sum as value_and_grad_of_sum
from ._core._sharding import batch_mesh as batch_mesh, shard_gaits as shard_gaits
from ._theory._small_amplitude import (
    Connection as Connection,
    SmallAmplitude as SmallAmplitude,
    averages as averages,
    connection as connection,
    small_amplitude as small_amplitude,
)
from ._theory._seed import SeedSurrogate as SeedSurrogate, paper_surrogate as paper_surrogate
from ._theory._strokes import (
    STROKE_OBJECTIVES as STROKE_OBJECTIVES,
    OptimalStroke as OptimalStroke,
    optimal_stroke as optimal_stroke,
)
from ._theory._errors import SurrogateErrors as SurrogateErrors, surrogate_errors as surrogate_errors
from ._optim._evaluators import (
    EVALUATORS as EVALUATORS,
    Evaluator as Evaluator,
    Measures as Measures,
    make_evaluator as make_evaluator,
)
from ._optim._objectives import (
    CONSTRAINTS as CONSTRAINTS,
    OBJECTIVES as OBJECTIVES,
    Constraint as Constraint,
    Objective as Objective,
    Problem as Problem,
    Scales as Scales,
    towing_drag as towing_drag,
)
from ._optim._space import GaitSpace as GaitSpace, max_feasible_eps as max_feasible_eps
from ._optim._solvers import OPTIMIZERS as OPTIMIZERS, Solver as Solver
from ._optim._task import Task as Task
from ._optim._optimize import (
    Interrupted as Interrupted,
    OptimizeConfig as OptimizeConfig,
    OptimizeResult as OptimizeResult,
    optimize as optimize,
)
from ._scale._sweep import (
    load_sweep as load_sweep,
    read_manifest as read_sweep_manifest,
    summary_fields as summary_fields,
    sweep as sweep,
)
from ._noise._mobility import (
    centre_of_mobility as centre_of_mobility,
    rigid_mobility as rigid_mobility,
    thermal_energy as thermal_energy,
)
from ._noise._map import (
    PeriodNoise as PeriodNoise,
    Walk as Walk,
    abp_diffusivity as abp_diffusivity,
    abp_msd as abp_msd,
    period_noise as period_noise,
    random_walk as random_walk,
)
from ._noise._observables import (
    ThermalSI as ThermalSI,
    effective_diffusivity as effective_diffusivity,
    in_si as in_si,
    msd as msd,
    orientation_correlation as orientation_correlation,
    peclet as peclet,
    time_averaged_msd as time_averaged_msd,
)
from ._nav._family import (
    Chain as Chain,
    Family as Family,
    Transition as Transition,
    chain as chain,
    continuity_gap as continuity_gap,
    transition as transition,
)
from ._nav._stroke import StrokeModel as StrokeModel, match_motion as match_motion, straight_stroke as straight_stroke
from ._nav._library import (
    PRIMITIVES as PRIMITIVES,
    Library as Library,
    Sequence as Sequence,
    baseline as baseline,
    build_library as build_library,
)
from ._nav._plan import Plan as Plan, arc_start as arc_start, plan as plan, plan_fewest as plan_fewest
from ._nav._feedback import Run as Run, feedback as feedback, open_loop as open_loop
from ._app._plot import draw_robot as draw_robot, plot_navigation as plot_navigation

# The integrators import diffrax (with optimistix, about a quarter of `import trijax`), which
# a job that never integrates (the optimiser, the per-period map, sweeps) does not need:
# their names are imported on first use (PEP 562).
_LAZY = {
    "Trajectory": "._core._integrate",
    "simulate": "._core._integrate",
    "simulate_batch": "._core._integrate",
    "BrownianTrajectory": "._noise._brownian",
    "brownian_trajectories": "._noise._brownian",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


# `from trijax import *` names the lazy ones too (and imports them then).
__all__ = sorted([name for name in globals() if not name.startswith("_")] + list(_LAZY))
