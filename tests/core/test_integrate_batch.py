"""`tj.simulate_batch`: a batch of gaits integrated as one system, as vmap over simulate."""

import jax
import numpy as np
import pytest

import trijax as tj

from helpers import BATCH_PERIODS as PERIODS, BATCH_SAMPLES as SAMPLES, batch_gaits, vmapped_simulate


@pytest.fixture(scope="module")
def gaits():
    return batch_gaits()


def test_batch_equals_vmap_and_the_per_period_map(gaits):
    robot = tj.Robot(0.1, "rpy")
    batch = tj.simulate_batch(gaits, robot, PERIODS, samples_per_period=SAMPLES)
    one = vmapped_simulate(gaits, robot)
    for field in ("times", "centroid", "theta", "spheres", "sides"):
        assert getattr(batch, field).shape == getattr(one, field).shape, field
    np.testing.assert_array_equal(batch.times, one.times)
    np.testing.assert_array_equal(batch.sides, one.sides)
    np.testing.assert_allclose(batch.poses, one.poses, rtol=1e-9, atol=1e-11)
    # One period is the per-period map, two its square.
    net = tj.net_motion(gaits, robot)
    np.testing.assert_allclose(batch.poses[:, SAMPLES], net, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(batch.poses[:, 2 * SAMPLES], tj.compose_motions(net, net), rtol=1e-9, atol=1e-12)
    # All gaits share one step sequence, about as fine as the hardest gait's own.
    assert np.all(batch.steps == batch.steps[0]) and batch.steps[0] >= 0.9 * np.max(one.steps)
    # compose=True: one period integrated, the rest from the exact per-period map.
    composed = tj.simulate_batch(gaits, robot, PERIODS, samples_per_period=SAMPLES, compose=True)
    np.testing.assert_allclose(composed.poses, batch.poses, rtol=1e-9, atol=1e-11)


def test_batch_initial_poses_and_errors(gaits):
    # The configuration above (tolerances are not static: no second compilation).
    robot = tj.Robot(0.1, "rpy")
    start = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5], [0.3, 0.1, -1.0], [0.0, 1.0, 3.0]])
    batch = tj.simulate_batch(gaits, robot, PERIODS, samples_per_period=SAMPLES, initial_pose=start, rtol=1e-9)
    net = np.asarray(tj.net_motion(gaits, robot))
    np.testing.assert_allclose(batch.poses[:, 0], start)
    np.testing.assert_allclose(batch.poses[:, SAMPLES], tj.compose_motions(start, net), rtol=1e-8, atol=1e-10)
    with pytest.raises(ValueError, match="batch of gaits"):
        tj.simulate_batch(tj.generic_gait(0.1), robot)
    with pytest.raises(ValueError, match="initial_pose"):
        tj.simulate_batch(gaits, robot, initial_pose=np.zeros((3, 3)))
    bad = tj.Gait(np.ones(3), 0.85 * np.eye(3)[:, :2], np.zeros((3, 2)))
    good = jax.tree_util.tree_map(lambda x: x[0], gaits)
    with pytest.raises(ValueError, match=r"gait\[1\]"):
        tj.simulate_batch(tj.stack_gaits([good, bad]), robot)
