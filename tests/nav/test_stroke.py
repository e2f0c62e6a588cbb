"""The small-amplitude stroke for a wanted twist, against the theory and the full model."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from nav_common import ROBOT


def test_stroke_realises_the_wanted_twist(family, stroke_model):
    # Seven twists and a limit per twist: the shapes of build_library's call (one program).
    wanted = jnp.array([[2e-6, 0.0, 0.0], [0.0, 2e-6, 0.0], [0.0, 0.0, 1e-4], [1e-6, -1e-6, 3e-5],
                        [-1e-6, 0.0, 0.0], [0.0, 0.0, -3e-5], [5e-7, 5e-7, 1e-5]])
    cos, sin, scale = stroke_model.stroke(wanted, jnp.full((7, 1), 0.98))
    np.testing.assert_allclose(scale, 1.0)  # small enough to need no scaling
    gaits = family.gait(cos, sin)
    # The stroke's own small-amplitude theory (trijax.small_amplitude, about the member's
    # mean) gives the wanted twist: the fixed point of StrokeModel's iteration.
    theory = tj.small_amplitude(gaits, ROBOT).twist
    np.testing.assert_allclose(theory, wanted, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(wanted))))
    # The full model agrees at these small amplitudes (second order: to a few per cent).
    summ = tj.period_summary(gaits, ROBOT)
    got = jnp.concatenate([summ.mean.velocity, summ.mean.omega[:, None]], axis=1)
    for w, g in zip(np.asarray(wanted), np.asarray(got)):
        assert np.linalg.norm(g - w) < 0.03 * np.linalg.norm(w)
    # Theory power of the cheapest stroke equals the full model's to the same order.
    np.testing.assert_allclose(stroke_model.predict_power(cos, sin), summ.mean_power,
                               rtol=0.03)


def test_stroke_is_scaled_into_the_bound(family, stroke_model):
    limits = jnp.linspace(0.2, 0.8, 7)[:, None]
    cos, sin, scale = stroke_model.stroke(jnp.tile(jnp.array([1.0, 0.0, 0.0]), (7, 1)), limits)
    assert np.all((0 < scale) & (scale < 1))
    np.testing.assert_allclose(family.relative_amplitude(cos, sin), limits[:, 0], rtol=1e-9)


def test_match_motion_rejects_bad_target(family, stroke_model):
    cos, sin = jnp.full((3, 1), 0.01), jnp.zeros((3, 1))
    with pytest.raises(ValueError, match="finite per-period motion"):
        tj.match_motion(family, cos, sin, jnp.array([1.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="finite per-period motion"):
        tj.match_motion(family, cos, sin, jnp.zeros(2))
    # Before 2026-12-24: no iterations returned the start unchanged, a NaN tolerance ran.
    with pytest.raises(ValueError, match="iterations must be a positive integer, got 0"):
        tj.match_motion(family, cos, sin, jnp.array([1e-4, 0.0, 0.0]), iterations=0)
    with pytest.raises(ValueError, match="tol must be a positive number, got nan"):
        tj.match_motion(family, cos, sin, jnp.array([1e-4, 0.0, 0.0]), tol=float("nan"))
    with pytest.raises(ValueError, match="iterations must be a positive integer, got 0"):
        tj.straight_stroke(family, iterations=0)


def test_stroke_rejects_bad_input(stroke_model):
    # Before 2026-12-24: a NaN twist or limit gave a NaN stroke, a twist (2,) a TypeError.
    for args, message in (((jnp.zeros(2),), r"twist must have shape \(\.\.\., 3\)"),
                          ((jnp.array([np.nan, 0.0, 0.0]),), "twist must be finite"),
                          ((jnp.array([1e-6, 0.0, 0.0]), float("nan")), r"limit must be finite and in \(0, 1\]"),
                          ((jnp.array([1e-6, 0.0, 0.0]), 1.5), r"limit must be finite and in \(0, 1\]")):
        with pytest.raises(ValueError, match="^stroke: " + message):
            stroke_model.stroke(*args)


def test_the_descents_hold_no_host_callback(family):
    # As the planner's (test_plan.py): the Gauss-Newton matching and the straight-stroke
    # ascent evaluate members within the family's certified box, without a host callback.
    from trijax._nav._stroke import _motion_and_power, _net_of_raw

    raw = jnp.zeros((3, 2, family.harmonics))
    texts = [jax.jit(lambda r: _net_of_raw(family, r)).lower(raw).as_text(),
             jax.jit(lambda p: _motion_and_power(family, p)).lower(jnp.full(6, 0.5)).as_text()]
    assert all("callback" not in t for t in texts)
