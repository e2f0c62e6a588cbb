"""The planner reaches a reachable target and is no worse than the baseline in energy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._nav._plan import _optimise

TOL = dict(tol_position=1e-5, tol_angle=1e-4)


@pytest.fixture(scope="module")
def planned(family, library, stroke_model):
    # The first target of experiments/navigation.py and of the command-line test, with their
    # starts and steps: one compiled plan program for all three (the session's cache).
    start, target = jnp.zeros(3), jnp.array([0.002, 0.001, 0.3])
    base = tj.baseline(library, start, target)
    p = tj.plan(family, start, target, base.periods, starts=3, steps=60, init=(base,), stroke_model=stroke_model,
                **TOL)
    return start, target, base, p


def test_plan_reaches_target_and_beats_baseline(planned, family):
    start, target, base, p = planned
    assert p.reached
    # Reached on the full model: the chain of the returned gaits, recomputed.
    end = tj.chain(family, p.sequence.cos, p.sequence.sin, start).end
    assert float(jnp.hypot(end[0] - target[0], end[1] - target[1])) <= TOL["tol_position"]
    assert abs(float(end[2] - target[2])) <= TOL["tol_angle"]
    # The baseline is one of the starts: the plan never spends more (same duration).
    assert float(p.energy) <= float(base.energy) * (1 + 1e-9)
    assert p.duration == pytest.approx(base.duration)
    assert float(jnp.max(family.relative_amplitude(p.sequence.cos, p.sequence.sin))) < 1


def test_new_target_does_not_recompile(planned, family, stroke_model):
    start, _, base, _ = planned
    size = _optimise._cache_size()
    p = tj.plan(family, start, jnp.array([0.0008, -0.0006, -0.04]), base.periods, starts=3, steps=60,
                stroke_model=stroke_model, tol_position=2e-5, tol_angle=2e-4)
    assert _optimise._cache_size() == size
    assert p.reached


@pytest.mark.parametrize("target", [(0.0008, -0.0006, -0.9), (0.0025, 0.0, 0.0)])
def test_plan_from_the_fitted_baseline(planned, family, library, stroke_model, target):
    """The baseline fitted into the plan's periods (the same 24-period program) is among the
    starts, and the plan reaches the target spending no more than it: for a large turn
    (the turns sped up), and straight ahead (two periods of the fastest primitive and idle
    ones), where the optimiser's descent from the baseline ends above the baseline itself
    (0.151 against 0.150), so that the plan returns the baseline as given."""
    start, _, base, _ = planned
    target = jnp.asarray(target)
    fitted = tj.baseline(library, start, target, periods=base.periods)
    p = tj.plan(family, start, target, base.periods, starts=3, steps=60, init=(fitted,), stroke_model=stroke_model,
                **TOL)
    assert p.reached
    assert float(p.energy) <= float(fitted.energy) * (1 + 1e-12)
    if p.as_given:
        np.testing.assert_array_equal(p.sequence.cos, fitted.cos)
        np.testing.assert_allclose(p.sequence.chain.end, target, rtol=0, atol=1e-5)


def test_plan_rejects_bad_input(family, stroke_model):
    with pytest.raises(ValueError, match="target must be a pose"):
        tj.plan(family, jnp.zeros(3), jnp.zeros(4), 3, stroke_model=stroke_model)
    with pytest.raises(ValueError, match="target must be finite"):
        tj.plan(family, jnp.zeros(3), jnp.array([np.nan, 0.0, 0.0]), 3, stroke_model=stroke_model)
    with pytest.raises(ValueError, match="periods must be a positive integer"):
        tj.plan(family, jnp.zeros(3), jnp.zeros(3), 0, stroke_model=stroke_model)
    # Before 2026-12-24: init_scale nan gave NaN starts and a NaN plan, a negative polish or
    # penalty ran, and a key of the wrong type was a TypeError from inside the descent.
    for options, message in ((dict(init_scale=float("nan")), "init_scale must be a non-negative number"),
                             (dict(polish=-1), "polish must be a non-negative integer"),
                             (dict(mu=(-1.0, 1.0)), "mu must be two positive numbers"),
                             (dict(mu=(float("nan"), 1.0)), "mu must be two positive numbers"),
                             (dict(key="k"), "key must be an integer seed or a jax.random key")):
        with pytest.raises(ValueError, match=message):
            tj.plan(family, jnp.zeros(3), jnp.zeros(3), 3, stroke_model=stroke_model, **options)
    with pytest.raises(ValueError, match="periods must be a non-empty sequence of positive integers"):
        tj.plan_fewest(family, jnp.zeros(3), jnp.zeros(3), [])  # it returned (None, {})


def test_arc_start_takes_poses_as_tuples(stroke_model):
    # Poses are `(x, y, theta)`: a tuple was a pytree of three scalars to the jitted SE(2)
    # functions, a TracerArrayConversionError before 2026-12-24.
    by_tuple = tj.arc_start(stroke_model, (0.0, 0.0, 0.0), (0.01, 0.002, 0.3), 4)
    by_array = tj.arc_start(stroke_model, jnp.zeros(3), jnp.array([0.01, 0.002, 0.3]), 4)
    for a, b in zip(by_tuple, by_array):
        assert a.shape == (4, 3, stroke_model.family.harmonics)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for args, message in (((stroke_model, (0.0, 0.0, 0.0), (0.01, 0.0, 0.0), 0), "periods must be a positive integer"),
                          (("model", (0.0, 0.0, 0.0), (0.01, 0.0, 0.0), 4), "arc_start needs a trijax.StrokeModel"),
                          ((stroke_model, (0.0, 0.0, 0.0), (np.nan, 0.0, 0.0), 4), r"^target must be finite")):
        with pytest.raises(ValueError, match=message):
            tj.arc_start(*args)
    with pytest.raises(ValueError, match="baseline needs a trijax.Library"):
        tj.baseline("library", (0.0, 0.0, 0.0), (0.01, 0.0, 0.0))


def test_the_descent_holds_no_host_callback(family):
    # JAX's persistent cache never keeps a program with a host callback: the planner's
    # descent holds none (its iterates lie in the family's certified box), where the
    # checked per-period map under `jit` holds one (the control).
    from trijax._nav._plan import _end

    raw = jnp.zeros((2, 3, 2, family.harmonics))
    descent = jax.jit(lambda r: _end(family, r, jnp.zeros(3))[0]).lower(raw).as_text()
    checked = jax.jit(lambda r: tj.period_summary(family.gait(*family.bounded(r)), family.robot,
                                                  validate=False, refine=False).net).lower(raw).as_text()
    assert "callback" not in descent and "callback" in checked
