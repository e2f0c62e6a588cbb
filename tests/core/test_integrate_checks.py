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


def test_too_few_solver_steps_is_a_value_error_eagerly():
    # diffrax's step budget, exhausted, was a JaxRuntimeError ("INTERNAL: CpuCallback
    # error") before 2026-12-25; under jit it still is (the error surfaces in the caller's
    # program). The same call with the default budget integrates.
    gait = tj.generic_gait(0.1)
    with pytest.raises(ValueError, match=r"^simulate: the integration needed more than max_steps = 3 solver steps"):
        tj.simulate(gait, ROBOT, max_steps=3)
    with pytest.raises(jax.errors.JaxRuntimeError, match="maximum number of solver steps"):
        jax.block_until_ready(jax.jit(lambda g: tj.simulate(g, ROBOT, max_steps=3).poses)(gait))
    assert np.isfinite(np.asarray(tj.simulate(gait, ROBOT, max_steps=64).poses)).all()


def test_unchecked_batch_gives_nan_only_in_the_invalid_row():
    good = tj.generic_gait(0.1)
    batch = tj.stack_gaits([good, NOT_A_TRIANGLE, good])
    traj = tj.simulate_batch(batch, ROBOT, check=False, validate=False, samples_per_period=16)
    poses = np.asarray(traj.poses)
    assert np.isnan(poses[1]).all() and np.isnan(np.asarray(traj.spheres)[1]).all()
    assert np.isnan(np.asarray(traj.sides)[1]).all() and np.isfinite(np.asarray(traj.sides)[[0, 2]]).all()
    np.testing.assert_allclose(poses[0, -1], np.asarray(tj.net_motion(good, ROBOT)), atol=1e-9)
    np.testing.assert_array_equal(poses[0], poses[2])
