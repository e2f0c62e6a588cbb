"""Gait optimisation: valid iterates, objectives, the small-amplitude oracle, resume.

Every optimisation here uses `STARTS` starts and one harmonic, so tests with the same
problem structure share the compiled step (numbers such as `eps_max`, the mean sides and
tolerances are array leaves and do not recompile)."""

import os
import signal

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._optim._objectives import Problem
from trijax._optim._optimize import Interrupted, OptimizeConfig, optimize
from trijax._optim._space import GaitSpace
from trijax._io._progress import Phases
from helpers import jax_events

ROBOT = tj.Robot.from_delta(0.1, "rpy")
R = float(ROBOT.radius)
STARTS = 16


def check_valid(space, gaits):
    """Every gait valid over the whole period: the certified check and a fine grid."""
    tj.validate(gaits, ROBOT, triangle_margin=float(space.margin))
    tau = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    sides = np.asarray(gaits.sides(tau))
    mean = np.asarray(gaits.mean)[..., None, :]
    assert np.all(np.abs(sides - mean) < float(space.eps_max) * mean)
    assert np.all(sides >= 2 * R + float(space.gap))


@pytest.mark.parametrize("harmonics, free", [(1, False), (3, False), (2, True)])
def test_any_raw_parameters_give_a_valid_gait(harmonics, free):
    space = GaitSpace(ROBOT, harmonics=harmonics, eps_max=0.3, free_mean=free)
    params = space.init(jax.random.PRNGKey(harmonics), 500, scale=10.0)  # far into saturation
    gaits = space.gait(params)
    check_valid(space, gaits)
    # The amplitude bound is approached, not just respected.
    assert float(jnp.max(gaits.amplitude(4096))) > 0.29
    if free:
        np.testing.assert_allclose(np.asarray(gaits.mean).sum(axis=-1), 3.0, rtol=1e-12)
        assert np.ptp(np.asarray(gaits.mean)) > 0


def test_infeasible_box_is_refused():
    with pytest.raises(ValueError, match="largest feasible eps_max is 0.3233"):
        GaitSpace(tj.Robot(0.1), eps_max=0.35)
    with pytest.raises(ValueError, match="largest feasible"):
        GaitSpace(tj.Robot(0.45), eps_max=0.2)  # contact: 2R = 0.9 > 0.8
    # The box is limited by the triangle inequality for small spheres, by contact for large
    # ones: the robot's radius is the one used.
    assert tj.max_feasible_eps((1, 1, 1), tj.Robot(0.1)) == pytest.approx((3 - 2 - 0.01 * 3) / 3, rel=1e-12)
    assert tj.max_feasible_eps((1, 1, 1), tj.Robot(0.4)) == pytest.approx(1 - 2 * 0.4, rel=1e-12)
    with pytest.raises(ValueError, match="needs a trijax.Robot"):
        GaitSpace(0.1)


def test_params_from_gait_reproduces_the_shape():
    space = GaitSpace(ROBOT, harmonics=2, eps_max=0.2)
    g = tj.generic_gait(0.05)
    back = space.gait(space.params_from_gait(g, fraction=0.8))
    ratio = np.asarray(back.cos) / np.where(np.asarray(g.cos) == 0, 1, np.asarray(g.cos))
    np.testing.assert_allclose(ratio[np.asarray(g.cos) != 0], ratio.flat[0], rtol=1e-12)
    np.testing.assert_allclose(float(jnp.max(space.amplitude_bound(back.cos, back.sin) / (0.2 * back.mean))), 0.8, rtol=1e-12)


def test_problem_names_and_aliases():
    # tj.OBJECTIVES names exactly what Problem accepts; the theory's list is another one.
    for name in tj.OBJECTIVES:
        kw = {"min_speed": 1e-5} if name == "power" else {}
        assert Problem(name, **kw).objective.name == name
    with pytest.raises(ValueError, match="unknown objective"):
        Problem("speed-zero-rotation")
    assert set(tj.STROKE_OBJECTIVES) == {"speed", "speed-zero-rotation", "rotation", "pure-rotation"}
    p = Problem("efficiency", zero_rotation=True, tol=1e-5)
    assert [c.name for c in p.constraints] == ["zero-rotation"] and float(p.tol) == 1e-5
    assert p.describe() == "efficiency, zero rotation" and p.stroke() == "speed-zero-rotation"
    assert Problem("rotation", no_translation=True).stroke() == "pure-rotation"
    assert Problem("speed", target_radius=2.0).stroke() is None
    assert Problem("speed-along", direction=0.5).describe() == "speed-along along 0.5 rad"
    for bad, message in [(dict(zero_rotation=True, target_omega=0.1), "contradicts"),
                         (dict(no_translation=True), "contradicts efficiency"),
                         (dict(direction=1.0), "speed-along"),
                         (dict(target_radius=0.0), "non-zero"),
                         (dict(min_speed=-1.0), "positive"),
                         (dict(tol=0.0), "positive")]:
        with pytest.raises(ValueError, match=message):
            Problem("efficiency", **bad)


def run(problem, space, steps=40, **kw):
    iterates = []
    cfg = OptimizeConfig(starts=STARTS, steps=steps, seed=1, **kw)
    res = optimize(space, problem, cfg, callback=lambda phase, k, st: iterates.append(space.gait(st.params)))
    return res, iterates


OBJECTIVE_CASES = [
    (Problem("speed"), lambda m: m.speed, +1),
    (Problem("speed-along", direction=1.0), lambda m: m.velocity @ jnp.array([np.cos(1.0), np.sin(1.0)]), +1),
    (Problem("efficiency"), lambda m: m.speed / m.power, +1),
    (Problem("rotation"), lambda m: m.omega, +1),
    (Problem("rotation-efficiency", no_translation=True, tol=1e-3), lambda m: m.omega / m.power, +1),
    (Problem("power", min_speed=2e-5, tol=1e-3), lambda m: m.power, -1),
]


def test_a_run_returns_its_best_iterate_and_never_less_than_its_warm_start():
    # A gait at 99.5% of the amplitude bound (results lie just inside it: the space's map
    # reaches the bound only at infinity), the warm start, is reproduced exactly (it used to
    # be pulled to 98%): the closed-form optimum of the efficiency (small-amplitude theory,
    # near the optimum at this amplitude). Steps far too large (learning rate 50) throw
    # start 0 about and leave it lower; the result is each start's best feasible iterate, so
    # start 0's is the best of its iterates, each measured here on its own.
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    init = tj.optimal_stroke(np.ones(3), ROBOT, "speed", amplitude=0.0995).gait
    path = [init]
    config = OptimizeConfig(starts=STARTS, steps=6, seed=1, learning_rate=50.0, warm_start=False)
    res = optimize(space, Problem("efficiency"), config, init=init,
                   callback=lambda phase, k, st: path.append(space.gait(st.params)))
    starts0 = [init] + [tj.Gait(*(np.asarray(x)[0] for x in (g.mean, g.cos, g.sin))) for g in path[1:]]
    summary = tj.period_summary(tj.stack_gaits(starts0), ROBOT)
    values = np.asarray(summary.speed_per_power) / float(res.scales.speed / res.scales.power)
    np.testing.assert_allclose(res.history["best_value"][0], values[0], rtol=1e-10)  # the warm start, exactly
    assert values[-1] < 0.99 * values[0]  # start 0 ended well below where it started
    np.testing.assert_allclose(res.values[0], values.max(), rtol=1e-10)
    assert res.value >= res.history["best_value"].max()


@pytest.mark.parametrize("case", range(len(OBJECTIVE_CASES)))
def test_objectives_move_the_right_way_with_valid_iterates(case):
    problem, measure, sign = OBJECTIVE_CASES[case]
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    full = tj.make_evaluator("full")
    res, iterates = run(problem, space, steps=30, warm_start=False)
    # The physical quantity, recomputed independently, improves for the best start ...
    first = sign * np.asarray(measure(full(iterates[0], ROBOT)))
    last = sign * np.asarray(measure(full(iterates[-1], ROBOT)))
    feasible = np.asarray(res.violations) <= float(problem.tol)
    assert feasible.any()
    assert last[feasible].max() > first.max()
    # ... and every iterate is a valid gait (certified, and on a fine grid).
    for g in iterates[:: max(1, len(iterates) // 6)] + [iterates[-1]]:
        check_valid(space, g)


@pytest.mark.parametrize("zero_rotation", [False, True])
def test_small_amplitude_optimum_matches_the_closed_form(zero_rotation):
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.01)
    problem = Problem("efficiency", zero_rotation=zero_rotation)
    res = optimize(space, problem, OptimizeConfig(starts=STARTS, steps=200, seed=3, warm_start=False))
    oracle = tj.optimal_stroke(np.ones(3), ROBOT, "speed-zero-rotation" if zero_rotation else "speed")
    found = float(res.measures.speed / res.measures.power)
    assert res.feasible
    assert abs(found / float(oracle.value) - 1) < 5e-3, (found, float(oracle.value))
    if zero_rotation:
        assert abs(float(res.measures.omega)) <= float(problem.tol) * 0.01**2


def test_scalene_oracle_with_rotation_constraint():
    # Scalene: the unconstrained optimum rotates, so the constraint is active.
    mean = (1.0, 1.25, 0.9)
    space = GaitSpace(ROBOT, mean=mean, harmonics=1, eps_max=0.01)
    free = tj.optimal_stroke(mean, ROBOT, "speed")
    assert abs(float(free.twist[2])) > 1e-3 * float(jnp.linalg.norm(free.twist[:2]))
    problem = Problem("efficiency", zero_rotation=True)
    res = optimize(space, problem, OptimizeConfig(starts=STARTS, steps=250, seed=0, warm_start=False))
    oracle = tj.optimal_stroke(mean, ROBOT, "speed-zero-rotation")
    assert res.feasible
    assert abs(float(res.measures.speed / res.measures.power) / float(oracle.value) - 1) < 5e-3


def test_target_radius():
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    problem = Problem("speed", target_radius=3.0)
    res = optimize(space, problem, OptimizeConfig(starts=STARTS, steps=60, seed=2))
    assert res.feasible
    mm = tj.mean_motion(res.gait, ROBOT)
    np.testing.assert_allclose(float(mm.radius), 3.0, rtol=1e-5)
    assert float(mm.omega) > 0  # positive radius: counter-clockwise


def test_lbfgs_improves_efficiency():
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    res = optimize(space, Problem("efficiency"), OptimizeConfig(starts=STARTS, steps=15, optimizer="lbfgs",
                                                                warm_start=False, seed=1))
    assert res.history["best_value"][-1] > 1.05 * res.history["best_value"][0]
    oracle = tj.optimal_stroke(np.ones(3), ROBOT, "speed")
    assert float(res.measures.speed / res.measures.power) > 0.98 * float(oracle.value)


def test_surrogate_search_is_refined_on_the_full_model():
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.05)
    problem = Problem("efficiency", zero_rotation=True)
    res = optimize(space, problem, OptimizeConfig(starts=STARTS, steps=60, evaluator="theory", refine_steps=40,
                                                  refine_top=STARTS))
    assert set(res.history["phase"]) == {"main", "refine"}
    assert res.values.shape == (STARTS,)
    ps = tj.period_summary(res.gait, ROBOT)
    np.testing.assert_allclose(res.value * res.scales.speed / res.scales.power, float(ps.speed_per_power), rtol=1e-12)
    assert res.feasible
    with pytest.raises(ValueError, match="equilateral"):
        optimize(GaitSpace(ROBOT, mean=(1.0, 1.1, 0.9), harmonics=1, eps_max=0.05), problem,
                 OptimizeConfig(starts=STARTS, evaluator="seed"))


def test_thousand_starts_in_one_step():
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    res = optimize(space, Problem("efficiency"), OptimizeConfig(starts=1024, steps=15, nodes=32))
    assert res.values.shape == (1024,)
    assert res.history["best_value"][-1] > res.history["best_value"][0]


def test_resume_after_step_limit_and_signal_is_bit_for_bit(tmp_path):
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    problem = Problem("efficiency", zero_rotation=True)
    cfg = OptimizeConfig(starts=STARTS, steps=45, checkpoint_every=10, al_every=10, seed=5)
    full = optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "a"))
    with pytest.raises(Interrupted):
        optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "b"), stop_after=17)
    refused = Phases(enabled=False)
    with pytest.raises(ValueError, match="never overwritten"):
        optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "b"), phases=refused)
    assert refused.seconds == {}  # refused before the setup: nothing drawn, nothing compiled ahead

    def sigterm_at_31(phase, step, state):
        if step == 31:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(Interrupted) as info:
        optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "b"), resume=True, callback=sigterm_at_31)
    assert info.value.step == 31
    assert not (tmp_path / "b" / ".lock").exists()  # released by the interrupted run
    resumed = optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "b"), resume=True)
    np.testing.assert_array_equal(np.asarray(resumed.gaits.cos), np.asarray(full.gaits.cos))
    np.testing.assert_array_equal(np.asarray(resumed.gaits.sin), np.asarray(full.gaits.sin))
    np.testing.assert_array_equal(resumed.values, full.values)
    for k in full.history:
        np.testing.assert_array_equal(resumed.history[k], full.history[k])


def test_a_start_that_fails_after_opening_its_folder_leaves_nothing_behind(tmp_path, monkeypatch):
    # The folder is opened (and a finished run refused) before the setup; a setup that then
    # fails must not leave a manifest that refuses the corrected rerun.
    from trijax._optim import _optimize

    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    problem = Problem("efficiency")
    cfg = OptimizeConfig(starts=STARTS, steps=3, seed=0)

    def broken(*args, **kwargs):
        raise RuntimeError("setup failed")

    with monkeypatch.context() as m:
        m.setattr(_optimize, "_initial_params", broken)
        with pytest.raises(RuntimeError, match="setup failed"):
            optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "new"))
    assert not (tmp_path / "new").exists()  # created by the failed start, removed again
    (tmp_path / "kept").mkdir()
    with monkeypatch.context() as m:
        m.setattr(_optimize, "_initial_params", broken)
        with pytest.raises(RuntimeError, match="setup failed"):
            optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "kept"))
    assert list((tmp_path / "kept").iterdir()) == []  # the user's folder stays, emptied of the manifest
    res = optimize(space, problem, cfg, checkpoint_dir=str(tmp_path / "kept"))  # the rerun is not refused
    assert res.steps == 3 and (tmp_path / "kept" / "checkpoint-main.eqx").is_file()


def test_bad_checkpoints_are_refused(tmp_path):
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    problem = Problem("efficiency")
    cfg = OptimizeConfig(starts=STARTS, steps=5, seed=0)
    optimize(space, problem, cfg, checkpoint_dir=str(tmp_path))
    ck = tmp_path / "checkpoint-main.eqx"
    before = ck.read_bytes()
    other = GaitSpace(ROBOT, harmonics=1, eps_max=0.12)
    with pytest.raises(ValueError, match="different configuration.*space.eps_max: 0.1 there, 0.12 here"):
        optimize(other, problem, cfg, checkpoint_dir=str(tmp_path), resume=True)
    with pytest.raises(ValueError, match="different configuration.*problem.tol"):
        optimize(space, Problem("efficiency", tol=1e-5), cfg, checkpoint_dir=str(tmp_path), resume=True)
    assert ck.read_bytes() == before  # refused, not overwritten
    # A longer run of the same options resumes from the checkpoint.
    longer = optimize(space, problem, OptimizeConfig(starts=STARTS, steps=7, seed=0), checkpoint_dir=str(tmp_path),
                      resume=True)
    assert longer.steps == 7 and len(longer.history["step"]) == 7
    ck.write_bytes(before[: len(before) // 2])
    with pytest.raises(ValueError, match="corrupt"):
        optimize(space, problem, cfg, checkpoint_dir=str(tmp_path), resume=True)


class Drift(tj.Objective):
    """The README's example of a new objective: speed across the body x-axis."""

    name = "drift"

    def value(self, m, s):
        return jnp.abs(m.velocity[..., 1]) / s.speed


def test_a_new_objective_is_one_class():
    from trijax._app._cli import build_parser

    assert tj.OBJECTIVES["drift"] is Drift
    assert build_parser().parse_args(["optimize", "--objective", "drift"]).objective == "drift"
    # Searched on the small-amplitude theory (cheap to compile), scored on the full model.
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    res, iterates = run(Problem("drift"), space, steps=10, warm_start=False, evaluator="theory", refine_steps=0)
    vy = np.abs(np.asarray(tj.period_summary(res.gaits, ROBOT).mean.velocity[:, 1]))
    np.testing.assert_allclose(res.values, vy / float(res.scales.speed), rtol=1e-12)
    assert res.history["best_value"][-1] > res.history["best_value"][0]


def test_a_bad_warm_start_is_refused_before_anything_compiles():
    space = GaitSpace(ROBOT, harmonics=1, eps_max=0.1)
    still = tj.Gait(np.ones(3), np.zeros((3, 1)), np.zeros((3, 1)))
    for init, message in ((tj.stack_gaits([still, still]), "one trijax.Gait"),
                          (tj.generic_gait(0.05).with_harmonics(2), "harmonics")):
        with jax_events() as events, pytest.raises(ValueError, match=message):
            optimize(space, Problem("rotation"), OptimizeConfig(starts=3, steps=1), init=init)
        assert "jit(_iterate)" not in [name for _, name in events]  # the step was not compiled ahead for nothing
