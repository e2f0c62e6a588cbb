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


def test_a_large_concrete_batch_split_over_host_threads(gaits, monkeypatch):
    """Two parts of 1024-odd gaits on two host threads (`_core/_streams.py`), the batch in
    two axes: every gait's gradient is its gradient in a batch of its own (here the first
    `COUNT` rows, evaluated alone), the value is the sum of the map's values, and an invalid
    gait of the second part is named by its batch index."""
    from trijax._core import _streams, _summed

    monkeypatch.setenv("TRIJAX_STREAMS", "2")
    rows = 2 * _streams.MIN_ROWS_PER_STREAM + 10
    rng = np.random.default_rng(4)
    big = tj.Gait(np.ones((rows, 3)), rng.normal(size=(rows, 3, 2)), rng.normal(size=(rows, 3, 2))).with_amplitude(0.15)
    big = tj.Gait(*(np.concatenate([np.asarray(getattr(gaits, k)), np.asarray(getattr(big, k))[COUNT:]])
                    for k in ("mean", "cos", "sin")))
    shaped = jax.tree_util.tree_map(lambda x: x.reshape((2, rows // 2) + x.shape[1:]), big)
    calls = []
    monkeypatch.setattr(_summed, "split_rows", lambda *a, **k: calls.append(k["parts"]) or _streams.split_rows(*a, **k))
    value, grad = tj.value_and_grad_of_sum(efficiency, shaped, ROBOT)
    assert calls == [2] and grad.cos.shape == (2, rows // 2, 3, 2)
    _, alone = tj.value_and_grad_of_sum(efficiency, gaits, ROBOT)  # the first COUNT rows
    for name in ("mean", "cos", "sin"):
        got = np.asarray(getattr(grad, name)).reshape((rows,) + np.shape(getattr(gaits, name))[1:])[:COUNT]
        want = np.asarray(getattr(alone, name))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    direct = np.asarray(efficiency(tj.period_summary(big, ROBOT, refine=False)))
    assert float(value) == pytest.approx(float(np.sum(direct)), rel=1e-12)
    bad = np.array(shaped.cos)
    bad[1, 1000, 2, 0] = 0.9  # side m of gait [1, 1000] (row 2033, in the second part) dips below 2R
    bad = tj.Gait(shaped.mean, bad, shaped.sin)
    with pytest.raises(ValueError, match=r"gait\[1, 1000\]"):
        tj.value_and_grad_of_sum(efficiency, bad, ROBOT, validate=False)
    nan_value, _ = tj.value_and_grad_of_sum(efficiency, bad, ROBOT, validate=False, check=False)
    assert np.isnan(float(nan_value))
