"""Rigid motions of the plane (`_core/_se2.py`): the group laws against an independent
computation with 3x3 homogeneous matrices, the exponential and logarithm, powers, and
shape errors."""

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
