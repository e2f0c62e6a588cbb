"""diffrax trajectories against the per-period quadrature; SE(2) composition; gradients."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

from helpers import MODELS, random_gait


@pytest.fixture(scope="module")
def gait():
    return random_gait(np.random.default_rng(13), harmonics=2, amplitude=0.2)


@pytest.mark.parametrize("model", MODELS)
def test_trajectory_agrees_with_net_motion(model, gait):
    robot = tj.Robot(0.1, model)
    net = tj.net_motion(gait, robot)
    traj = tj.simulate(gait, robot, periods=3, samples_per_period=32)
    poses = np.asarray(traj.poses)
    for n in (1, 2, 3):
        expected = np.asarray(tj.power_motion(net, n))
        assert np.abs(poses[32 * n] - expected).max() < 1e-9 * max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(np.asarray(traj.times)[[0, -1]], [0.0, 6 * np.pi], rtol=1e-15)
    # Spheres sit at the prescribed sides all along.
    sp = np.asarray(traj.spheres)
    sides = np.stack([np.linalg.norm(sp[:, 0] - sp[:, 2], axis=-1), np.linalg.norm(sp[:, 1] - sp[:, 0], axis=-1),
                      np.linalg.norm(sp[:, 2] - sp[:, 1], axis=-1)], -1)
    np.testing.assert_allclose(sides, np.asarray(gait.sides(traj.times)), rtol=1e-12)
    np.testing.assert_allclose(sp.mean(axis=1), np.asarray(traj.centroid), atol=1e-14)


def test_diffrax_converges_as_tolerances_tighten(gait):
    robot = tj.Robot(0.1, "rpy")
    net = np.asarray(tj.net_motion(gait, robot))
    errors, steps = [], []
    for tol in (1e-5, 1e-7, 1e-9, 1e-11):
        traj = tj.simulate(gait, robot, samples_per_period=4, rtol=tol, atol=tol * 1e-2)
        errors.append(np.abs(np.asarray(traj.poses[-1]) - net).max())
        steps.append(int(traj.steps))
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 1e-3 * errors[0]
    assert steps == sorted(steps)
    # A 5th-order solver converges too, just with more steps.
    t5 = tj.simulate(gait, robot, samples_per_period=4, rtol=1e-10, atol=1e-12, solver=diffrax.Tsit5())
    assert np.abs(np.asarray(t5.poses[-1]) - net).max() < 1e-8


def test_rotated_and_translated_start(gait):
    robot = tj.Robot(0.1, "oseen")
    base = tj.simulate(gait, robot, periods=2, samples_per_period=16)
    h = jnp.array([2.0, -1.5, 2.4])
    moved = tj.simulate(gait, robot, periods=2, samples_per_period=16, initial_pose=h)
    np.testing.assert_allclose(moved.poses, tj.compose_motions(h, base.poses), atol=1e-9)
    c, s = np.cos(2.4), np.sin(2.4)
    np.testing.assert_allclose(np.asarray(moved.spheres),
                               np.asarray(base.spheres) @ np.array([[c, s], [-s, c]]) + np.asarray(h[:2]), atol=1e-9)


def test_compose_equals_direct_integration(gait):
    robot = tj.Robot(0.1, "rpy")
    direct = tj.simulate(gait, robot, periods=4, samples_per_period=16)
    fast = tj.simulate(gait, robot, periods=4, samples_per_period=16, compose=True)
    np.testing.assert_allclose(fast.poses, direct.poses, atol=1e-10)
    np.testing.assert_allclose(fast.times, direct.times, rtol=1e-15)


def test_starting_phase_conjugates_the_period_map(gait):
    # Starting the same loop at tau = phi: G' = g(phi)^-1 G g(phi).
    robot = tj.Robot(0.1, "rpy")
    samples = 8
    traj = tj.simulate(gait, robot, samples_per_period=samples)
    phi = 2 * np.pi * 3 / samples
    g_phi = traj.poses[3]
    net = tj.net_motion(gait, robot)
    shifted = np.asarray(tj.net_motion(gait.shifted(phi), robot))
    expected = tj.compose_motions(tj.compose_motions(tj.inverse_motion(g_phi), net), g_phi)
    np.testing.assert_allclose(shifted, expected, atol=1e-11)


def test_centroid_visits_the_exact_circle_once_per_period(gait):
    robot = tj.Robot(0.1, "rpy")
    mm = tj.mean_motion(gait, robot)
    traj = tj.simulate(gait, robot, periods=50, samples_per_period=4, compose=True)
    starts = np.asarray(traj.centroid)[::4]
    dist = np.linalg.norm(starts - np.asarray(mm.centre), axis=-1)
    np.testing.assert_allclose(dist, float(mm.radius), rtol=1e-9)
    # ... and advances by the mean rotation per period around it.
    ang = np.unwrap(np.arctan2(*(starts - np.asarray(mm.centre)).T[::-1]))
    np.testing.assert_allclose(np.diff(ang), 2 * np.pi * float(mm.omega), rtol=1e-9)


@pytest.mark.parametrize("model", ["oseen-linear", "rpy"])
def test_gradient_through_simulate(model, gait):
    w = jnp.array([1.0, 0.5, -0.3])

    def objective(cos, radius):
        g = tj.Gait(gait.mean, cos, gait.sin)
        traj = tj.simulate(g, tj.Robot(radius, model), samples_per_period=2)
        return jnp.dot(w, traj.poses[-1])

    def via_quadrature(cos, radius):
        return jnp.dot(w, tj.net_motion(tj.Gait(gait.mean, cos, gait.sin), tj.Robot(radius, model)))

    radius = jnp.asarray(0.1)
    g_cos, g_r = jax.grad(objective, argnums=(0, 1))(gait.cos, radius)
    q_cos, q_r = jax.grad(via_quadrature, argnums=(0, 1))(gait.cos, radius)
    np.testing.assert_allclose(g_cos, q_cos, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(g_r, q_r, rtol=1e-7)
    h = 1e-5
    d = jnp.asarray(np.random.default_rng(1).normal(size=gait.cos.shape))
    fd = (objective(gait.cos + h * d, radius) - objective(gait.cos - h * d, radius)) / (2 * h)
    np.testing.assert_allclose(jnp.sum(g_cos * d), fd, rtol=1e-6)


def test_vmap_over_simulate():
    gaits = tj.stack_gaits([tj.generic_gait(0.1), tj.generic_gait(0.2).relabelled()])
    robot = tj.Robot(0.1, "rpy")
    ends = jax.vmap(lambda g: tj.simulate(g, robot, samples_per_period=2).poses[-1])(gaits)
    np.testing.assert_allclose(ends, tj.net_motion(gaits, robot), atol=1e-10)
