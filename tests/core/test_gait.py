"""The `Gait` pytree (`_core/_gait.py`): arithmetic on the oscillation, broadcasting, rescaling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

TAU = np.linspace(0.0, 2 * np.pi, 97)


def test_superposition_and_scaling_act_on_the_oscillation():
    a, b = tj.generic_gait(0.1), tj.isosceles_gait(0.05)
    mean = np.asarray(a.mean)
    # Sides of a sum are the mean plus both deviations (b has one harmonic, a two).
    np.testing.assert_allclose(np.asarray((a + b).sides(TAU)),
                               np.asarray(a.sides(TAU)) + np.asarray(b.sides(TAU)) - mean, atol=1e-15)
    np.testing.assert_allclose(np.asarray((2.5 * a).sides(TAU)) - mean,
                               2.5 * (np.asarray(a.sides(TAU)) - mean), atol=1e-15)
    np.testing.assert_allclose(np.asarray((a - a).sides(TAU)), np.broadcast_to(mean, (97, 3)), atol=1e-16)
    # A one-harmonic gait negated is the same loop half a period later.
    np.testing.assert_allclose(np.asarray((-b).sides(TAU)), np.asarray(b.sides(TAU + np.pi)), atol=1e-15)
    with pytest.raises(ValueError, match="means differ"):
        a + tj.Gait((1.0, 1.0, 1.2), a.cos, a.sin)


def test_scaling_a_gait_scales_the_second_order_motion_quadratically():
    # The small-amplitude motion is bilinear in the oscillation: exactly f^2; the full map
    # agrees to O(eps) relative.
    robot = tj.Robot(0.1, "rpy")
    g = tj.generic_gait(0.01)
    th1, th3 = tj.small_amplitude(g, robot), tj.small_amplitude(3.0 * g, robot)
    np.testing.assert_allclose(np.asarray(th3.twist), 9.0 * np.asarray(th1.twist), rtol=1e-12)
    n1, n3 = np.asarray(tj.net_motion(g, robot)), np.asarray(tj.net_motion(3 * g, robot))
    np.testing.assert_allclose(n3, 9.0 * n1, rtol=0.1)
    # A batch of factors scales a batch.
    f = jnp.asarray([0.5, 1.0, 2.0])
    batch = f * g
    assert batch.batch_shape == (3,)
    np.testing.assert_allclose(np.asarray(batch.amplitude()), 0.01 * np.asarray(f), rtol=1e-12)


def test_one_mean_broadcasts_over_a_batch_of_oscillations():
    rng = np.random.default_rng(0)
    cos, sin = 0.03 * rng.normal(size=(4, 3, 2)), 0.03 * rng.normal(size=(4, 3, 2))
    batch = tj.Gait((1.0, 1.1, 0.9), cos, sin)
    assert batch.mean.shape == (4, 3)
    robot = tj.Robot(0.1)
    net = np.asarray(tj.net_motion(batch, robot))
    for i in range(4):
        one = tj.Gait((1.0, 1.1, 0.9), cos[i], sin[i])
        np.testing.assert_allclose(net[i], np.asarray(tj.net_motion(one, robot)), rtol=1e-13, atol=1e-18)
    with pytest.raises(ValueError, match="do not broadcast"):
        tj.Gait(np.ones((2, 3)), cos, sin)


def test_with_amplitude_and_with_harmonics():
    g = tj.generic_gait(0.1)
    assert abs(float(g.amplitude()) - 0.1) < 1e-15  # the documented peak is the measured one
    eps = jnp.asarray([0.02, 0.2])
    scaled = g.with_amplitude(eps)
    np.testing.assert_allclose(np.asarray(scaled.amplitude()), np.asarray(eps), rtol=1e-13)
    padded = g.with_harmonics(5)
    assert padded.harmonics == 5
    np.testing.assert_allclose(np.asarray(padded.sides(TAU)), np.asarray(g.sides(TAU)), atol=1e-15)
    np.testing.assert_allclose(np.asarray(tj.net_motion(padded, tj.Robot(0.1))),
                               np.asarray(tj.net_motion(g, tj.Robot(0.1))), rtol=1e-11)
    with pytest.raises(ValueError):
        g.with_harmonics(1)
    jax.grad(lambda e: tj.net_motion(g.with_amplitude(e), tj.Robot(0.1))[0])(0.1)  # differentiable


def test_stack_gaits_needs_a_sequence():
    # One gait in place of a list was a TypeError ("'Gait' object is not iterable").
    g = tj.generic_gait(0.1)
    with pytest.raises(ValueError, match="^stack_gaits needs a sequence of trijax.Gait \\(a list\\), got one Gait"):
        tj.stack_gaits(g)
    assert tj.stack_gaits((g, g)).batch_shape == (2,)
