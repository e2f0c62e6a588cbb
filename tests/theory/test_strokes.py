"""Closed-form optimal strokes (`_theory/_strokes.py`) against the full simulation."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

from helpers import padded


@pytest.mark.parametrize("mean", [(1.0, 1.0, 1.0), (1.0, 1.25, 0.9)])
def test_optimal_stroke_beats_10000_random_gaits(mean):
    robot = tj.Robot(0.1, "rpy")
    opt = tj.optimal_stroke(mean, robot, "speed", amplitude=5e-3)
    sim_opt = tj.period_summary(padded(opt.gait), robot)
    np.testing.assert_allclose(sim_opt.speed_per_power, opt.value, rtol=5e-3)
    rng = np.random.default_rng(1)
    n, h = 10_000, 3
    c, s = rng.normal(size=(n, 3, h)), rng.normal(size=(n, 3, h))
    raw = tj.Gait(np.broadcast_to(mean, (n, 3)), c, s)
    # Same mean power as the optimum (the theory's power is exact at this amplitude to 1e-3).
    # The theory's power is a quadratic form: evaluated on the raw gaits shrunk by `a` (small
    # enough to be valid gaits, which the theory checks), it is `a^2` times the raw one.
    # (One connection for the common mean shape, as the theory would compute for each gait.)
    conn = tj.connection(jnp.asarray(mean), robot)
    a = 1e-3
    small = tj.small_amplitude(raw * a, robot, conn, validate=False).mean_power
    scale = a * np.sqrt(float(opt.mean_power) / np.asarray(small))
    gaits = tj.Gait(raw.mean, c * scale[:, None, None], s * scale[:, None, None])
    sim = tj.period_summary(gaits, robot)
    np.testing.assert_allclose(sim.mean_power, float(sim_opt.mean_power), rtol=2e-2)
    assert float(sim_opt.mean.speed) > np.asarray(sim.mean.speed).max()


def test_optimal_rotation_and_zero_rotation_strokes():
    robot = tj.Robot(0.1, "rpy")
    mean = (1.0, 1.25, 0.9)
    speed = tj.optimal_stroke(mean, robot, "speed")
    zero = tj.optimal_stroke(mean, robot, "speed-zero-rotation")
    rot = tj.optimal_stroke(mean, robot, "rotation")
    pure = tj.optimal_stroke(mean, robot, "pure-rotation")
    assert float(zero.value) <= float(speed.value) and float(pure.value) <= float(rot.value)
    assert abs(float(zero.twist[2])) < 1e-12 * float(jnp.linalg.norm(zero.twist[:2]))
    assert float(jnp.linalg.norm(pure.twist[:2])) < 1e-12 * abs(float(pure.twist[2]))
    # Simulated at amplitude 0.005 they realise the predicted ratios.
    for o in (speed, zero):
        np.testing.assert_allclose(tj.period_summary(padded(o.gait), robot).speed_per_power, o.value, rtol=5e-3)
    for o in (rot, pure):
        ps = tj.period_summary(padded(o.gait), robot)
        np.testing.assert_allclose(abs(ps.mean.omega) / ps.mean_power, o.value, rtol=5e-3)


def test_direction_is_a_body_frame_angle_as_in_the_optimiser():
    """`direction` is the angle (radians, counter-clockwise from the body x-axis) of
    `Problem("speed-along", direction=...)`: on the equilateral ring every angle is optimal,
    so the returned stroke swims along exactly that angle at the ring's efficiency."""
    robot = tj.Robot(0.1, "rpy")
    best = tj.optimal_stroke((1.0, 1.0, 1.0), robot, "speed")
    for angle in (0.3, 2.0, -1.2):
        st = tj.optimal_stroke((1.0, 1.0, 1.0), robot, "speed", direction=angle)
        np.testing.assert_allclose(np.arctan2(st.twist[1], st.twist[0]), angle, atol=1e-9)
        np.testing.assert_allclose(st.value, best.value, rtol=1e-9)
    with pytest.raises(ValueError, match="angle in radians"):
        tj.optimal_stroke((1.0, 1.0, 1.0), robot, "speed", direction=(1.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        tj.optimal_stroke((1.0, 1.0, 1.0), robot, "speed", direction=float("nan"))
