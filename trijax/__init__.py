"""trijax: a differentiable JAX simulator of Vladimirov's triangular micro-robot.

Importing trijax switches on float64 in JAX (`jax_enable_x64`); see `trijax._precision`.
"""

from ._precision import enable_float64 as _enable_float64

_enable_float64()

from ._core._gait import Gait as Gait, stack as stack_gaits
from ._core._geometry import body_positions as body_positions, lab_positions as lab_positions
from ._core._models import mobility_matrix as mobility_matrix, resistance_matrix as resistance_matrix
from ._core._library import (
    SEED_GAITS as SEED_GAITS,
    fixed_angle_gait as fixed_angle_gait,
    generic_gait as generic_gait,
    isosceles_gait as isosceles_gait,
    travelling_wave_gait as travelling_wave_gait,
)
from ._optim._objectives import (
    EVALUATORS as EVALUATORS,
    Measures as Measures,
    Problem as Problem,
    Scales as Scales,
    make_evaluator as make_evaluator,
    towing_drag as towing_drag,
)
from ._optim._optimize import (
    Interrupted as Interrupted,
    OptimizeConfig as OptimizeConfig,
    OptimizeResult as OptimizeResult,
    optimize as optimize,
)
from ._optim._space import GaitSpace as GaitSpace, max_feasible_eps as max_feasible_eps
from ._core._period import (
    default_nodes as default_nodes,
    mean_motion as mean_motion,
    net_motion as net_motion,
    net_motion_and_error as net_motion_and_error,
    PeriodSummary as PeriodSummary,
    period_summary as period_summary,
)
from ._core._robot import MODELS as MODELS, Robot as Robot
from ._core._se2 import (
    MeanMotion as MeanMotion,
    compose as compose_motions,
    inverse as inverse_motion,
    mean_motion_from_net as mean_motion_from_net,
    power as power_motion,
)
from ._core._integrate import Trajectory as Trajectory, simulate as simulate, simulate_batch as simulate_batch
from ._core._solve import (
    Solution as Solution,
    dissipation_metric as dissipation_metric,
    local_connection as local_connection,
    solve_shape as solve_shape,
)
from ._theory._theory import (
    OBJECTIVES as OBJECTIVES,
    Connection as Connection,
    OptimalStroke as OptimalStroke,
    SeedSurrogate as SeedSurrogate,
    SmallAmplitude as SmallAmplitude,
    SurrogateErrors as SurrogateErrors,
    averages as averages,
    connection as connection,
    optimal_stroke as optimal_stroke,
    paper_surrogate as paper_surrogate,
    small_amplitude as small_amplitude,
    surrogate_errors as surrogate_errors,
)
from ._core._validate import validate as validate
from ._core._sharding import batch_mesh as batch_mesh, shard_gaits as shard_gaits
from ._scale._sweep import (
    load_sweep as load_sweep,
    read_manifest as read_sweep_manifest,
    summary_fields as summary_fields,
    sweep as sweep,
)

__version__ = "0.1.0"
