"""The float64 policy (`trijax/_precision.py`): entry points refuse to compute in float32."""

import jax
import pytest

import trijax as tj


def test_entry_points_refuse_float32_after_x64_is_switched_off():
    gait, robot = tj.generic_gait(0.1), tj.Robot(0.1)
    calls = (lambda: tj.net_motion(gait, robot), lambda: tj.period_summary(gait, robot),
             lambda: tj.simulate(gait, robot), lambda: tj.small_amplitude(gait, robot),
             lambda: tj.paper_surrogate(gait, robot), lambda: tj.Gait((1, 1, 1), [[0.1], [0], [0]]))
    jax.config.update("jax_enable_x64", False)
    try:
        for call in calls:
            with pytest.raises(RuntimeError, match="trijax needs float64"):
                call()
    finally:
        jax.config.update("jax_enable_x64", True)
    assert tj.net_motion(gait, robot).dtype == jax.numpy.float64
