"""Run-time guards of the per-period map (`_core/_period.py`): every output of an invalid
gait raises or is NaN, the others are untouched; the eager kernel has no host callback."""

import jax
import numpy as np
import pytest

import trijax as tj
from helpers import jax_events
from trijax._core._guard import kernel_mode, mode_for
from trijax._core._period import _evaluate, _net

ROBOT = tj.Robot(0.1)


def batch_with_bad_row():
    good = tj.generic_gait(0.1)
    flat = tj.Gait((1.0, 1.0, 1.0), np.array([[0.9, 0.0], [0.0, 0.0], [0.0, 0.0]]))  # k + ... < margin
    touching = tj.Gait((1.0, 1.0, 1.0), np.array([[0.85, 0.0], [0.0, 0.0], [0.0, 0.0]]))  # k reaches 0.15 < 2R
    return tj.stack_gaits([good, good * 0.5, flat, touching]), good


def test_eager_check_names_the_row_side_and_time():
    batch, _ = batch_with_bad_row()
    with pytest.raises(ValueError, match=r"^gait\[2\]: spheres overlap: side k .* near tau"):
        tj.net_motion(batch, ROBOT, validate=False)
    with pytest.raises(ValueError, match=r"^gait\[2\]"):
        tj.period_summary(batch, ROBOT, validate=False)


def test_traced_check_raises_for_every_output():
    batch, _ = batch_with_bad_row()
    for field in ("net", "mean_power", "mean_angle", "error"):
        with pytest.raises(jax.errors.JaxRuntimeError, match="invalid gait"):
            jax.block_until_ready(jax.jit(lambda g: getattr(tj.period_summary(g, ROBOT), field))(batch))


def test_derivatives_of_an_invalid_gait_raise_also_where_they_skip_the_value():
    # The gradient of a linear function of an output does not need the output's value, nor
    # forward mode its tangent's; both must still run the check (once they did not: the
    # gradient of `sum(net)` came out finite for an overlapping gait, zero in its row).
    batch, _ = batch_with_bad_row()

    def linear(c):  # every output field at once, linearly
        s = tj.period_summary(tj.Gait(batch.mean, c, batch.sin), ROBOT)
        return sum(jax.numpy.sum(x) for x in (s.net, s.mean_power, s.mean_angle))

    with pytest.raises(jax.errors.JaxRuntimeError, match=r"invalid gait: gait\[2\]: spheres overlap"):
        jax.block_until_ready(jax.jit(jax.grad(linear))(batch.cos))
    with pytest.raises(jax.errors.JaxRuntimeError, match=r"invalid gait: gait\[2\]"):
        jax.block_until_ready(jax.jit(lambda c, t: jax.jvp(linear, (c,), (t,))[1])(batch.cos, np.ones_like(batch.cos)))
    # For valid gaits the check leaves the derivative as it is: unchecked, the same numbers
    # (to the rounding of another program: tests/conftest.py).
    good = tj.Gait(batch.mean[:2], batch.cos[:2], batch.sin[:2])
    grads = [jax.jit(jax.grad(lambda c, check=check: jax.numpy.sum(
        tj.net_motion(tj.Gait(good.mean, c, good.sin), ROBOT, check=check))))(good.cos) for check in (True, False)]
    np.testing.assert_allclose(np.asarray(grads[0]), np.asarray(grads[1]), rtol=1e-13, atol=1e-16)
    assert np.isfinite(np.asarray(grads[0])).all() and np.abs(np.asarray(grads[0])).max() > 0


def test_unchecked_gives_nan_in_every_output_of_the_bad_rows_only():
    batch, good = batch_with_bad_row()
    s = tj.period_summary(batch, ROBOT, check=False, validate=False)
    for x in (s.net, s.mean_power, s.mean_angle, s.error, s.mean.speed, s.mean.omega, s.velocity_mean_axes):
        x = np.asarray(x)
        assert np.isnan(x[2:]).all() and np.isfinite(x[:2]).all()
    # The good rows are the good gait's numbers, to the rounding of a program of another
    # shape (tests/conftest.py).
    np.testing.assert_allclose(np.asarray(s.net[0]), np.asarray(tj.net_motion(good, ROBOT)), rtol=1e-13, atol=1e-17)
    # `check=True` eagerly runs the same compiled program (`_guard.kernel_mode`) and raises
    # on the host from its diagnosis: nothing is traced again.
    with jax_events() as events:
        with pytest.raises(ValueError, match=r"gait\[2\]"):
            tj.period_summary(batch, ROBOT, validate=False)
    assert not [name for event, name in events if event.endswith("jaxpr_trace_duration")], events


def test_eager_kernel_has_no_host_callback():
    # JAX does not persist compiled programs with host callbacks; the eager path must not
    # need one (the traced path does: there the error must surface inside the caller's jit).
    g = tj.generic_gait(0.1)
    assert kernel_mode(mode_for(True, g, ROBOT)) == kernel_mode(mode_for(False, g, ROBOT)) == "nan"
    eager = _evaluate.lower(g, ROBOT, 96, "nan", _net).as_text()
    traced = _evaluate.lower(g, ROBOT, 96, "raise", _net).as_text()
    assert "callback" not in eager and "callback" in traced
