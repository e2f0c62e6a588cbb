"""The seed's surrogate (corrected) and the generalised small-amplitude theory, checked
against the full simulation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

from helpers import MODELS


def rel(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(np.asarray(b)))


def seed_vs_sim(gait, radius):
    robot = tj.Robot(radius, "oseen-linear")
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
    gait = tj.generic_gait(1e-3)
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
    g = tj.isosceles_gait(eps)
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
    g = tj.fixed_angle_gait(0.01)
    sp = tj.paper_surrogate(g, tj.Robot(0.01, "oseen-linear"))
    w = np.asarray(tj.averages(g))
    assert abs(sp.A) < 1e-18 and abs(sp.D) < 1e-18
    np.testing.assert_allclose(sp.B, 1.5 * w[1, 0], rtol=1e-14)  # 3 <l~ k~_tau> / 2
    # Motion along m_bar = x3 - x2, which in the body frame points along -y.
    for exact in (False, True):
        sim = tj.period_summary(tj.fixed_angle_gait(0.01, exact=exact), tj.Robot(0.005, "oseen-linear"))
        v = np.asarray(sim.velocity_mean_axes)
        assert v[1] < 0 and abs(v[0]) < 0.02 * abs(v[1])
        assert abs(float(sim.mean.omega)) < 0.02 * np.hypot(*v) / 0.005 * 0.01


def test_travelling_wave_rotates_at_order_eps2():
    for eps in (0.02, 0.01):
        g = tj.travelling_wave_gait(eps)
        sp = tj.paper_surrogate(g, tj.Robot(0.01, "oseen-linear"))
        assert abs(sp.A) < 1e-18 and abs(sp.B) < 1e-18
        np.testing.assert_allclose(sp.D, eps**2, rtol=1e-12)
        sim = tj.period_summary(g, tj.Robot(0.01, "oseen-linear"))
        assert abs(float(sim.mean.omega) / eps**2 - 1) < 0.02 * eps / 0.01
        # translation is of higher order than delta eps^2:
        assert float(sim.mean.speed) < 0.05 * 0.0075 * eps**2


def test_relabelling_invariance_of_the_surrogate():
    rng = np.random.default_rng(4)
    g = tj.Gait(np.ones(3), 0.01 * rng.normal(size=(3, 2)), 0.01 * rng.normal(size=(3, 2)))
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


@pytest.mark.parametrize("model", MODELS)
def test_generalised_theory_error_is_third_order(model):
    rng = np.random.default_rng(8)
    mean = np.array([1.0, 1.2, 0.85])  # scalene
    for h in (1, 2, 3):
        c, s = rng.normal(size=(3, h)), rng.normal(size=(3, h))
        eps = np.array([0.02, 0.01, 0.005])
        ev, eo = [], []
        for e in eps:
            g = tj.Gait(mean, e * c / h, e * s / h)
            robot = tj.Robot(0.1, model)
            sim = tj.period_summary(g, robot)
            th = tj.small_amplitude(g, robot)
            eo.append(abs(float(th.omega) / float(sim.mean.omega) - 1))
            if model != "stokes":
                ev.append(rel(th.velocity, sim.mean.velocity))
            else:
                assert np.abs(np.asarray(th.velocity)).max() < 1e-14 * e**2  # roundoff of a zero
        for err in (ev, eo):
            if err:
                slope = np.polyfit(np.log(eps), np.log(err), 1)[0]
                assert slope > 0.85, (h, err, slope)  # relative O(eps): absolute O(eps^3)
                assert err[-1] < 0.05


def test_generalised_theory_reduces_to_the_seed():
    g = tj.generic_gait(1e-2)
    diffs = []
    radii = np.array([1e-2, 1e-3, 1e-4])
    for radius in radii:
        robot = tj.Robot(radius, "oseen-linear")
        th = tj.small_amplitude(g, robot)
        sp = tj.paper_surrogate(g, robot)
        diffs.append(rel(th.velocity, sp.velocity))
        np.testing.assert_allclose(th.omega, sp.omega, rtol=radius * 10)
    assert diffs[-1] < 1e-3
    assert abs(np.polyfit(np.log(radii), np.log(diffs), 1)[0] - 1) < 0.1


def test_small_amplitude_power_matches_simulation():
    g = tj.Gait([1.0, 1.1, 0.95], 1e-3 * np.eye(3)[:, :2], 1e-3 * np.roll(np.eye(3), 1, 0)[:, :2])
    for model in MODELS:
        robot = tj.Robot(0.1, model)
        np.testing.assert_allclose(tj.small_amplitude(g, robot).mean_power,
                                   tj.period_summary(g, robot).mean_power, rtol=5e-3)


@pytest.mark.parametrize("mean", [(1.0, 1.0, 1.0), (1.0, 1.25, 0.9)])
def test_optimal_stroke_beats_10000_random_gaits(mean):
    robot = tj.Robot(0.1, "rpy")
    opt = tj.optimal_stroke(mean, robot, "speed", amplitude=5e-3)
    sim_opt = tj.period_summary(opt.gait, robot)
    np.testing.assert_allclose(sim_opt.speed_per_power, opt.value, rtol=5e-3)
    rng = np.random.default_rng(1)
    n, h = 10_000, 3
    c, s = rng.normal(size=(n, 3, h)), rng.normal(size=(n, 3, h))
    raw = tj.Gait(np.broadcast_to(mean, (n, 3)), c, s)
    # Same mean power as the optimum (the theory's power is exact at this amplitude to 1e-3).
    scale = np.sqrt(float(opt.mean_power) / np.asarray(tj.small_amplitude(raw, robot).mean_power))
    gaits = tj.Gait(raw.mean, c * scale[:, None, None], s * scale[:, None, None])
    sim = tj.period_summary(gaits, robot)
    np.testing.assert_allclose(sim.mean_power, float(sim_opt.mean_power), rtol=2e-2)
    assert float(sim_opt.mean.speed) > np.asarray(sim.mean.speed).max()


def test_optimal_rotation_and_zero_rotation_strokes():
    robot = tj.Robot(0.1, "rpy")
    mean = (1.0, 1.25, 0.9)
    speed = tj.optimal_stroke(mean, robot, "speed")
    zero = tj.optimal_stroke(mean, robot, "speed-zero-rotation")
    rot = tj.optimal_stroke(mean, robot, "rotation")
    pure = tj.optimal_stroke(mean, robot, "pure-rotation")
    assert float(zero.value) <= float(speed.value) and float(pure.value) <= float(rot.value)
    assert abs(float(zero.twist[2])) < 1e-12 * float(jnp.linalg.norm(zero.twist[:2]))
    assert float(jnp.linalg.norm(pure.twist[:2])) < 1e-12 * abs(float(pure.twist[2]))
    # Simulated at amplitude 0.005 they realise the predicted ratios.
    for o in (speed, zero):
        np.testing.assert_allclose(tj.period_summary(o.gait, robot).speed_per_power, o.value, rtol=5e-3)
    for o in (rot, pure):
        ps = tj.period_summary(o.gait, robot)
        np.testing.assert_allclose(abs(ps.mean.omega) / ps.mean_power, o.value, rtol=5e-3)


def test_surrogate_gradients_against_finite_differences():
    # With respect to the Fourier coefficients (what the optimiser uses) for both
    # surrogates, and the radius for the seed's. (Derivatives of the generalised theory in
    # the mean shape or the radius differentiate through the connection's own Jacobian; they
    # work, but compiling them costs minutes, so they are not part of the suite.)
    g = tj.generic_gait(0.02)

    def seed_obj(cos, radius):
        sp = tj.paper_surrogate(tj.Gait(g.mean, cos, g.sin), tj.Robot(radius, "rpy"))
        return sp.velocity[0] + 3 * sp.velocity[1] + 0.1 * sp.omega

    def theory_obj(cos):
        th = tj.small_amplitude(tj.Gait(g.mean, cos, g.sin), tj.Robot(0.05, "rpy"))
        return th.speed / th.mean_power + 0.01 * th.omega

    h = 1e-6
    rng = np.random.default_rng(2)
    for f, args in ((seed_obj, (g.cos, jnp.asarray(0.05))), (theory_obj, (g.cos,))):
        grads = jax.grad(f, argnums=tuple(range(len(args))))(*args)
        for i, (arg, gr) in enumerate(zip(args, grads)):
            d = jnp.asarray(rng.normal(size=np.shape(arg)))
            plus, minus = list(args), list(args)
            plus[i], minus[i] = arg + h * d, arg - h * d
            fd = (f(*plus) - f(*minus)) / (2 * h)
            np.testing.assert_allclose(jnp.sum(gr * d), fd, rtol=1e-6)
            assert abs(float(jnp.sum(gr * d))) > 0


def test_surrogate_errors_map():
    errs = tj.surrogate_errors(tj.isosceles_gait(1.0), [0.01, 0.05], [0.002, 0.02, 0.1])
    seed = np.asarray(errs.seed)
    assert seed.shape == (2, 3)
    assert np.all(np.diff(seed, axis=1) > 0)  # worse as delta grows
    assert seed[0, 0] < 0.05 < seed[0, 2]  # the seed is within 5% only at small delta
    assert np.all(np.asarray(errs.theory) < 5e-3)  # exact in delta: only O(eps^2) left
    ratio = np.asarray(errs.theory)[0] / np.asarray(errs.theory)[1]
    np.testing.assert_allclose(ratio, (0.01 / 0.05) ** 2, rtol=0.2)  # second order in eps
    assert np.all(np.isnan(np.asarray(errs.seed_omega)))  # isosceles: no rotation to compare
