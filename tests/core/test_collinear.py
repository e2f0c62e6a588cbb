"""The collinear robot (`Robot(collinear=True)`, `k = l + m`): the axial solve against an
independent numpy solve and against flat triangles, the classical Golestanian-Ajdari speed,
validation, and one cheap call of every entry point."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from helpers import padded


def golestanian_ajdari(l, m, radius, cl, sl, cm, sm):
    """Displacement per period (`omega = 1`) along trijax's body x-axis (from sphere 3 to
    sphere 1) from `V = (a/6) [1/L1^2 + 1/L2^2 - 1/(L1 + L2)^2] d1 d2 sin(phi1 - phi2)`
    (GA 2008; derived in README), `d1 d2 sin(phi1 - phi2) = c_l s_m - s_l c_m`, in the
    direction from sphere 1 to sphere 3."""
    k = radius / 6.0 * (1 / l**2 + 1 / m**2 - 1 / (l + m) ** 2)
    return -2 * np.pi * k * (cl * sm - sl * cm)


def axial_solve(l, m, ld, md, radius):
    """Oseen point forces on a line, numpy: unknown forces f (3) and velocity V, with
    u = M f, u_1 - u_2 = l_dot, u_2 - u_3 = m_dot, sum f = 0, V = <u>."""
    x = np.array([0.0, -l, -l - m])
    mat = np.eye(3)
    for i in range(3):
        for j in range(3):
            if i != j:
                mat[i, j] = 1.5 * radius / abs(x[i] - x[j])  # (I + n n)/(8 pi eta r) along n, / (1/(6 pi eta a))
    a = np.zeros((3, 3))
    a[0] = mat[0] - mat[1]
    a[1] = mat[1] - mat[2]
    a[2] = 1.0
    f = np.linalg.solve(a, [ld, md, 0.0])
    return (mat @ f).mean(), f @ (mat @ f)


def test_axial_solve_matches_numpy_and_the_flat_triangle():
    sides = np.array([[2.1, 1.2, 0.9], [1.6, 0.7, 0.9]])
    rates = np.array([[0.1, 0.4, -0.3], [-0.3, -0.5, 0.2]])
    rates[:, 0] = rates[:, 1] + rates[:, 2]
    sol = tj.solve_shape(jnp.asarray(sides), jnp.asarray(rates), tj.Robot(0.1, "oseen", collinear=True))
    for n in range(2):
        v, p = axial_solve(sides[n, 1], sides[n, 2], rates[n, 1], rates[n, 2], 0.1)
        np.testing.assert_allclose(float(sol.twist[n, 0]), v, rtol=1e-12)
        np.testing.assert_allclose(float(sol.power[n]), p, rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(sol.twist[:, 1:]), 0.0)
    np.testing.assert_array_equal(np.asarray(sol.torques), 0.0)
    np.testing.assert_allclose(np.asarray(sol.forces).sum(axis=1), 0.0, atol=1e-15)
    # The triangle's solve at k = l + m - h tends to it as h -> 0 (the sideways motion and
    # rotation vanish there; the axial velocity converges).
    h = 1e-7
    flat = tj.solve_shape(jnp.asarray(sides - np.array([h, 0, 0])), jnp.asarray(rates), tj.Robot(0.1, "oseen"))
    np.testing.assert_allclose(np.asarray(flat.twist[:, 0]), np.asarray(sol.twist[:, 0]), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(flat.power), np.asarray(sol.power), rtol=1e-5)


@pytest.fixture(scope="module")
def small():
    """The classical stroke at eps = 0.01, quarter-period phase lag, H padded to 3."""
    return padded(tj.najafi_golestanian_gait(0.01, np.pi / 2))


def test_small_amplitude_theory_converges_to_golestanian_ajdari(small):
    """Leading order in a/L: V = (7/24) a d1 d2 omega sin(phi1 - phi2) / L^2 for equal arms;
    the first correction is linear in a/L (coefficient ~0.72 for Oseen and RPY, README)."""
    ratios = {}
    for model in ("oseen", "rpy"):
        for a in (0.01, 0.001):
            th = tj.small_amplitude(small, tj.Robot(a, model, collinear=True))
            pred = golestanian_ajdari(1.0, 1.0, a, 0.01, 0.0, 0.0, 0.01)
            ratios[model, a] = float(th.net[0]) / pred
            np.testing.assert_array_equal(np.asarray(th.net[1:]), 0.0)
        assert abs(ratios[model, 0.001] - 1) < 1e-3
        # the first correction is linear in a: (ratio - 1)/a the same at both radii
        c1, c2 = ((ratios[model, a] - 1) / a for a in (0.01, 0.001))
        # The next order of the point-force expansion gives C = 5/7 exactly (README); the
        # measured C(a) = 5/7 + O(a), and RPY differs from Oseen only at O(a^3) in V.
        assert abs(c2 - 5 / 7) < 2e-3 and abs(c1 / c2 - 1) < 0.03


def test_net_motion_simulate_and_spin_modes(small):
    robot = tj.Robot(0.01, "rpy", collinear=True)
    gait = padded(tj.najafi_golestanian_gait(0.1, np.pi / 2, eps2=0.05))
    net = np.asarray(tj.net_motion(gait, robot))
    assert net[0] < 0 and net[1] == 0 and net[2] == 0
    # Second order in the amplitude: theory and the per-period map agree to O(eps^2).
    th = tj.small_amplitude(gait, robot)
    np.testing.assert_allclose(float(th.net[0]), net[0], rtol=0.02)
    # Every spin mode gives the same motion (no rotation anywhere on a line).
    for spin in ("body", "rod"):
        np.testing.assert_array_equal(np.asarray(tj.net_motion(gait, robot.with_spin(spin))), net)
    traj = tj.simulate(gait, robot, periods=1, samples_per_period=8)
    np.testing.assert_allclose(np.asarray(traj.poses[-1]), net, atol=1e-10)
    np.testing.assert_allclose(np.asarray(traj.spheres[..., 1]), 0.0, atol=1e-14)  # on the x-axis
    gaps = np.diff(np.asarray(traj.spheres[..., 0]), axis=-1)  # sphere 2 between 1 and 3
    np.testing.assert_allclose(-gaps, np.asarray(traj.sides[..., 1:]), rtol=1e-12)


def test_gait_space_ties_k_to_the_arms():
    robot = tj.Robot(0.05, "rpy", collinear=True)
    space = tj.GaitSpace(robot, mean=(2.0, 1.0, 1.0), harmonics=1, eps_max=0.1)
    params = {"coef": jnp.asarray(np.random.default_rng(0).normal(size=(4, 3, 2, 1)))}
    gaits = space.gait(params)
    tj.validate(gaits, robot)  # k = l + m exactly
    np.testing.assert_allclose(np.asarray(gaits.cos[:, 0]), np.asarray(gaits.cos[:, 1] + gaits.cos[:, 2]))


def test_collinear_validation():
    robot = tj.Robot(0.05, "rpy", collinear=True)
    with pytest.raises(ValueError, match="a collinear robot needs k = l \\+ m"):
        tj.validate(tj.isosceles_gait(0.1), robot)
    with pytest.raises(ValueError, match="spheres overlap: side l"):
        tj.net_motion(tj.collinear_gait((0.3, 1.0), [[0.25], [0.0]], [[0.0], [0.1]]), robot)
    with pytest.raises(ValueError, match="mean must hold the two arms"):
        tj.collinear_gait((1.0, 1.0, 1.0))
    assert bool(tj.is_valid(tj.najafi_golestanian_gait(0.1), robot))
    assert not bool(tj.is_valid(tj.isosceles_gait(0.1), robot))
    # The triangle itself still refuses flat shapes unless asked (margin 0, validate=False).
    flat = tj.Gait(np.array([2.0 - 1e-4, 1.0, 1.0]), np.array([[0.1], [0.1], [0.0]]), np.array([[0.1], [0.0], [0.1]]))
    with pytest.raises(ValueError, match="not a valid triangle"):
        tj.validate(flat, tj.Robot(0.05, "rpy"))
    tj.validate(flat, tj.Robot(0.05, "rpy"), triangle_margin=0.0)
    with pytest.raises(ValueError, match="for a collinear robot build gaits with trijax.collinear_gait"):
        tj.random_gaits(jax.random.key(0), 4, robot=robot)
    with pytest.raises(ValueError, match="triangular robots only"):
        tj.rigid_mobility(jnp.asarray([2.0, 1.0, 1.0]), robot)


def test_the_optimiser_runs_on_the_collinear_robot():
    """`optimize` unchanged on the collinear robot: every start stays collinear (`k = l + m`
    exactly, certified), the best efficiency improves, and the optimum swims along its axis
    without turning (the 2x2 solve compiles in seconds)."""
    robot = tj.Robot(0.05, "rpy", collinear=True)
    space = tj.GaitSpace(robot, mean=(2.0, 1.0, 1.0), harmonics=1, eps_max=0.1)
    res = tj.optimize(space, tj.Problem("efficiency"), tj.OptimizeConfig(starts=4, steps=10, warm_start=False))
    tj.validate(res.gaits, robot)
    np.testing.assert_allclose(np.asarray(res.gaits.cos[:, 0]), np.asarray(res.gaits.cos[:, 1] + res.gaits.cos[:, 2]))
    assert res.history["best_value"][-1] > res.history["best_value"][0]
    net = np.asarray(tj.net_motion(res.gait, robot))
    assert abs(net[0]) > 0 and net[1] == 0.0 and net[2] == 0.0
