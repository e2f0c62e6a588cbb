"""Run-time checks of the integrator (`_core/_integrate.py`) under `jit`: an invalid gait
raises before the solve, or gives NaN in its own row only."""

import jax
import numpy as np
import pytest

import trijax as tj

ROBOT = tj.Robot(0.1)
NOT_A_TRIANGLE = tj.Gait((1.0, 1.0, 1.0), np.array([[0.9, 0.0], [0.0, 0.0], [0.0, 0.0]]))


def test_invalid_gait_raises_under_jit_naming_simulate():
    # The message names the side and the time (the node where the sides were checked).
    with pytest.raises(jax.errors.JaxRuntimeError, match=r"invalid gait for simulate: gait: spheres overlap: side k "
                                                          r"\(spheres 1-3\) reaches 0\.1 < 2R = 0\.2 at tau = 3\.1416"):
        jax.jit(lambda g: tj.simulate(g, ROBOT).poses)(NOT_A_TRIANGLE)
    # Eagerly, the certified validation speaks first.
    with pytest.raises(ValueError, match=r"^gait: spheres overlap"):
        tj.simulate(NOT_A_TRIANGLE, ROBOT)


def test_unchecked_batch_gives_nan_only_in_the_invalid_row():
    good = tj.generic_gait(0.1)
    batch = tj.stack_gaits([good, NOT_A_TRIANGLE, good])
    traj = tj.simulate_batch(batch, ROBOT, check=False, validate=False, samples_per_period=16)
    poses = np.asarray(traj.poses)
    assert np.isnan(poses[1]).all() and np.isnan(np.asarray(traj.spheres)[1]).all()
    assert np.isnan(np.asarray(traj.sides)[1]).all() and np.isfinite(np.asarray(traj.sides)[[0, 2]]).all()
    np.testing.assert_allclose(poses[0, -1], np.asarray(tj.net_motion(good, ROBOT)), atol=1e-9)
    np.testing.assert_array_equal(poses[0], poses[2])
