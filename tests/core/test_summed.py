"""`tj.value_and_grad_of_sum`: the chunk-by-chunk gradient of a sum over gaits."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._core._period import CHUNK

from helpers import jax_events

ROBOT = tj.Robot(0.1, "rpy")
COUNT = CHUNK + 3  # two chunks of 130 gaits, the second padded by one (weighted zero)


def efficiency(summary):
    """One number per gait, nonlinear in the net motion and the power."""
    return summary.speed_per_power


@pytest.fixture(scope="module")
def gaits():
    return tj.random_gaits(jax.random.key(3), COUNT, harmonics=2, eps=0.15, robot=ROBOT)


def test_equals_jax_grad_of_the_sum_and_finite_differences(gaits):
    value, grad = tj.value_and_grad_of_sum(efficiency, gaits, ROBOT)
    # jax.grad of the same sum, through the per-period map's own (rematerialised) chunks
    ref_value, ref_grad = jax.jit(jax.value_and_grad(
        lambda g: jnp.sum(efficiency(tj.period_summary(g, ROBOT, refine=False)))))(gaits)
    assert float(value) == pytest.approx(float(ref_value), rel=1e-13)
    for name in ("mean", "cos", "sin"):
        got, want = np.asarray(getattr(grad, name)), np.asarray(getattr(ref_grad, name))
        assert got.shape == np.shape(getattr(gaits, name))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    # A central difference along a random direction of every coefficient (the same program).
    rng = np.random.default_rng(1)
    d = jax.tree_util.tree_map(lambda x: jnp.asarray(rng.normal(size=np.shape(x))), gaits)
    h = 1e-6

    def at(t):
        return float(tj.value_and_grad_of_sum(
            efficiency, jax.tree_util.tree_map(lambda x, dx: x + t * dx, gaits, d), ROBOT, validate=False)[0])

    slope = sum(float(jnp.sum(getattr(grad, k) * getattr(d, k))) for k in ("mean", "cos", "sin"))
    with jax_events() as events:  # new numbers, the same program: not traced or compiled again
        fd = (at(h) - at(-h)) / (2 * h)
    assert not [name for _, name in events if "_summed" in name], events
    assert slope == pytest.approx(fd, rel=1e-6)
    # One gait alone is its row of the batch.
    one = jax.tree_util.tree_map(lambda x: x[7], gaits)
    v1, g1 = tj.value_and_grad_of_sum(efficiency, one, ROBOT)
    assert float(v1) == pytest.approx(float(efficiency(tj.period_summary(one, ROBOT, refine=False))), rel=1e-13)
    np.testing.assert_allclose(g1.cos, np.asarray(grad.cos)[7], rtol=0, atol=1e-12 * np.abs(grad.cos[7]).max())
    # Under jit (the run-time check then raises inside the program): the same numbers.
    jv, jg = jax.jit(lambda g: tj.value_and_grad_of_sum(efficiency, g, ROBOT))(gaits)
    assert float(jv) == pytest.approx(float(value), rel=1e-13)
    np.testing.assert_allclose(jg.sin, grad.sin, rtol=0, atol=1e-12 * np.abs(np.asarray(grad.sin)).max())


def test_refuses_an_invalid_gait_and_a_bad_function(gaits):
    bad = jax.tree_util.tree_map(np.array, gaits)
    bad.cos[200, 0, 0] = 0.9  # side k passes through contact (2R = 0.2) within the period
    bad = tj.Gait(bad.mean, bad.cos, bad.sin)
    with pytest.raises(ValueError, match=r"gait\[200\]"):  # certified (on the host, while the kernel runs)
        tj.value_and_grad_of_sum(efficiency, bad, ROBOT)
    with pytest.raises(ValueError, match=r"gait\[200\]"):  # the run-time check, same program as above
        tj.value_and_grad_of_sum(efficiency, bad, ROBOT, validate=False)
    value, grad = tj.value_and_grad_of_sum(efficiency, bad, ROBOT, validate=False, check=False)
    assert np.isnan(float(value))
    with pytest.raises(ValueError, match="one number per gait"):
        tj.value_and_grad_of_sum(lambda s: s.net, gaits, ROBOT, validate=False)
    with pytest.raises(ValueError, match="fn must be a function"):
        tj.value_and_grad_of_sum("speed", gaits, ROBOT)
