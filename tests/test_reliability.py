"""The reliability catalogue (issue 11): every bad input a clear error, every output of an
invalid gait guarded, no written work lost.

Groups (each case asserts the exact error type and the words of its message):

- `GUARDED`: one invalid gait in a batch, under `jit`/`vmap`/`grad`, through outputs that
  do not include `net` (the check cannot be dropped with an unused output; the other
  fields, and `simulate` under `jit`, in `tests/core/test_*_checks.py`): the caller
  catches `jax.errors.JaxRuntimeError`, and the message names the row, the side and the
  time. The same batch with `check=False`: NaN in every output of the invalid rows
  (overlapping spheres and a broken triangle inequality), the valid rows untouched.
- `BAD_INPUTS`: bad API inputs, called eagerly: a `ValueError` (or the named type) whose
  message names the argument or the problem, raised before anything is computed.
- Faults on files: damaged and truncated checkpoints, logs and sweep chunks; other
  software versions; concurrent writers; a sweep that fails on a bad argument; file
  modes; SIGKILL mid-run and mid-checkpoint, resumed bit for bit.
"""

import hashlib
import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._io import _runfolder
from trijax._io._runfolder import RunFolder, RunFolderBusy, VersionMismatchWarning
from trijax._optim._evaluators import make_evaluator
from trijax._optim._solvers import Adam, LBFGS

from helpers import padded

ROBOT = tj.Robot(0.1)
GOOD = padded(tj.generic_gait(0.1))
H = GOOD.harmonics


def one(*rows):
    """A three-harmonic gait about the unit triangle with first-harmonic cos coefficients `rows`."""
    c = np.zeros((3, H))
    c[:, 0] = rows
    return tj.Gait((1.0, 1.0, 1.0), c)


OVERLAP = one(0.85, 0.0, 0.0)  # k reaches 0.15 < 2R = 0.2 at tau = pi
NOT_A_TRIANGLE = one(0.0, 0.6, -0.6)  # k + m - l = 1 - 1.2 cos(tau) < 0 near tau = 0; no overlap
NON_FINITE = tj.Gait((1.0, 1.0, 1.0), np.where(np.arange(3 * H).reshape(3, H) == 1, np.nan, 0.0))
BATCH = tj.stack_gaits([GOOD, GOOD * 0.5, OVERLAP, NOT_A_TRIANGLE])
ROW2 = r"gait\[2\]: spheres overlap: side k \(spheres 1-3\) reaches 0\.15 < 2R = 0\.2 at tau = 3\.1416"


# -- 1. every output guarded -------------------------------------------------------------
def summary(g):
    return tj.period_summary(g, ROBOT)


GUARDED = {
    "period_summary.speed_per_power under jit": lambda b: jax.jit(lambda g: summary(g).speed_per_power)(b),
    "net_motion under vmap": lambda b: jax.vmap(lambda g: tj.net_motion(g, ROBOT))(b),
    "mean_power under grad": lambda b: jax.grad(lambda c: jnp.sum(summary(tj.Gait(b.mean, c, b.sin)).mean_power))(
        b.cos),
    "paper_surrogate.speed under jit": lambda b: jax.jit(lambda g: tj.paper_surrogate(g, ROBOT).speed)(b),
    "paper_surrogate.omega under vmap": lambda b: jax.vmap(lambda g: tj.paper_surrogate(g, ROBOT).omega)(b),
    "small_amplitude.mean_power under jit": lambda b: jax.jit(lambda g: tj.small_amplitude(g, ROBOT).mean_power)(b),
    "period_noise.covariance under jit": lambda b: jax.jit(lambda g: tj.period_noise(g, ROBOT, 1.0).covariance)(b),
    "brownian_trajectories under jit": lambda b: jax.jit(lambda g: tj.brownian_trajectories(
        g, ROBOT, 1e-3, jax.random.PRNGKey(0), steps_per_period=4).poses)(b),
}


@pytest.mark.parametrize("case", list(GUARDED))
def test_invalid_row_raises_the_catchable_type_naming_row_side_time(case):
    with pytest.raises(jax.errors.JaxRuntimeError, match=ROW2):
        jax.block_until_ready(GUARDED[case](BATCH))


def test_eager_calls_without_validation_still_name_row_side_time():
    for call in (lambda: tj.period_summary(BATCH, ROBOT, validate=False),
                 lambda: tj.small_amplitude(BATCH, ROBOT, validate=False),
                 lambda: tj.paper_surrogate(BATCH, ROBOT, validate=False),
                 lambda: tj.period_noise(BATCH, ROBOT, 1.0, validate=False),
                 lambda: tj.brownian_trajectories(BATCH, ROBOT, 1e-3, jax.random.PRNGKey(0), steps_per_period=4,
                                                  validate=False),
                 lambda: tj.simulate_batch(BATCH, ROBOT, validate=False)):
        with pytest.raises(ValueError, match=r"^gait\[2\]: spheres overlap: side k .* near tau = 3\.1416"):
            call()


def test_unchecked_gives_nan_in_every_output_of_the_invalid_rows_only():
    ps = tj.paper_surrogate(BATCH, ROBOT, validate=False, check=False)
    sa = tj.small_amplitude(BATCH, ROBOT, validate=False, check=False)
    pn = tj.period_noise(BATCH, ROBOT, 1.0, validate=False, check=False)
    outputs = [getattr(ps, f) for f in ps.__dataclass_fields__] + [getattr(sa, f) for f in sa.__dataclass_fields__]
    # ... and the quantities derived from them (their own argument checks do not refuse the NaN rows)
    outputs += [pn.net, pn.covariance, pn.cholesky, pn.mobility, *pn.abp(), pn.abp_diffusivity()]
    for x in outputs:
        x = np.asarray(x)
        assert np.isnan(x[2:]).all(), x
        assert not np.isnan(x[:2]).any()
    # The valid rows are what the checked call gives for them alone.
    alone = tj.small_amplitude(tj.stack_gaits([GOOD, GOOD * 0.5, GOOD, GOOD]), ROBOT)
    np.testing.assert_array_equal(np.asarray(sa.twist[:2]), np.asarray(alone.twist[:2]))


def test_sweep_names_the_invalid_gait_by_its_index_and_writes_no_chunk_of_it(tmp_path):
    fn = tj.summary_fields("mean_power")  # a field without `net`
    with pytest.raises(ValueError, match=r"^gait 2 of the sweep: spheres overlap: side k"):
        tj.sweep(fn, BATCH, ROBOT, tmp_path / "s", chunk=2, progress=False)
    assert sorted(os.listdir(tmp_path / "s")) == ["chunk_000000.npz", "manifest.json"]  # the valid chunk kept
    masked = tj.sweep(fn, BATCH, ROBOT, tmp_path / "m", chunk=2, progress=False, check=False)
    power = masked["mean_power"]
    assert np.isnan(power[2:]).all() and np.isfinite(power[:2]).all()
    np.testing.assert_array_equal(power[:2], np.load(tmp_path / "s" / "chunk_000000.npz")["mean_power"])
    # The certified validation (`validate=True`, run while the chunk's kernel runs) names the
    # gait the same way, and the chunk before, computed by then, is kept too.
    with pytest.raises(ValueError, match=r"^gait 2 of the sweep: spheres overlap: side k"):
        tj.sweep(fn, BATCH, ROBOT, tmp_path / "v", chunk=2, progress=False, validate=True)
    assert sorted(os.listdir(tmp_path / "v")) == ["chunk_000000.npz", "manifest.json"]
    np.testing.assert_array_equal(np.load(tmp_path / "v" / "chunk_000000.npz")["mean_power"], power[:2])


# -- 2. bad inputs at every door --------------------------------------------------------
def adam(**change):
    values = dict(learning_rate=0.05, gtol=1e-6, ftol=1e-12, patience=25, al_every=20, mu0=10.0, mu_growth=3.0,
                  mu_max=1e9)
    return Adam(**{k: jnp.asarray(v) for k, v in dict(values, **change).items()})


def sweep_into(path, **options):
    gaits = options.pop("gaits") if "gaits" in options else tj.stack_gaits([GOOD, GOOD])
    return tj.sweep(tj.summary_fields("net"), gaits, ROBOT, path, progress=False, **dict(dict(chunk=2), **options))


S = "SWEEP"  # marks the sweep cases: they also assert that the folder is left empty

BAD_INPUTS = [
    # gaits and robots
    ("gait mean of two sides", lambda: tj.Gait((1.0, 1.0), np.zeros((3, 1))), r"gait\.mean must have shape"),
    ("gait cos of two rows", lambda: tj.Gait((1.0, 1.0, 1.0), np.zeros((2, 1))), r"gait\.cos must have shape"),
    ("gait cos as text", lambda: tj.Gait((1.0, 1.0, 1.0), "zeros"), r"gait\.cos must be"),
    ("gait cos complex", lambda: tj.Gait((1.0, 1.0, 1.0), np.zeros((3, 1), complex)), r"gait\.cos must be real"),
    ("gait cos and sin harmonics differ", lambda: tj.Gait((1.0, 1.0, 1.0), np.zeros((3, 1)), np.zeros((3, 2))),
     "differ in harmonics"),
    ("robot radius negative", lambda: tj.Robot(-0.1), "robot.radius must be positive and finite"),
    ("robot radius nan", lambda: tj.Robot(float("nan")), "robot.radius must be positive and finite"),
    ("robot radius inf", lambda: tj.Robot(float("inf")), "robot.radius must be positive and finite"),
    ("robot unknown model", lambda: tj.Robot(0.1, "navier"), "navier"),
    # True read as 1 before (delta = 1: spheres larger than the triangle; tau = 1)
    ("Robot.from_delta of True", lambda: tj.Robot.from_delta(True), "^delta must be real, got dtype bool"),
    ("BodySpin of an unknown frame", lambda: tj.BodySpin(frame="sphere2"), "^BodySpin: frame must be one of"),
    # numpy's "truth value of an array ... is ambiguous" before
    ("BodySpin of an array frame", lambda: tj.BodySpin(np.array(["mean", "mean"])), "^BodySpin: frame must be one of"),
    ("RodSpin of an array rod", lambda: tj.RodSpin((np.array(["k", "l"]), "m", "k")),
     "^RodSpin: sphere 1 can be fixed to rod 'k' or 'l', got array"),
    # Python's TypeError before; True was read as 1
    ("Units.length_m of a text", lambda: tj.Units.of(ROBOT, length=1e-5, omega=30.0).length_m("2"),
     "^Units.length_m needs a real number or array, got '2'"),
    ("Units.power_w of True", lambda: tj.Units.of(ROBOT, length=1e-5, omega=30.0).power_w(True),
     "^Units.power_w needs a real number or array, got True"),
    ("sides at time True", lambda: GOOD.sides(True), "^tau must be real, got dtype bool"),
    ("rates at time True", lambda: GOOD.rates(True), "^tau must be real, got dtype bool"),
    # a rescaled gait: a silent NaN or a flipped stroke before 2026-12-24
    ("with_amplitude negative", lambda: GOOD.with_amplitude(-0.1), r"eps must be finite and >= 0, got -0\.1"),
    ("with_amplitude nan", lambda: GOOD.with_amplitude(float("nan")), "eps must be finite and >= 0"),
    ("with_amplitude of a rigid gait", lambda: tj.Gait(np.ones((2, 3)), np.stack([GOOD.cos, 0 * GOOD.cos]),
                                                       np.stack([GOOD.sin, 0 * GOOD.sin])).with_amplitude(0.1),
     r"^with_amplitude: gait\[1\] does not oscillate"),
    ("gait times nan", lambda: GOOD * float("nan"), "gait scale factor must be finite"),
    ("gait over zero", lambda: GOOD / 0, "gait divisor must be non-zero, got 0.0"),  # "an infinite factor" before
    ("peclet zero diffusivity", lambda: tj.peclet(1.0, 0.0), r"^peclet: diffusivity must be finite and positive"),
    ("peclet negative speed", lambda: tj.peclet(-1.0, 1.0), r"^peclet: speed must be finite and >= 0"),
    ("random_gaits key of floats", lambda: tj.random_gaits(np.zeros(2), 4, robot=ROBOT),
     "key must be an integer seed or a jax.random key, got ndarray of dtype float64"),
    # named gaits and observables: NaN, negative or ballistic numbers, wrong shapes and types
    ("isosceles gait nan", lambda: tj.isosceles_gait(float("nan")), "^isosceles_gait: eps must be a non-negative number, got nan"),
    ("travelling wave negative", lambda: tj.travelling_wave_gait(-0.1), "^travelling_wave_gait: eps must be a non-negative number, got -0.1"),
    ("fixed-angle length 0", lambda: tj.fixed_angle_gait(0.1, length=0.0),
     "^fixed_angle_gait: length must be a positive number, got 0.0"),
    ("Najafi-Golestanian phase inf", lambda: tj.najafi_golestanian_gait(0.1, phase=float("inf")),
     "^najafi_golestanian_gait: phase must be a finite number, got inf"),
    ("isosceles gait eps None", lambda: tj.isosceles_gait(None), "^isosceles_gait: eps must be a non-negative number, got None"),
    ("generic gait length None", lambda: tj.generic_gait(0.1, None), "^generic_gait: length must be a positive number"),
    ("fixed-angle harmonics text", lambda: tj.fixed_angle_gait(0.1, exact=True, harmonics="a"),
     "^fixed_angle_gait: harmonics must be a positive integer"),
    ("fixed-angle harmonics past the transform", lambda: tj.fixed_angle_gait(0.1, exact=True, harmonics=1000),
     "^fixed_angle_gait: harmonics must be at most 511"),
    # flags: a None or a text was read by its truthiness (check=None switched the guard off)
    ("net_motion check None", lambda: tj.net_motion(GOOD, ROBOT, check=None), "^check must be True or False, got None"),
    ("net_motion validate text", lambda: tj.net_motion(GOOD, ROBOT, validate="no"),
     "^validate must be True or False, got 'no'"),
    ("period_summary refine 1", lambda: tj.period_summary(GOOD, ROBOT, refine=1),
     "^refine must be True or False or None, got 1"),
    ("simulate compose text", lambda: tj.simulate(GOOD, ROBOT, compose="yes"), "^compose must be True or False"),
    ("simulate check None", lambda: tj.simulate(GOOD, ROBOT, check=None), "^check must be True or False"),
    ("paper_surrogate as_printed None", lambda: tj.paper_surrogate(GOOD, ROBOT, as_printed=None),
     "^as_printed must be True or False"),
    ("small_amplitude validate 0", lambda: tj.small_amplitude(GOOD, ROBOT, validate=0), "^validate must be True or False"),
    ("period_noise check text", lambda: tj.period_noise(GOOD, ROBOT, 1e-3, check="a"), "^check must be True or False"),
    ("solve_shape validate None", lambda: tj.solve_shape(np.ones(3), np.zeros(3), ROBOT, validate=None),
     "^validate must be True or False"),
    # TypeErrors and AttributeErrors before
    ("surrogate_errors shape by name", lambda: tj.surrogate_errors("isosceles", [0.1], [0.1]),
     "^surrogate_errors: shape must be one trijax.Gait, got str"),
    ("surrogate_errors eps nan", lambda: tj.surrogate_errors(GOOD, [float("nan")], [0.1]),
     "^surrogate_errors: eps must be finite and positive"),
    ("default_nodes None", lambda: tj.default_nodes(None), "^harmonics must be a positive integer, got None"),
    ("amplitude samples text", lambda: GOOD.amplitude("a"), "^samples must be a positive integer"),
    ("with_harmonics None", lambda: GOOD.with_harmonics(None), "^harmonics must be a positive integer"),
    ("sides at a NaN time", lambda: GOOD.sides(np.array([0.0, np.nan])), r"^tau must be finite, got \[0\.0, nan\]"),
    ("thermal_energy viscosity None", lambda: tj.thermal_energy(ROBOT, length=1e-5, omega=1.0, viscosity=None),
     "^viscosity must be a positive number, got None"),
    ("effective_diffusivity lag None", lambda: tj.effective_diffusivity(np.zeros((4, 10, 3)), np.arange(10.0), None),
     "^lag must be a positive integer, got None"),
    ("time_averaged_msd lags a number", lambda: tj.time_averaged_msd(np.zeros((4, 10, 3)), 3),
     "^time_averaged_msd: lags must be a sequence of integers"),
    # the optimiser's options: TypeErrors and AttributeErrors, or a flag read by its truthiness
    ("optimize stop_after text", lambda: _optimize_with(stop_after="a"), "^stop_after must be a positive integer or None"),
    ("optimize callback not callable", lambda: _optimize_with(callback=3), "^callback must be a callable or None, got int"),
    ("optimize checkpoint_dir number", lambda: _optimize_with(checkpoint_dir=3), "^checkpoint_dir must be a folder's path"),
    ("optimize units text", lambda: _optimize_with(units="10um"), "^units must be a trijax.Units or None, got str"),
    ("optimize resume text", lambda: _optimize_with(resume="a"), "^resume must be True or False"),
    ("optimize progress None", lambda: _optimize_with(progress=None), "^progress must be True or False"),
    ("save_gait provenance not a dict", lambda: tj.save_gait("/tmp/trijax-never-written.json", GOOD, provenance=3),
     "^provenance must be a dict"),
    ("shard_gaits of a text", lambda: tj.shard_gaits("a"), "^shard_gaits needs a trijax.Gait, got str"),
    # navigation and noise: TypeErrors, AttributeErrors and NaN paths before
    ("StrokeModel 0 iterations", lambda: tj.StrokeModel(tj.Family(ROBOT), iterations=0),
     "^iterations must be a positive integer, got 0"),
    ("chain of one member without its period axis", lambda: tj.chain(tj.Family(ROBOT), np.zeros((3, 1)), np.zeros((3, 1))),
     r"^chain: cos and sin must both be \(N, 3, H\)"),
    ("brownian point nan", lambda: tj.brownian_trajectories(GOOD, ROBOT, 1e-3, 0, point=(np.nan, 0.0)),
     "^brownian_trajectories: point must be finite"),
    ("brownian initial pose nan", lambda: tj.brownian_trajectories(GOOD, ROBOT, 1e-3, 0, initial_pose=(0.0, np.nan, 0.0)),
     "^brownian_trajectories: initial_pose must be finite"),
    ("brownian adjoint text", lambda: tj.brownian_trajectories(GOOD, ROBOT, 1e-3, 0, adjoint="a"),
     "^adjoint must be a diffrax adjoint"),
    ("in_si speed text", lambda: tj.in_si(tj.Units.of(ROBOT, radius=1e-5, frequency=30.0), "a", 1.0, 1.0, 1.0),
     "^in_si: speed must be a non-negative number, got 'a'"),
    # methods: TypeErrors, AttributeErrors and a KeyError before
    ("relabelled by a text", lambda: GOOD.relabelled("a"), "^shift must be an integer, got 'a'"),
    ("relabelled by 1.5", lambda: GOOD.relabelled(1.5), "^shift must be an integer, got 1.5"),
    ("shifted by NaN", lambda: GOOD.shifted(float("nan")), "^phase must be finite, got nan"),
    ("Robot.delta of a number", lambda: ROBOT.delta(1.0), r"^Robot.delta\(gait\) needs a trijax.Gait, got float"),
    ("seed_estimate eps None", lambda: tj.Units.seed_estimate(eps=None), r"^eps must be a number in \(0, 1\), got None"),
    ("GaitSpace.init key text", lambda: tj.GaitSpace(ROBOT).init("a", starts=2), "^key must be an integer seed"),
    ("GaitSpace.init starts 1.5", lambda: tj.GaitSpace(ROBOT).init(0, starts=1.5), "^starts must be a positive integer"),
    ("GaitSpace.init scale nan", lambda: tj.GaitSpace(ROBOT).init(0, starts=2, scale=float("nan")),
     "^scale must be finite and >= 0, got nan"),
    ("GaitSpace.gait of a dict without coef", lambda: tj.GaitSpace(ROBOT).gait({}), "^GaitSpace.gait needs the parameters"),
    ("Family.gait of two sides", lambda: tj.Family(ROBOT).gait(np.zeros((2, 1)), np.zeros((2, 1))),
     r"^Family.gait: cos and sin must both be \(\.\.\., 3, H\)"),
    ("Family.member of a text", lambda: tj.Family(ROBOT).member("a"), "^Family.member needs a trijax.Gait, got str"),
    ("Family.bounded of a wrong shape", lambda: tj.Family(ROBOT).bounded(np.zeros((3, 1))), "^Family.bounded: raw must be"),
    ("StrokeModel.predict of two sides", lambda: tj.StrokeModel(tj.Family(ROBOT)).predict(np.zeros((2, 1)), np.zeros((2, 1))),
     r"^Family.gait: cos and sin must both be"),
    ("read_sweep_manifest of a number", lambda: tj.read_sweep_manifest(3), "^a run folder is a path, got int"),
    ("load_sweep of None", lambda: tj.load_sweep(None), "^a run folder is a path, got NoneType"),
    # a negative margin would certify broken triangles as valid
    ("validate negative margin", lambda: tj.validate(GOOD, ROBOT, triangle_margin=-1.0),
     "^triangle_margin must be a non-negative number, got -1.0"),
    ("validate margin None", lambda: tj.validate(GOOD, ROBOT, triangle_margin=None), "^triangle_margin must be"),
    ("is_valid margin nan", lambda: tj.is_valid(GOOD, ROBOT, triangle_margin=float("nan")),
     "^triangle_margin must be finite and >= 0, got nan"),
    ("is_valid nodes 4.5", lambda: tj.is_valid(GOOD, ROBOT, nodes=4.5), "^nodes must be an integer >= 8"),
    ("abp diffusivity ballistic", lambda: tj.abp_diffusivity(1.0, 0.0, 1.0, 0.0),
     "^abp_diffusivity: d_r and omega are both 0"),
    ("abp diffusivity negative d", lambda: tj.abp_diffusivity(-1.0, 1.0, 1.0, 0.0),
     "^abp_diffusivity: d must be finite and >= 0"),
    ("abp msd negative time", lambda: tj.abp_msd(-1.0, 1.0, 1.0, 1.0), "^abp_msd: t must be finite and >= 0"),
    ("msd of poses (T, 2)", lambda: tj.msd(np.zeros((10, 2))),
     r"^msd: poses must have shape \(\.\.\., robots, times, 3\)"),
    ("msd of one robot", lambda: tj.msd(np.zeros((1, 10, 3))), "^msd: the standard error needs at least 2 robots"),
    ("orientation correlation (T, 2)", lambda: tj.orientation_correlation(np.zeros((10, 2))),
     "^orientation_correlation: poses must have shape"),
    ("effective diffusivity equal times", lambda: tj.effective_diffusivity(np.zeros((4, 10, 3)), np.zeros(10), 2),
     "^effective_diffusivity: times must be increasing"),
    ("centre of mobility (2, 2)", lambda: tj.centre_of_mobility(np.eye(2)), r"^centre_of_mobility: m must have shape"),
    ("centre of mobility zero", lambda: tj.centre_of_mobility(np.zeros((3, 3))), "positive rotational entry"),
    ("max feasible eps negative gap", lambda: tj.max_feasible_eps((1, 1, 1), ROBOT, gap=-1.0),
     "^max_feasible_eps: gap must be a non-negative number"),
    ("max feasible eps nan mean", lambda: tj.max_feasible_eps((1, 1, float("nan")), ROBOT),
     "^max_feasible_eps: mean must be three positive finite sides"),
    ("stack no gaits", lambda: tj.stack_gaits([]), "^stack_gaits needs a non-empty sequence"),
    ("stack gaits of two harmonics counts", lambda: tj.stack_gaits([GOOD, GOOD.with_harmonics(GOOD.harmonics + 1)]),
     "^stack_gaits needs gaits of one shape"),
    ("continuity gap of text", lambda: tj.continuity_gap("g", GOOD), r"^continuity_gap\(first, second\) needs two"),
    ("connection at overlapping spheres", lambda: tj.connection(np.array([0.15, 1.0, 1.0]), ROBOT),
     r"^connection: mean: spheres overlap: side k"),
    ("connection at a NaN mean", lambda: tj.connection(np.array([1.0, 1.0, np.nan]), ROBOT),
     r"^connection: mean: non-finite side length"),
    ("connection at a mean (2,)", lambda: tj.connection(np.ones(2), ROBOT), r"^connection: mean must have shape"),
    ("averages of text", lambda: tj.averages("g"), "^averages needs a trijax.Gait"),
    ("summary field misspelt", lambda: tj.summary_fields("net", "mean.radus"),
     r"^summary_fields: 'mean\.radus' is not a field of PeriodSummary"),
    ("in_si without units", lambda: tj.in_si("u", 1.0, 1.0, 1.0, 1.0), "^in_si needs a trijax.Units"),
    ("validate not a gait", lambda: tj.validate("gait", ROBOT), r"^validate\(gait, robot\) needs a trijax\.Gait"),
    ("units of a gait that is not one", lambda: tj.Units.of(ROBOT, length=1e-5, frequency=30.0, gait="g"),
     r"^Units\.of\(robot, gait=\.\.\.\) needs a trijax\.Robot"),
    # the per-period map
    ("net_motion non-finite gait", lambda: tj.net_motion(NON_FINITE, ROBOT), r"^gait: non-finite value in gait\.cos"),
    ("net_motion overlapping gait", lambda: tj.net_motion(OVERLAP, ROBOT), r"^gait: spheres overlap: side k"),
    ("net_motion not a triangle", lambda: tj.net_motion(NOT_A_TRIANGLE, ROBOT), r"^gait: not a valid triangle"),
    ("net_motion nodes 2**40", lambda: tj.net_motion(GOOD, ROBOT, nodes=2**40),
     "nodes must be a multiple of 4, at least 8 and at most 65536, got 1099511627776"),  # a MemoryError before
    ("net_motion nodes 2", lambda: tj.net_motion(GOOD, ROBOT, nodes=2),
     "nodes must be a multiple of 4, at least 8 and at most 65536"),
    ("net_motion nodes 10", lambda: tj.net_motion(GOOD, ROBOT, nodes=10), "nodes must be a multiple of 4"),
    ("net_motion nodes True", lambda: tj.net_motion(GOOD, ROBOT, nodes=True), "nodes must be a multiple of 4"),
    ("net_motion nodes 64.0", lambda: tj.net_motion(GOOD, ROBOT, nodes=64.0), "nodes must be a multiple of 4"),
    ("net_motion not a gait", lambda: tj.net_motion("gait", ROBOT), "expected a trijax.Gait"),
    ("net_motion not a robot", lambda: tj.net_motion(GOOD, "rpy"), "expected a trijax.Robot"),
    ("period_summary batch with a bad row", lambda: tj.period_summary(BATCH, ROBOT), r"^gait\[2\]: spheres overlap"),
    # trajectories
    ("simulate periods 0", lambda: tj.simulate(GOOD, ROBOT, 0), "periods must be a positive integer"),
    ("simulate periods 1.5", lambda: tj.simulate(GOOD, ROBOT, 1.5), "periods must be a positive integer"),
    ("simulate samples -1", lambda: tj.simulate(GOOD, ROBOT, samples_per_period=-1), "samples_per_period must be"),
    ("simulate rtol nan", lambda: tj.simulate(GOOD, ROBOT, rtol=float("nan")), r"rtol must be a number in \(0, 1\)"),
    ("simulate atol 2", lambda: tj.simulate(GOOD, ROBOT, atol=2.0), r"atol must be a number in \(0, 1\)"),
    ("simulate max_steps 0", lambda: tj.simulate(GOOD, ROBOT, max_steps=0), "max_steps must be a positive integer"),
    # numbers that gave a TypeError or a message naming nothing before trijax/_checks.py
    ("simulate rtol text", lambda: tj.simulate(GOOD, ROBOT, rtol="a"), r"^rtol must be a number in \(0, 1\), got 'a'"),
    ("simulate rtol None", lambda: tj.simulate(GOOD, ROBOT, rtol=None), r"^rtol must be a number in \(0, 1\), got None"),
    ("gait space eps_max None", lambda: tj.GaitSpace(ROBOT, eps_max=None), r"^eps_max must be a number in \(0, 1\)"),
    ("gait space gap text", lambda: tj.GaitSpace(ROBOT, gap="a"), "^gap must be a non-negative number, got 'a'"),
    ("gait space fraction text", lambda: tj.GaitSpace(ROBOT).params_from_gait(tj.isosceles_gait(0.1), fraction="a"),
     r"^fraction must be a number in \(0, 1\)"),
    ("random gaits eps None", lambda: tj.random_gaits(0, 3, eps=None), r"^eps must be a number in \(0, 1\), got None"),
    ("random gaits eps of two", lambda: tj.random_gaits(0, 3, eps=np.array([0.1, 0.2])),
     r"^eps must be a number in \(0, 1\), got \[0\.1, 0\.2\]"),
    ("random gaits margin None", lambda: tj.random_gaits(0, 3, triangle_margin=None),
     "^triangle_margin must be a non-negative number, got None"),
    ("simulate solver as text", lambda: tj.simulate(GOOD, ROBOT, solver="dopri8"), "solver must be a diffrax solver"),
    ("simulate initial pose nan", lambda: tj.simulate(GOOD, ROBOT, initial_pose=(np.nan, 0, 0)),
     "initial_pose must be finite"),
    ("simulate initial pose of two", lambda: tj.simulate(GOOD, ROBOT, initial_pose=(0, 0)), "initial_pose must be"),
    ("simulate a batch", lambda: tj.simulate(BATCH, ROBOT), "simulate takes one gait"),
    ("simulate_batch one gait", lambda: tj.simulate_batch(GOOD, ROBOT), "simulate_batch takes a batch"),
    ("simulate overlapping gait", lambda: tj.simulate(OVERLAP, ROBOT), r"^gait: spheres overlap"),
    # the theory
    ("paper_surrogate non-finite", lambda: tj.paper_surrogate(NON_FINITE, ROBOT), "non-finite value"),
    ("paper_surrogate overlapping", lambda: tj.paper_surrogate(OVERLAP, ROBOT), "spheres overlap"),
    ("paper_surrogate scalene mean", lambda: tj.paper_surrogate(tj.Gait((1.0, 1.2, 0.9), GOOD.cos), ROBOT),
     "equilateral mean triangle"),
    ("small_amplitude non-finite", lambda: tj.small_amplitude(NON_FINITE, ROBOT), "non-finite value"),
    ("small_amplitude overlapping", lambda: tj.small_amplitude(OVERLAP, ROBOT), "spheres overlap"),
    ("small_amplitude not a triangle", lambda: tj.small_amplitude(NOT_A_TRIANGLE, ROBOT), "not a valid triangle"),
    ("small_amplitude conn as text", lambda: tj.small_amplitude(GOOD, ROBOT, "conn"), "conn must be a trijax.Connection"),
    ("optimal_stroke amplitude nan", lambda: tj.optimal_stroke((1, 1, 1), ROBOT, amplitude=np.nan),
     r"amplitude must be a number in \(0, 1\)"),
    ("optimal_stroke amplitude 2", lambda: tj.optimal_stroke((1, 1, 1), ROBOT, amplitude=2.0), "amplitude must be"),
    ("optimal_stroke amplitude too large for a valid gait", lambda: tj.optimal_stroke((1, 1, 1), ROBOT, amplitude=0.95),
     "the optimal stroke at amplitude 0.95 is not a valid gait"),
    ("optimal_stroke mean not a triangle", lambda: tj.optimal_stroke((1, 1, 5), ROBOT), "not a valid triangle"),
    ("optimal_stroke mean nan", lambda: tj.optimal_stroke((1, np.nan, 1), ROBOT), "non-finite value"),
    ("optimal_stroke direction as a vector", lambda: tj.optimal_stroke((1, 1, 1), ROBOT, direction=(0, 0)),
     "direction is an angle in radians"),
    ("optimal_stroke direction inf", lambda: tj.optimal_stroke((1, 1, 1), ROBOT, direction=np.inf),
     "direction must be finite"),
    ("optimal_stroke unknown objective", lambda: tj.optimal_stroke((1, 1, 1), ROBOT, "fastest"), "unknown objective"),
    ("optimal_stroke robot as text", lambda: tj.optimal_stroke((1, 1, 1), "rpy"), "robot must be a trijax.Robot"),
    # problems, objectives, constraints
    ("Problem target_omega nan", lambda: tj.Problem(target_omega=float("nan")), "target_omega must be finite"),
    ("Problem target_omega text", lambda: tj.Problem(target_omega="1"), "target_omega must be a real number"),
    ("Problem target_radius 0", lambda: tj.Problem(target_radius=0.0), "target_radius must be non-zero"),
    ("Problem min_speed negative", lambda: tj.Problem("power", min_speed=-1.0), "min_speed must be positive"),
    ("Problem tol 0", lambda: tj.Problem(tol=0.0), "tol must be positive and finite"),
    ("Problem tol inf", lambda: tj.Problem(tol=float("inf")), "tol must be positive and finite"),
    ("Problem direction inf", lambda: tj.Problem("speed-along", direction=float("inf")), "direction must be finite"),
    ("Problem direction for speed", lambda: tj.Problem("speed", direction=1.0), "direction applies to"),
    ("Problem unknown objective", lambda: tj.Problem("fastest"), "unknown objective"),
    ("Problem zero_rotation as text", lambda: tj.Problem(zero_rotation="yes"), "zero_rotation must be True or False"),
    ("Problem contradiction", lambda: tj.Problem(zero_rotation=True, target_omega=1.0), "contradicts"),
    ("Problem constraints not constraints", lambda: tj.Problem(constraints=[1]), "constraints must be"),
    # solver settings and the full model's nodes (the map's one rule)
    ("Adam learning_rate negative", lambda: adam(learning_rate=-1.0), "adam: learning_rate must be in"),
    ("Adam learning_rate 1e9", lambda: adam(learning_rate=1e9), "adam: learning_rate must be in"),
    ("Adam gtol nan", lambda: adam(gtol=float("nan")), "adam: gtol must be positive and finite"),
    ("Adam mu_growth below 1", lambda: adam(mu_growth=0.5), "adam: mu_growth must be at least 1"),
    ("Adam patience 0", lambda: adam(patience=0), "adam: patience must be a positive integer"),
    ("Adam mu_max below mu0", lambda: adam(mu_max=1.0), r"mu_max \(1\) must be at least mu0 \(10\)"),
    ("LBFGS ftol 0", lambda: LBFGS(**{k: jnp.asarray(v) for k, v in dict(
        gtol=1e-6, ftol=0.0, patience=25, al_every=20, mu0=10.0, mu_growth=3.0, mu_max=1e9).items()}),
     "lbfgs: ftol must be positive"),
    ("full evaluator nodes 6", lambda: make_evaluator("full", 6),
     "nodes must be a multiple of 4, at least 8 and at most 65536"),
    # sweeps: refused before anything is written
    ("sweep chunk 0", S, dict(chunk=0), "chunk must be a positive integer"),
    ("sweep chunk True", S, dict(chunk=True), "chunk must be a positive integer"),
    ("sweep nodes 2", S, dict(nodes=2), "nodes must be a multiple of 4"),
    ("sweep count -1", S, dict(count=-1), "count must be a positive integer"),
    ("sweep check as text", S, dict(check="yes"), "check must be True or False"),
    ("sweep on_chunk not callable", S, dict(on_chunk=3), "on_chunk must be a function"),
    # files
    ("load_gait missing file", lambda: tj.load_gait("/nonexistent/gait.json"), "no gait file"),
    ("save_gait unknown suffix", lambda: tj.save_gait("/tmp/gait.txt", GOOD), r"ends in \.json .* or \.npz"),
    # found by the audit of 2026-12-25: a TypeError, or NaN results, before
    ("match_motion NaN stroke", lambda: tj.match_motion(tj.Family(ROBOT), np.full((3, 1), np.nan), np.zeros((3, 1)),
                                                        np.zeros(3)), "^match_motion: cos must be finite"),
    ("averages of an infinite gait", lambda: tj.averages(tj.Gait((1.0, 1.0, 1.0), np.full((3, 1), np.inf))),
     r"^averages: gait: non-finite value in gait\.cos$"),
    ("msd of a NaN pose", lambda: tj.msd(np.where(np.arange(60).reshape(2, 10, 3) == 40, np.nan, 0.0)),
     "^msd: non-finite pose at robot 1, sample 3$"),
    ("effective_diffusivity with too few times",
     lambda: tj.effective_diffusivity(np.zeros((2, 10, 3)), np.arange(5.0), 2),
     "^effective_diffusivity: 5 times for 10 samples of the poses"),
    ("plan init not sequences", lambda: tj.plan(tj.Family(ROBOT), np.zeros(3), np.zeros(3), 4, init=[1, 2]),
     "^an init sequence must be a trijax Sequence or a pair"),
    ("plan init text", lambda: tj.plan(tj.Family(ROBOT), np.zeros(3), np.zeros(3), 4, init="x"),
     "^init must be a list of Sequences"),
    ("plan_fewest periods None", lambda: tj.plan_fewest(tj.Family(ROBOT), np.zeros(3), np.zeros(3), None),
     "^periods must be a non-empty sequence of positive integers, got None"),
    ("open_loop sequence None", lambda: tj.open_loop(tj.Family(ROBOT), None, np.zeros(3), np.zeros(3)),
     "^open_loop: sequence must be a trijax Sequence or a pair"),
    ("draw_robot without axes", lambda: tj.draw_robot(None, np.zeros((3, 2)), 0.1),
     "^draw_robot: ax must be matplotlib axes, got NoneType"),
    ("plot_navigation of nothing", lambda: tj.plot_navigation(None), "^plot_navigation: paths must be a non-empty list"),
    ("sweep chunk function of one gait", S, dict(gaits=lambda i: GOOD, count=2, chunk=1),
     "^the gait function returned one gait for chunk 0, not a batch"),
    ("brownian point of three", lambda: tj.brownian_trajectories(GOOD, ROBOT, 1e-3, 0, point=(0.0, 0.0, 0.0)),
     r"^brownian_trajectories: point must have shape \(2,\), got \(3,\)"),
]


def _optimize_with(**options):
    """`tj.optimize` of a tiny problem with `options`: each case must fail before compiling."""
    space = tj.GaitSpace(ROBOT, harmonics=1)
    return tj.optimize(space, tj.Problem(zero_rotation=True), tj.OptimizeConfig(starts=2, steps=2), **options)


@pytest.mark.parametrize("case", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_is_a_clear_value_error(case, tmp_path):
    if case[1] == S:
        _, _, options, message = case
        with pytest.raises(ValueError, match=message):
            sweep_into(tmp_path / "sweep", **options)
        assert not (tmp_path / "sweep").exists() or os.listdir(tmp_path / "sweep") == []
        return
    _, call, message = case
    with pytest.raises(ValueError, match=message):
        call()


def test_catalogue_size():
    assert len(BAD_INPUTS) >= 40 and len(GUARDED) >= 6


def test_x64_switched_off_after_building_a_gait_is_refused():
    jax.config.update("jax_enable_x64", False)
    try:
        for call in (lambda: tj.net_motion(GOOD, ROBOT), lambda: tj.small_amplitude(GOOD, ROBOT),
                     lambda: tj.paper_surrogate(GOOD, ROBOT), lambda: tj.simulate(GOOD, ROBOT)):
            with pytest.raises(RuntimeError, match="jax_enable_x64 has been switched off"):
                call()
    finally:
        jax.config.update("jax_enable_x64", True)


# -- 3. faults on files ----------------------------------------------------------------
OPTIONS = {"seed": 1, "steps": 3}


def small_tree():
    return {"coef": jnp.arange(6.0).reshape(2, 3) / 7, "step": jnp.asarray(3, jnp.int32), "key": jax.random.PRNGKey(1)}


def written_checkpoint(path):
    with RunFolder(path, "test", OPTIONS).open(resume=False) as f:
        f.save_tree("checkpoint-main.eqx", small_tree(), {"history_bytes": 0})
    return (path / "checkpoint-main.eqx").read_bytes()


def test_every_damaged_or_truncated_checkpoint_is_named_and_refused(tmp_path):
    data = written_checkpoint(tmp_path)
    like = jax.tree_util.tree_map(jnp.zeros_like, small_tree())
    file = tmp_path / "checkpoint-main.eqx"
    # A byte flipped at every 7th position (first line, header, leaves) and 9 truncations.
    damaged = [data[:i] + bytes([data[i] ^ 0x5A]) + data[i + 1:] for i in range(0, len(data), 7)]
    damaged += [data[:n] for n in np.linspace(0, len(data) - 1, 9).astype(int)]
    with RunFolder(tmp_path, "test", OPTIONS).open(resume=True) as f:
        for bad in damaged:
            file.write_bytes(bad)
            with pytest.raises(ValueError, match=f"^checkpoint {file} is corrupt: damaged or truncated"):
                f.load_tree("checkpoint-main.eqx", like)
        file.write_bytes(data)  # the intact file still loads
        back, extra = f.load_tree("checkpoint-main.eqx", like)
    np.testing.assert_array_equal(back["coef"], small_tree()["coef"])
    assert extra == {"history_bytes": 0} and len(damaged) > 40


def test_checkpoint_of_other_software_versions_warns_and_resumes(tmp_path):
    data = written_checkpoint(tmp_path)
    first, header, rest = data.split(b"\n", 2)
    header = json.loads(header)
    assert header["versions"] == _runfolder.software_versions()
    header["versions"] = dict(header["versions"], jax="0.0.1")
    body = json.dumps(header).encode() + b"\n" + rest
    first = json.dumps({"format": "trijax-checkpoint", "sha256": hashlib.sha256(body).hexdigest()}).encode()
    (tmp_path / "checkpoint-main.eqx").write_bytes(first + b"\n" + body)
    with RunFolder(tmp_path, "test", OPTIONS).open(resume=True) as f:
        with pytest.warns(VersionMismatchWarning, match="jax: '0.0.1' there"):
            back, _ = f.load_tree("checkpoint-main.eqx", jax.tree_util.tree_map(jnp.zeros_like, small_tree()))
    np.testing.assert_array_equal(back["coef"], small_tree()["coef"])


def test_history_log_is_appended_and_cut_back_to_the_checkpoint(tmp_path):
    with RunFolder(tmp_path, "test", OPTIONS).open(resume=False) as f:
        size = f.append_lines("history-main.jsonl", [{"step": 1}, {"step": 2}])
        more = f.append_lines("history-main.jsonl", [{"step": 3}])  # appended: the first lines stay
        assert more > size and f.read_lines("history-main.jsonl", more) == [{"step": s} for s in (1, 2, 3)]
        # Lines after the checkpoint's record (a step to be recomputed) are cut off.
        assert f.read_lines("history-main.jsonl", size) == [{"step": 1}, {"step": 2}]
        assert os.path.getsize(tmp_path / "history-main.jsonl") == size
        with pytest.raises(ValueError, match="history-main.jsonl holds .* bytes but its checkpoint recorded"):
            f.read_lines("history-main.jsonl", size + 10)
        (tmp_path / "history-main.jsonl").write_bytes(b'{"step":1}\n{"st\xffp":2}\n')
        with pytest.raises(ValueError, match="history-main.jsonl is damaged at line 2"):
            f.read_lines("history-main.jsonl", size)


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_files_follow_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        written_checkpoint(tmp_path)
        tj.save_gait(tmp_path / "g.json", GOOD)
    finally:
        os.umask(old)
    for name in ("checkpoint-main.eqx", "manifest.json", "g.json"):
        assert os.stat(tmp_path / name).st_mode & 0o777 == mode, name


def test_concurrent_writer_is_refused_naming_the_holder_and_loses_nothing(tmp_path):
    first = RunFolder(tmp_path, "test", OPTIONS).open(resume=False)
    first.save_tree("checkpoint-main.eqx", small_tree())
    before = {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)}
    for resume in (False, True):
        with pytest.raises(RunFolderBusy, match=f"in use by pid {os.getpid()} on host .* \\(this process\\)"):
            RunFolder(tmp_path, "test", OPTIONS).open(resume=resume)
    assert {n: (tmp_path / n).read_bytes() for n in os.listdir(tmp_path)} == before
    first.close()
    with RunFolder(tmp_path, "test", OPTIONS).open(resume=True):  # free again once the first is done
        pass


def test_run_folder_that_is_a_file_or_unwritable_is_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        RunFolder(tmp_path / "file", "test", OPTIONS).open(resume=False)
    with pytest.raises(ValueError, match="cannot create the test folder"):
        RunFolder(tmp_path / "file" / "below", "test", OPTIONS).open(resume=False)


def test_damaged_sweep_chunk_is_named_and_computed_again(tmp_path):
    gaits = tj.stack_gaits([GOOD, GOOD * 0.5, GOOD * 0.7])
    fn = tj.summary_fields("net")
    first = tj.sweep(fn, gaits, ROBOT, tmp_path, chunk=2, progress=False)
    chunk = tmp_path / "chunk_000001.npz"
    chunk.write_bytes(chunk.read_bytes()[:-30])  # truncated, e.g. by a full disk
    with pytest.raises(ValueError, match=f"sweep chunk {chunk} is damaged or truncated; rerun the sweep"):
        tj.load_sweep(tmp_path)
    with pytest.warns(UserWarning, match=f"sweep chunk {chunk} is damaged or truncated; computing it again"):
        again = tj.sweep(fn, gaits, ROBOT, tmp_path, chunk=2, progress=False)
    np.testing.assert_array_equal(again["net"], first["net"])


def test_sweep_whose_function_fails_leaves_nothing_that_blocks_the_corrected_rerun(tmp_path):
    gaits = tj.stack_gaits([GOOD, GOOD])

    def wrong(s):
        return {"net": s.net[0]}  # not one row per gait

    with pytest.raises(ValueError, match="leading axis must be the chunk's gaits"):
        tj.sweep(wrong, gaits, ROBOT, tmp_path / "s", progress=False, name="f", chunk=2)
    assert not (tmp_path / "s").exists()
    out = tj.sweep(tj.summary_fields("net"), gaits, ROBOT, tmp_path / "s", progress=False, name="f", chunk=2)
    np.testing.assert_allclose(out["net"][0], np.asarray(tj.net_motion(GOOD, ROBOT)), rtol=1e-13, atol=1e-17)


KILLED_RUN = textwrap.dedent("""
    import os, signal, sys
    import trijax as tj
    from trijax._io._runfolder import RunFolder
    from trijax._optim._optimize import OptimizeConfig, optimize
    from trijax._optim._space import GaitSpace

    folder, where, at = sys.argv[1], sys.argv[2], int(sys.argv[3])
    space = GaitSpace(tj.Robot.from_delta(0.1, "rpy"), harmonics=1, eps_max=0.1)
    problem = tj.Problem("efficiency", zero_rotation=True)
    cfg = OptimizeConfig(starts=16, steps=45, checkpoint_every=10, al_every=10, seed=5)
    kill = lambda: os.kill(os.getpid(), signal.SIGKILL)
    if where == "step":  # between two checkpoints
        callback = lambda phase, step, state: kill() if step == at else None
    else:  # inside a checkpoint: its history lines appended, the checkpoint not yet replaced
        callback, save = None, RunFolder.save_tree
        RunFolder.save_tree = lambda self, name, tree, extra=None: (
            kill() if int(tree.step) == at else save(self, name, tree, extra))
    optimize(space, problem, cfg, checkpoint_dir=folder, resume=os.path.exists(folder), callback=callback)
""")


def test_sigkill_inside_a_checkpoint_then_resume_is_bit_for_bit(tmp_path):
    # The configuration of tests/optim/test_optimize.py's resume test: one compiled step.
    from trijax._optim._optimize import OptimizeConfig, optimize
    from trijax._optim._space import GaitSpace

    space = GaitSpace(tj.Robot.from_delta(0.1, "rpy"), harmonics=1, eps_max=0.1)
    problem = tj.Problem("efficiency", zero_rotation=True)
    cfg = OptimizeConfig(starts=16, steps=45, checkpoint_every=10, al_every=10, seed=5)
    full = optimize(space, problem, cfg)
    folder = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.getcwd()] + sys.path))
    # Killed at step 30 inside its checkpoint (the history lines appended, the checkpoint of
    # step 20 not yet replaced): also a kill between checkpoints, 10 steps after the last.
    # (One subprocess: the compiled step comes from the session's persistent cache.)
    proc = subprocess.run([sys.executable, "-c", KILLED_RUN, str(folder), "checkpoint", "30"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == -9, proc.stderr[-2000:]
    assert (folder / ".lock").exists()  # left by the killed process, taken over below (its pid is gone)
    with open(folder / "history-main.jsonl") as f:
        assert len(f.readlines()) == 30  # appended up to the killed checkpoint, which recorded 20
    resumed = optimize(space, problem, cfg, checkpoint_dir=str(folder), resume=True)
    np.testing.assert_array_equal(np.asarray(resumed.gaits.cos), np.asarray(full.gaits.cos))
    np.testing.assert_array_equal(np.asarray(resumed.gaits.sin), np.asarray(full.gaits.sin))
    np.testing.assert_array_equal(resumed.values, full.values)
    for k in full.history:
        np.testing.assert_array_equal(resumed.history[k], full.history[k])
    with open(folder / "history-main.jsonl") as f:
        assert [json.loads(line)["step"] for line in f] == list(range(1, 46))  # each step once
