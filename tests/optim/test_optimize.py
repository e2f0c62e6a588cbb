"""Gait optimisation: valid iterates, objectives, the small-amplitude oracle, resume, CLI."""

import json
import os
import signal
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._optim._objectives import Problem
from trijax._optim._optimize import Interrupted, OptimizeConfig, optimize
from trijax._optim._space import GaitSpace

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOT = tj.Robot.from_delta(0.1, "rpy")
R = float(ROBOT.radius)


def check_valid(space, gaits):
    """Every gait valid over the whole period: the certified check and a fine grid."""
    tj.validate(gaits, ROBOT, triangle_margin=space.margin)
    tau = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
    sides = np.asarray(gaits.sides(tau))
    mean = np.asarray(gaits.mean)[..., None, :]
    assert np.all(np.abs(sides - mean) < space.eps_max * mean)
    assert np.all(sides >= 2 * R + space.gap)


@pytest.mark.parametrize("harmonics, free", [(1, False), (3, False), (2, True)])
def test_any_raw_parameters_give_a_valid_gait(harmonics, free):
    space = GaitSpace(harmonics=harmonics, eps_max=0.3, radius=R, free_mean=free)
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
        GaitSpace(eps_max=0.35, radius=0.1)
    with pytest.raises(ValueError, match="largest feasible"):
        GaitSpace(eps_max=0.2, radius=0.45)  # contact: 2R = 0.9 > 0.8


def test_params_from_gait_reproduces_the_shape():
    space = GaitSpace(harmonics=2, eps_max=0.2, radius=R)
    g = tj.generic_gait(0.05)
    back = space.gait(space.params_from_gait(g, fraction=0.8))
    ratio = np.asarray(back.cos) / np.where(np.asarray(g.cos) == 0, 1, np.asarray(g.cos))
    np.testing.assert_allclose(ratio[np.asarray(g.cos) != 0], ratio.flat[0], rtol=1e-12)
    np.testing.assert_allclose(float(jnp.max(space.amplitude_bound(back.cos, back.sin) / (0.2 * back.mean))), 0.8, rtol=1e-12)


def run(problem, space, steps=40, starts=6, **kw):
    iterates = []
    cfg = OptimizeConfig(starts=starts, steps=steps, seed=1, **kw)
    res = optimize(space, ROBOT, problem, cfg, callback=lambda phase, k, st: iterates.append(space.gait(st.params)))
    return res, iterates


OBJECTIVE_CASES = [
    (Problem("speed"), lambda m: m.speed, +1),
    (Problem("speed-along", direction=1.0), lambda m: m.velocity @ jnp.array([np.cos(1.0), np.sin(1.0)]), +1),
    (Problem("efficiency"), lambda m: m.speed / m.power, +1),
    (Problem("rotation"), lambda m: m.omega, +1),
    (Problem("rotation-efficiency", no_translation=True, tol=1e-3), lambda m: m.omega / m.power, +1),
    (Problem("power", min_speed=2e-5, tol=1e-3), lambda m: m.power, -1),
]


@pytest.mark.parametrize("case", range(len(OBJECTIVE_CASES)))
def test_objectives_move_the_right_way_with_valid_iterates(case):
    problem, measure, sign = OBJECTIVE_CASES[case]
    space = GaitSpace(harmonics=1, eps_max=0.1, radius=R)
    from trijax._optim._objectives import make_evaluator

    full = make_evaluator("full")
    res, iterates = run(problem, space, steps=30, warm_start=False)
    # The physical quantity, recomputed independently, improves for the best start ...
    first = sign * np.asarray(measure(full(iterates[0], ROBOT)))
    last = sign * np.asarray(measure(full(iterates[-1], ROBOT)))
    feasible = np.asarray(res.violations) <= problem.tol
    assert feasible.any()
    assert last[feasible].max() > first.max()
    # ... and every iterate is a valid gait (certified, and on a fine grid).
    for g in iterates[:: max(1, len(iterates) // 6)] + [iterates[-1]]:
        check_valid(space, g)


@pytest.mark.parametrize("zero_rotation", [False, True])
def test_small_amplitude_optimum_matches_the_closed_form(zero_rotation):
    space = GaitSpace(harmonics=1, eps_max=0.01, radius=R)
    problem = Problem("efficiency", zero_rotation=zero_rotation)
    res = optimize(space, ROBOT, problem, OptimizeConfig(starts=16, steps=200, seed=3, warm_start=False))
    oracle = tj.optimal_stroke(np.ones(3), ROBOT, "speed-zero-rotation" if zero_rotation else "speed")
    found = float(res.measures.speed / res.measures.power)
    assert res.feasible
    assert abs(found / float(oracle.value) - 1) < 5e-3, (found, float(oracle.value))
    if zero_rotation:
        assert abs(float(res.measures.omega)) <= problem.tol * 0.01**2


def test_scalene_oracle_with_rotation_constraint():
    # Scalene: the unconstrained optimum rotates, so the constraint is active.
    mean = (1.0, 1.25, 0.9)
    space = GaitSpace(mean=mean, harmonics=1, eps_max=0.01, radius=R)
    free = tj.optimal_stroke(mean, ROBOT, "speed")
    assert abs(float(free.twist[2])) > 1e-3 * float(jnp.linalg.norm(free.twist[:2]))
    problem = Problem("efficiency", zero_rotation=True)
    res = optimize(space, ROBOT, problem, OptimizeConfig(starts=16, steps=250, seed=0, warm_start=False))
    oracle = tj.optimal_stroke(mean, ROBOT, "speed-zero-rotation")
    assert res.feasible
    assert abs(float(res.measures.speed / res.measures.power) / float(oracle.value) - 1) < 5e-3


def test_target_radius():
    space = GaitSpace(harmonics=1, eps_max=0.1, radius=R)
    problem = Problem("speed", target_radius=3.0)
    res = optimize(space, ROBOT, problem, OptimizeConfig(starts=6, steps=60, seed=2))
    assert res.feasible
    mm = tj.mean_motion(res.gait, ROBOT)
    np.testing.assert_allclose(float(mm.radius), 3.0, rtol=1e-5)
    assert float(mm.omega) > 0  # positive radius: counter-clockwise


def test_lbfgs_improves_efficiency():
    space = GaitSpace(harmonics=1, eps_max=0.1, radius=R)
    res = optimize(space, ROBOT, Problem("efficiency"), OptimizeConfig(starts=6, steps=15, optimizer="lbfgs",
                                                                      warm_start=False, seed=1))
    assert res.history["best_value"][-1] > 1.05 * res.history["best_value"][0]
    oracle = tj.optimal_stroke(np.ones(3), ROBOT, "speed")
    assert float(res.measures.speed / res.measures.power) > 0.98 * float(oracle.value)


def test_surrogate_search_is_refined_on_the_full_model():
    space = GaitSpace(harmonics=1, eps_max=0.05, radius=R)
    problem = Problem("efficiency", zero_rotation=True)
    res = optimize(space, ROBOT, problem, OptimizeConfig(starts=16, steps=60, evaluator="theory", refine_steps=40,
                                                         refine_top=16))
    assert set(res.history["phase"]) == {"main", "refine"}
    assert res.values.shape == (16,)
    ps = tj.period_summary(res.gait, ROBOT)
    np.testing.assert_allclose(res.value * res.scales.speed / res.scales.power, float(ps.speed_per_power), rtol=1e-12)
    assert res.feasible


def test_thousand_starts_in_one_step():
    space = GaitSpace(harmonics=1, eps_max=0.1, radius=R)
    res = optimize(space, ROBOT, Problem("efficiency"), OptimizeConfig(starts=1024, steps=15, nodes=32))
    assert res.values.shape == (1024,)
    assert res.history["best_value"][-1] > res.history["best_value"][0]


def test_resume_after_step_limit_and_signal_is_bit_for_bit(tmp_path):
    space = GaitSpace(harmonics=1, eps_max=0.1, radius=R)
    problem = Problem("efficiency", zero_rotation=True)
    cfg = OptimizeConfig(starts=6, steps=45, checkpoint_every=10, al_every=10, seed=5)
    full = optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path / "a"))
    with pytest.raises(Interrupted):
        optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path / "b"), stop_after=17)
    with pytest.raises(ValueError, match="never overwritten"):
        optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path / "b"))

    def sigterm_at_31(phase, step, state):
        if step == 31:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(Interrupted) as info:
        optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path / "b"), resume=True, callback=sigterm_at_31)
    assert info.value.step == 31
    resumed = optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path / "b"), resume=True)
    np.testing.assert_array_equal(np.asarray(resumed.gaits.cos), np.asarray(full.gaits.cos))
    np.testing.assert_array_equal(np.asarray(resumed.gaits.sin), np.asarray(full.gaits.sin))
    np.testing.assert_array_equal(resumed.values, full.values)
    for k in full.history:
        np.testing.assert_array_equal(resumed.history[k], full.history[k])


def test_bad_checkpoints_are_refused(tmp_path):
    space = GaitSpace(harmonics=1, eps_max=0.1, radius=R)
    problem = Problem("efficiency")
    cfg = OptimizeConfig(starts=6, steps=5, seed=0)
    optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path))
    ck = tmp_path / "checkpoint-main.npz"
    before = ck.read_bytes()
    other = GaitSpace(harmonics=1, eps_max=0.12, radius=R)
    with pytest.raises(ValueError, match="different configuration.*eps_max|differs in: space"):
        optimize(other, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path), resume=True)
    assert ck.read_bytes() == before  # refused, not overwritten
    ck.write_bytes(before[: len(before) // 2])
    with pytest.raises(ValueError, match="corrupt"):
        optimize(space, ROBOT, problem, cfg, checkpoint_dir=str(tmp_path), resume=True)


def cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "trijax", "optimize", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_end_to_end(tmp_path, capsys):
    # In-process, so the compiled kernels are shared with the tests above.
    from trijax._app._cli import main

    out = tmp_path / "run"
    common = ["optimize", "--zero-rotation", "--harmonics", "1", "--starts", "6", "--eps-max", "0.1", "--seed", "2",
              "--out", str(out), "--quiet"]
    assert main([*common, "--steps", "12"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["feasible"] and res["steps"] == 12
    assert set(res["gait"]) == {"mean", "cos", "sin"} and len(res["net_motion"]) == 3
    assert res["margins"]["amplitude"] > 0 and res["margins"]["contact"] > 0 and res["margins"]["triangle"] > 0
    assert res["config"]["seed"] == 2 and "jax" in res["versions"]
    assert abs(res["omega"]) <= 1e-6 * 0.1**2
    hist = (out / "history.csv").read_text().splitlines()
    assert hist[0].startswith("step,") and len(hist) == 13
    for name in ("sides", "shape_loop", "trajectory", "convergence"):
        assert (out / f"{name}.png").stat().st_size > 1000 and (out / f"{name}.pdf").exists()
    table = capsys.readouterr().out
    assert "efficiency |V|/<P>" in table and "small-amplitude optimum" in table
    # The same folder again needs --resume; with it, a longer run continues from step 12.
    assert main([*common, "--steps", "12"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--resume" in err[-1] and "Traceback" not in "".join(err)
    assert main([*common, "--steps", "20", "--resume", "--no-plot"]) == 0
    assert json.loads((out / "result.json").read_text())["steps"] == 20


@pytest.mark.parametrize("args, message", [
    (["--eps-max", "0.5"], "largest feasible eps_max"),
    (["--objective", "fastest"], "invalid choice"),
    (["--zero-rotation", "--target-omega", "0.01"], "contradicts"),
    (["--starts", "0"], "positive int"),
    (["--mean", "1,1"], "three comma-separated"),
    (["--direction", "1.0"], "speed-along"),
])
def test_cli_bad_options_one_line(tmp_path, args, message):
    proc = cli(*args, "--out", str(tmp_path / "x"), "--quiet")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines and message in lines[-1] and "Traceback" not in proc.stderr
    assert len([l for l in lines if "error" in l]) == 1
