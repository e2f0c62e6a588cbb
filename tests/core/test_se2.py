"""Rigid motions of the plane (`_core/_se2.py`): the group laws against an independent
computation with 3x3 homogeneous matrices, the exponential and logarithm, powers, and
shape errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._core._se2 import exp, log


def matrix(g):
    """The homogeneous matrix of `g = (x, y, theta)`."""
    x, y, t = g
    return np.array([[np.cos(t), -np.sin(t), x], [np.sin(t), np.cos(t), y], [0.0, 0.0, 1.0]])


def motion(m):
    return np.array([m[0, 2], m[1, 2], np.arctan2(m[1, 0], m[0, 0])])


def test_group_laws_agree_with_homogeneous_matrices(rng):
    g1, g2 = rng.normal(size=3), rng.normal(size=3)
    g1[2], g2[2] = 0.7, -1.1  # angles inside (-pi, pi]: arctan2 gives them back
    np.testing.assert_allclose(np.asarray(tj.compose_motions(g1, g2)), motion(matrix(g1) @ matrix(g2)), atol=1e-15)
    np.testing.assert_allclose(np.asarray(tj.inverse_motion(g1)), motion(np.linalg.inv(matrix(g1))), atol=1e-15)
    for n in (0, 1, 3, -2):
        want = motion(np.linalg.matrix_power(matrix(g1), n)) if n >= 0 else \
            motion(np.linalg.matrix_power(np.linalg.inv(matrix(g1)), -n))
        got = np.array(tj.power_motion(g1, n))
        got[2] = np.arctan2(np.sin(got[2]), np.cos(got[2]))
        np.testing.assert_allclose(got, want, atol=1e-14)
    # exp and log are inverse to each other, including near theta = 0.
    for xi in (np.array([0.3, -0.2, 1.3]), np.array([0.3, -0.2, 1e-12]), np.array([0.3, -0.2, 0.0])):
        np.testing.assert_allclose(np.asarray(log(exp(jnp.asarray(xi)))), xi, atol=1e-15)


@pytest.mark.parametrize("call", [
    lambda bad, ok: tj.compose_motions(bad, ok), lambda bad, ok: tj.compose_motions(ok, bad),
    lambda bad, ok: tj.inverse_motion(bad), lambda bad, ok: tj.power_motion(bad, 2),
    lambda bad, ok: tj.mean_motion_from_net(bad)])
def test_a_wrong_shape_is_a_value_error(call):
    with pytest.raises(ValueError, match=r"must have shape \(\.\.\., 3\) \(x, y, theta\), got \(4, 2\)"):
        call(jnp.ones((4, 2)), jnp.ones(3))


def test_the_public_motions_take_lists_and_refuse_non_finite_or_unbroadcastable_ones():
    # Before 2026-12-25 a list was a TracerArrayConversionError from inside the jitted
    # function, a NaN motion gave NaN, and two batches that do not broadcast a TypeError.
    g, h = [0.1, -0.2, 0.3], [0.05, 0.02, -1.0]
    np.testing.assert_array_equal(np.asarray(tj.compose_motions(g, h)),
                                  np.asarray(tj.compose_motions(jnp.asarray(g), jnp.asarray(h))))
    np.testing.assert_allclose(np.asarray(tj.compose_motions(g, tj.inverse_motion(g))), 0.0, atol=1e-16)
    np.testing.assert_allclose(np.asarray(tj.power_motion(g, 3)),
                               np.asarray(tj.compose_motions(tj.compose_motions(g, g), g)), atol=1e-15)
    with pytest.raises(ValueError, match=r"^compose_motions: g2 must be finite, got \[nan, 0.0, 0.0\]"):
        tj.compose_motions(g, [np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^power_motion: n must be real, got dtype <U1"):
        tj.power_motion(g, "2")
    with pytest.raises(ValueError, match=r"^power_motion: n must be finite"):
        tj.power_motion(g, np.nan)
    with pytest.raises(ValueError, match=r"^compose_motions: batch shapes do not broadcast: g1 \(2, 3\), g2 \(3, 3\)"):
        tj.compose_motions(np.zeros((2, 3)), np.zeros((3, 3)))
    # Under jit and grad the public functions are the jitted ones, traced through.
    x = jnp.asarray(g)
    np.testing.assert_allclose(np.asarray(jax.jit(tj.compose_motions)(x, x)), np.asarray(tj.compose_motions(g, g)),
                               rtol=1e-15)
    assert np.isfinite(np.asarray(jax.grad(lambda y: tj.compose_motions(y, y)[0])(x))).all()


def test_mean_motion_at_rest_and_rotating_in_place():
    # A rigid gait does not move: its mean motion is the identity, straight (radius inf)
    # with curvature 0 (0/0 was NaN before 2026-12-25); a rotation without translation
    # turns on the spot: curvature +-inf, radius 0.
    rest = tj.mean_motion(tj.Gait((1.0, 1.0, 1.0), np.zeros((3, 2)), np.zeros((3, 2))), tj.Robot(0.1))
    assert float(rest.speed) == 0.0 and float(rest.curvature) == 0.0 and float(rest.radius) == np.inf
    spin = tj.mean_motion_from_net([0.0, 0.0, -0.2])
    assert float(spin.curvature) == -np.inf and float(spin.radius) == 0.0
    moving = tj.mean_motion_from_net([0.1, 0.0, 0.2])
    np.testing.assert_allclose(float(moving.curvature) * float(moving.radius), 1.0, rtol=1e-14)
