"""Feedback planned on the small-amplitude theory, executed on the full model: it corrects
the model mismatch that the open-loop theory plan leaves, and reaches the target under weak
thermal noise in most seeded runs."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

START, TARGET = jnp.zeros(3), jnp.array([0.002, 0.001, 0.3])
TOL = dict(tol_position=2e-4, tol_angle=1e-2)
# kT = 1e-9 (6 pi eta R L^2 omega): about a 200 um robot at 30 Hz in water; the translational
# noise per period, sqrt(4 pi kT |M|) ~ 7e-5 L, is a third of the tolerance.
KT = 1e-9


def test_open_loop_theory_plan_misses(family, stroke_model):
    """The theory's constant-twist arc (its cheapest stroke of `log(g*) / 2 pi N` every
    period: on the theory it lands on the target, `test_stroke`) executed open-loop on the
    full model: each period moves differently, and the end misses the target."""
    target, n = jnp.array([0.0005, 0.0002, 0.08]), 8
    cos, sin = tj.arc_start(stroke_model, START, target, n)
    run = tj.open_loop(family, (cos, sin), START, target, **TOL)
    full = np.asarray(run.poses[0, 1])
    theory = np.asarray(tj._core._se2.exp(tj._core._se2.log(target) / n))
    assert np.linalg.norm(full[:2] - theory[:2]) > 0.05 * np.linalg.norm(theory[:2])
    end = np.asarray(run.poses[0, -1])
    # (miss 1.2e-4 L here: a fifth of the way, against 1e-16 on the exact plan)
    assert np.hypot(*(end[:2] - np.asarray(target[:2]))) > 0.2 * float(jnp.hypot(target[0], target[1]))
    assert abs(end[2] - float(target[2])) < 0.1 * float(target[2])  # the rotation is close, the way there is not


def test_feedback_reaches_target_under_weak_noise(stroke_model):
    run = tj.feedback(stroke_model, START, TARGET, periods=40, robots=8, kT=KT, key=3, **TOL)
    assert run.success_rate >= 7 / 8
    arrived = np.asarray(run.reached)
    ends = np.asarray(run.poses[:, -1])[arrived]
    assert np.all(np.hypot(ends[:, 0] - 0.002, ends[:, 1] - 0.001) <= TOL["tol_position"])
    assert np.all(np.asarray(run.energy)[arrived] > 0)
    # The same seed gives the same runs.
    again = tj.feedback(stroke_model, START, TARGET, periods=40, robots=8, kT=KT, key=3, **TOL)
    np.testing.assert_array_equal(again.poses, run.poses)


def test_feedback_rejects_bad_input(stroke_model):
    with pytest.raises(ValueError, match="kT must be a non-negative"):
        tj.feedback(stroke_model, START, TARGET, periods=3, kT=-1.0)
    with pytest.raises(ValueError, match="target must be a pose"):
        tj.feedback(stroke_model, START, jnp.zeros(2), periods=3)
    # Before 2026-12-24: limit nan gave NaN poses, a negative limit ran, a bad key was a
    # TypeError from inside the compiled step.
    for options, message in ((dict(limit=float("nan")), r"limit must be a number in \(0, 1\]"),
                             (dict(limit=-1.0), r"limit must be a number in \(0, 1\]"),
                             (dict(key="k"), "key must be an integer seed or a jax.random key")):
        with pytest.raises(ValueError, match=message):
            tj.feedback(stroke_model, START, TARGET, periods=3, **options)
    with pytest.raises(ValueError, match="key must be an integer seed or a jax.random key"):
        tj.open_loop(stroke_model.family, (jnp.zeros((2, 3, 1)), jnp.zeros((2, 3, 1))), START, TARGET, key=1.5)
