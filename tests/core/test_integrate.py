"""diffrax trajectories against the per-period quadrature; SE(2) composition; gradients."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._core._integrate import _integrate, _integrate_one, _integrator

from helpers import BATCH_SAMPLES, HARMONICS, MODELS, batch_gaits, random_gait, vmapped_simulate


# Every test integrates one of a few configurations (a compiled kernel each, compiling is
# most of the cost): PERIODS x SAMPLES directly, COMPOSED periods with compose=True.
PERIODS, SAMPLES, COMPOSED = 4, 32, 50


@pytest.fixture(scope="module")
def gait():
    return random_gait(np.random.default_rng(13), harmonics=2, amplitude=0.2).with_harmonics(HARMONICS)


def direct(gait, robot, **kwargs):
    return tj.simulate(gait, robot, periods=PERIODS, samples_per_period=SAMPLES, **kwargs)


@pytest.mark.parametrize("model", MODELS)
def test_trajectory_agrees_with_net_motion(model, gait):
    robot = tj.Robot(0.1, model)
    net = tj.net_motion(gait, robot)
    traj = direct(gait, robot)
    # One gait, eagerly, runs the quickly compiled program (trijax/_compile.py), a batch the
    # optimised one (where XLA_FLAGS sets the options, as in this suite, the two are one).
    assert [_integrator(n) for n in (1, 2, 64)] == [_integrate_one, _integrate, _integrate]
    poses = np.asarray(traj.poses)
    for n in range(1, PERIODS + 1):
        expected = np.asarray(tj.power_motion(net, n))
        assert np.abs(poses[SAMPLES * n] - expected).max() < 1e-9 * max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(np.asarray(traj.times)[[0, -1]], [0.0, 2 * np.pi * PERIODS], rtol=1e-15)
    # The same loop started at tau = phase (`Gait.shifted`) moves by the conjugate of the
    # period's motion by the motion `h` over [0, phase]: h^-1 net h.
    for j in (5, 19):
        h = poses[j]
        shifted = np.asarray(tj.net_motion(gait.shifted(2 * np.pi * j / SAMPLES), robot))
        expected = np.asarray(tj.compose_motions(tj.compose_motions(tj.inverse_motion(h), net), h))
        assert np.abs(shifted - expected).max() < 1e-9 * np.abs(expected).max()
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
        # The first period of the shared configuration (the tolerances are not static): the
        # controller is causal, so its steps and end pose are those of a one-period run.
        traj = direct(gait, robot, rtol=tol, atol=tol * 1e-2)
        errors.append(np.abs(np.asarray(traj.poses[SAMPLES]) - net).max())
        steps.append(int(traj.steps))
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 1e-3 * errors[0]
    assert steps == sorted(steps)
    # A 5th-order solver converges too, just with more steps.
    t5 = tj.simulate(gait, robot, samples_per_period=4, rtol=1e-10, atol=1e-12, solver=diffrax.Tsit5())
    assert np.abs(np.asarray(t5.poses[-1]) - net).max() < 1e-8


def test_rotated_and_translated_start(gait):
    robot = tj.Robot(0.1, "oseen")
    base = direct(gait, robot)
    h = jnp.array([2.0, -1.5, 2.4])
    moved = direct(gait, robot, initial_pose=h)
    np.testing.assert_allclose(moved.poses, tj.compose_motions(h, base.poses), atol=1e-9)
    c, s = np.cos(2.4), np.sin(2.4)
    np.testing.assert_allclose(np.asarray(moved.spheres),
                               np.asarray(base.spheres) @ np.array([[c, s], [-s, c]]) + np.asarray(h[:2]), atol=1e-9)


def composed(gait, robot):
    return tj.simulate(gait, robot, periods=COMPOSED, samples_per_period=SAMPLES, compose=True)


def test_compose_equals_direct_integration(gait):
    robot = tj.Robot(0.1, "rpy")
    slow = direct(gait, robot)
    fast = composed(gait, robot)
    first = slice(0, PERIODS * SAMPLES + 1)  # the periods integrated directly
    np.testing.assert_allclose(fast.poses[first], slow.poses, atol=1e-10)
    np.testing.assert_allclose(fast.times[first], slow.times, rtol=1e-15)


def test_starting_phase_conjugates_the_period_map(gait):
    # Starting the same loop at tau = phi: G' = g(phi)^-1 G g(phi).
    robot = tj.Robot(0.1, "rpy")
    traj = direct(gait, robot)
    phi = 2 * np.pi * 3 / 8
    g_phi = traj.poses[SAMPLES * 3 // 8]
    net = tj.net_motion(gait, robot)
    shifted = np.asarray(tj.net_motion(gait.shifted(phi), robot))
    expected = tj.compose_motions(tj.compose_motions(tj.inverse_motion(g_phi), net), g_phi)
    np.testing.assert_allclose(shifted, expected, atol=1e-11)


def test_centroid_visits_the_exact_circle_once_per_period(gait):
    robot = tj.Robot(0.1, "rpy")
    mm = tj.mean_motion(gait, robot)
    traj = composed(gait, robot)
    starts = np.asarray(traj.centroid)[::SAMPLES]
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

    # One compiled program gives the value (for the finite differences) and the gradient.
    sim = jax.jit(jax.value_and_grad(objective, argnums=(0, 1)))
    quad = jax.jit(jax.value_and_grad(via_quadrature, argnums=(0, 1)))
    radius = jnp.asarray(0.1)
    _, (g_cos, g_r) = sim(gait.cos, radius)
    _, (q_cos, q_r) = quad(gait.cos, radius)
    np.testing.assert_allclose(g_cos, q_cos, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(g_r, q_r, rtol=1e-7)
    h = 1e-5
    d = jnp.asarray(np.random.default_rng(1).normal(size=gait.cos.shape))
    fd = (sim(gait.cos + h * d, radius)[0] - sim(gait.cos - h * d, radius)[0]) / (2 * h)
    np.testing.assert_allclose(jnp.sum(g_cos * d), fd, rtol=1e-6)


def test_vmap_over_simulate():
    # The batch and configuration of tests/core/test_integrate_batch.py (compiled once).
    gaits, robot = batch_gaits(), tj.Robot(0.1, "rpy")
    ends = vmapped_simulate(gaits, robot).poses[:, BATCH_SAMPLES]  # after one period
    np.testing.assert_allclose(ends, tj.net_motion(gaits, robot), atol=1e-10)


def test_vmap_over_simulate_refuses_an_invalid_gait():
    """Under `jax.vmap` the gait is traced, so no eager validation: the run-time guard
    raises, naming the row and side (the batch configuration above, so the vmapped
    program is the one compiled). Outside `jit`, JAX hands the callback's error on as a
    `ValueError` where the program was compiled by an earlier call, and as
    `jax.errors.JaxRuntimeError` (as under `jit`: tests/test_reliability.py) where this
    call compiles it: the test passes run alone and after the one above."""
    gaits, robot = batch_gaits(), tj.Robot(0.1, "rpy")
    mean = np.array(gaits.mean)
    mean[2] = (0.2, 1.0, 1.0)  # side k of gait 2 dips below 2R = 0.2
    bad = tj.Gait(mean, gaits.cos, gaits.sin)
    with pytest.raises((ValueError, jax.errors.JaxRuntimeError),
                       match=r"(?s)invalid gait for simulate: gait\[2\]: spheres overlap: side k"):
        vmapped_simulate(bad, robot).poses.block_until_ready()
