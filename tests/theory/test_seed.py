"""The seed's surrogate (`_theory/_seed.py`), corrected, checked against the full simulation."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

from helpers import MODELS, check_directional_derivatives, padded, rel


def seed_vs_sim(gait, radius):
    gait, robot = padded(gait), tj.Robot(radius, "oseen-linear")
    return tj.paper_surrogate(gait, robot), tj.period_summary(gait, robot)


@pytest.mark.parametrize("name", ["isosceles", "fixed-angle", "generic"])
def test_seed_surrogate_converges_in_delta(name):
    # At small amplitude the error of the first-order-in-delta surrogate is O(delta).
    gait = tj.SEED_GAITS[name](1e-4)
    radii = np.array([4e-3, 2e-3, 1e-3, 5e-4])
    err = [rel(sp.velocity, sim.velocity_mean_axes) for sp, sim in (seed_vs_sim(gait, r) for r in radii)]
    slope = np.polyfit(np.log(radii), np.log(err), 1)[0]
    assert 0.9 < slope < 1.1, (err, slope)
    assert err[-1] < 5e-3
    sp, sim = seed_vs_sim(gait, 5e-4)
    assert np.all(np.sign(sp.velocity) == np.sign(np.round(np.asarray(sim.velocity_mean_axes), 15)))


def test_seed_surrogate_converges_in_eps():
    # At small delta the O(eps) error of the generic gait and the O(eps^2) error of the
    # (mirror-symmetric) isosceles gait show; the residual O(delta) is 50x smaller.
    eps = np.array([0.04, 0.02, 0.01])
    for name, order in (("generic", 1), ("isosceles", 2)):
        err = []
        for e in eps:
            sp, sim = seed_vs_sim(tj.SEED_GAITS[name](e), 2e-6)
            err.append(rel(sp.velocity, sim.velocity_mean_axes))
        slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
        assert abs(slope - order) < 0.2, (name, err, slope)
    # Rotation rate D: O(eps) too, and the correct sign.
    om = []
    for e in eps:
        sp, sim = seed_vs_sim(tj.generic_gait(e), 2e-6)
        om.append(abs(float(sp.omega) / float(sim.mean.omega) - 1))
    assert abs(np.polyfit(np.log(eps), np.log(om), 1)[0] - 1) < 0.2


def test_printed_signs_of_B_and_D_are_wrong():
    gait = padded(tj.generic_gait(1e-3))
    robot = tj.Robot(1e-4, "oseen-linear")
    sim = tj.period_summary(gait, robot)
    fixed = tj.paper_surrogate(gait, robot)
    printed = tj.paper_surrogate(gait, robot, as_printed=True)
    v = np.asarray(sim.velocity_mean_axes)
    assert abs(fixed.velocity[1] / v[1] - 1) < 0.01 and abs(printed.velocity[1] / v[1] + 1) < 0.01
    assert abs(fixed.omega / sim.mean.omega - 1) < 0.01 and abs(printed.omega / sim.mean.omega + 1) < 0.01
    np.testing.assert_allclose(printed.A, fixed.A)  # A is printed correctly


def test_seed_eqn_X_3_in_medians_gives_the_corrected_B():
    # The seed's eq. (eqn-X-3) in median oscillations a~, b~, c~ (from eq. klmabc,
    # linearised) against the corrected (A, B) written in sides.
    rng = np.random.default_rng(0)
    g = tj.Gait(np.ones(3), 1e-3 * rng.normal(size=(3, 2)), 1e-3 * rng.normal(size=(3, 2)))
    k, l, m = np.asarray(g.cos), None, None
    to_med = np.sqrt(3) / 9 * np.array([[2, 2, -1], [-1, 2, 2], [2, -1, 2]])  # (a,b,c) from (k,l,m)
    med = tj.Gait(np.ones(3) / np.sqrt(3), to_med @ np.asarray(g.cos), to_med @ np.asarray(g.sin))
    w = np.asarray(tj.averages(med))
    ab, bc, ca = w[0, 1], w[1, 2], w[2, 0]
    a = 3 * np.sqrt(3) / 2 * (ab - ca)
    b = 3 / 2 * (2 * bc - ab - ca)
    sp = tj.paper_surrogate(g, tj.Robot(0.01))
    np.testing.assert_allclose([a, b], [sp.A, sp.B], rtol=1e-12)
    # ... and eqn-theta-3 corrected: theta_bar_s = (4/sqrt3)<a~ b~_t + b~ c~_t + c~ a~_t>.
    np.testing.assert_allclose(4 / np.sqrt(3) * (ab + bc + ca), sp.D, rtol=1e-12)
    del k, l, m


def test_isosceles_special_case():
    eps = 1e-3
    g = padded(tj.isosceles_gait(eps))
    sp = tj.paper_surrogate(g, tj.Robot(0.01, "oseen-linear"))
    w = np.asarray(tj.averages(g))
    assert sp.B == 0 and sp.D == 0
    np.testing.assert_allclose(sp.A, np.sqrt(3) * w[0, 2], rtol=1e-14)  # sqrt3 <k~ m~_tau>
    # In terms of the angle phi at sphere 1 (exact law of cosines, sampled):
    tau = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    k, l, m = np.asarray(g.sides(tau)).T
    phi = np.arccos((k**2 + l**2 - m**2) / (2 * k * l))
    phi_t = np.gradient(np.unwrap(phi), tau)
    l_phi = np.mean((l - 1) * phi_t)
    assert abs(float(sp.A) / l_phi - 1.5) < 5e-3  # the text's 3/4 is off by the factor 2
    # Simulation: no rotation, straight along sphere 1's axis, for every model.
    for model in MODELS:
        net = np.asarray(tj.net_motion(g, tj.Robot(0.05, model)))
        assert abs(net[2]) < 1e-18 and abs(net[1]) < 1e-18
        if model != "stokes":
            assert net[0] > 0


def test_fixed_angle_special_case():
    g = padded(tj.fixed_angle_gait(0.01))
    sp = tj.paper_surrogate(g, tj.Robot(0.01, "oseen-linear"))
    w = np.asarray(tj.averages(g))
    assert abs(sp.A) < 1e-18 and abs(sp.D) < 1e-18
    np.testing.assert_allclose(sp.B, 1.5 * w[1, 0], rtol=1e-14)  # 3 <l~ k~_tau> / 2
    # Motion along m_bar = x3 - x2, which in the body frame points along -y.
    for exact in (False, True):
        sim = tj.period_summary(padded(tj.fixed_angle_gait(0.01, exact=exact)), tj.Robot(0.005, "oseen-linear"))
        v = np.asarray(sim.velocity_mean_axes)
        assert v[1] < 0 and abs(v[0]) < 0.02 * abs(v[1])
        assert abs(float(sim.mean.omega)) < 0.02 * np.hypot(*v) / 0.005 * 0.01


def test_travelling_wave_rotates_at_order_eps2():
    for eps in (0.02, 0.01):
        g = padded(tj.travelling_wave_gait(eps))
        sp = tj.paper_surrogate(g, tj.Robot(0.01, "oseen-linear"))
        assert abs(sp.A) < 1e-18 and abs(sp.B) < 1e-18
        np.testing.assert_allclose(sp.D, eps**2, rtol=1e-12)
        sim = tj.period_summary(g, tj.Robot(0.01, "oseen-linear"))
        assert abs(float(sim.mean.omega) / eps**2 - 1) < 0.02 * eps / 0.01
        # translation is of higher order than delta eps^2:
        assert float(sim.mean.speed) < 0.05 * 0.0075 * eps**2


def test_relabelling_invariance_of_the_surrogate():
    rng = np.random.default_rng(4)
    g = padded(tj.Gait(np.ones(3), 0.01 * rng.normal(size=(3, 2)), 0.01 * rng.normal(size=(3, 2))))
    r = tj.Robot(0.05)
    a = tj.paper_surrogate(g, r)
    b = tj.paper_surrogate(g.relabelled(), r)
    np.testing.assert_allclose(b.D, a.D, rtol=1e-12)
    rotated = (complex(a.A) + 1j * complex(a.B)) * np.exp(-2j * np.pi / 3)
    np.testing.assert_allclose([b.A, b.B], [rotated.real, rotated.imag], rtol=1e-12, atol=1e-18)


def test_surrogate_refuses_non_equilateral_mean():
    g = tj.Gait([1.0, 1.1, 0.9], 0.01 * np.eye(3)[:, :1], 0.01 * np.eye(3)[:, 1:2])
    with pytest.raises(ValueError, match="equilateral"):
        tj.paper_surrogate(g, tj.Robot(0.05))


def test_seed_surrogate_gradients_against_finite_differences():
    # With respect to the Fourier coefficients (what the optimiser uses) and the radius.
    g = tj.generic_gait(0.02)

    def seed_obj(cos, radius):
        sp = tj.paper_surrogate(tj.Gait(g.mean, cos, g.sin), tj.Robot(radius, "rpy"))
        return sp.velocity[0] + 3 * sp.velocity[1] + 0.1 * sp.omega

    check_directional_derivatives(seed_obj, (g.cos, jnp.asarray(0.05)))


def test_run_time_check_certifies_by_bounds_and_falls_back_to_the_nodes():
    """The surrogate's run-time check skips the node evaluation only when coefficient
    bounds certify every gait; a valid gait the bounds cannot certify (side k of
    `1 + 0.15 cos t + 0.1 cos 2t` stays above 0.87, its bound reaches 0.75 < 2R = 0.8) and an
    invalid one beside it are still told apart at the nodes, under `jit` too."""
    import jax

    robot = tj.Robot(0.4, "rpy")
    cos = np.zeros((3, 3, 2))
    cos[0, 0] = (0.15, 0.1)  # valid, not certified by the bound
    cos[1, 0] = (0.01, 0.0)  # valid, certified
    cos[2, 0] = (0.25, 0.0)  # side k reaches 0.75 < 0.8: overlap
    gaits = tj.Gait(np.ones((3, 3)), cos, np.zeros((3, 3, 2)))
    free = tj.paper_surrogate(gaits, robot, validate=False, check=False)
    assert np.isfinite(free.omega[:2]).all() and np.isnan(free.omega[2])
    ok = tj.Gait(gaits.mean[:2], cos[:2], np.zeros((2, 3, 2)))
    for f in (lambda g: tj.paper_surrogate(g, robot), jax.jit(lambda g: tj.paper_surrogate(g, robot))):
        np.testing.assert_array_equal(f(ok).omega, free.omega[:2])
    with pytest.raises(ValueError, match=r"gait\[2\]: spheres overlap"):
        tj.paper_surrogate(gaits, robot)
