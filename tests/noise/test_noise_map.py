"""The per-period stochastic map: a passive rigid triangle (rotational diffusion, long-time
MSD, uniform equilibrium orientation) and active robots against active Brownian particles.

Statistical tolerances: every ensemble is `R = 1000` independent robots; an average over
robots is compared with its prediction within 4 standard errors (estimated from the
ensemble; a false failure has probability below 1e-4 per check), plus the map's own
model error where stated."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from noise_common import KT_WALK, ROBOT
from trijax._noise._mobility import shift_mobility

pytestmark = pytest.mark.optimised  # ensembles of random walks: they run far longer than they compile


def test_passive_covariance_is_the_mobility(walk, reference):
    noise, _ = walk
    # No stroke: the pose does not move within a period, so Sigma = 2 kT 2 pi M_b exactly.
    m = reference["mobility"][0]
    np.testing.assert_allclose(np.asarray(noise.covariance[0]), 2 * KT_WALK * 2 * np.pi * m, rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(np.asarray(noise.net[0]), 0.0, atol=1e-15)
    # The map's validity condition holds for all three gaits.
    assert np.all(np.asarray(noise.rotation_variance) < 0.01)


def test_passive_rotational_diffusion(walk, reference):
    _, w = walk
    m = reference["mobility"][0]
    d_r = KT_WALK * m[2, 2]
    th = np.asarray(w.theta[0])  # (R, S)
    for s in (5, 25):  # 100 and 500 periods: Var theta = 2 D_r t
        var = th[:, s].var(ddof=1)
        se = var * np.sqrt(2 / th.shape[0])  # of a Gaussian sample variance
        assert abs(var - 2 * d_r * w.times[s]) < 4 * se, (s, var, 2 * d_r * w.times[s])
        assert abs(var - 4 * d_r * w.times[s]) > 8 * se  # a missing (or extra) factor 2 fails
    # <cos(theta(t) - theta(0))> = exp(-D_r t)
    corr, err = tj.orientation_correlation(w.poses[0])
    s = 25
    assert abs(float(corr[s].real) - np.exp(-d_r * w.times[s])) < 4 * float(err[s])


def test_passive_equilibrium_orientation_is_uniform(walk):
    _, w = walk
    th = np.asarray(w.theta[0, :, -1]) % (2 * np.pi)  # D_r t = 5: relaxed
    counts, _ = np.histogram(th, bins=8, range=(0, 2 * np.pi))
    expect = th.size / 8
    chi2 = np.sum((counts - expect) ** 2 / expect)
    assert chi2 < 24.3  # 7 degrees of freedom, p = 0.001
    for n in (1, 2, 3):
        assert abs(np.mean(np.exp(1j * n * th))) < 4 / np.sqrt(th.size)


def test_passive_long_time_msd(walk, reference):
    _, w = walk
    m = reference["mobility"][0]
    star = np.asarray(shift_mobility(m, tj.centre_of_mobility(m)))
    d = KT_WALK * (star[0, 0] + star[1, 1]) / 2  # about the centre of mobility
    lag = 25  # 500 periods, D_r t = 1.2; passive: MSD = 4 D t at every lag (up to 2 |p*|^2)
    d_eff, err = tj.effective_diffusivity(w.poses[0], w.times, lag)
    assert abs(float(d_eff) - d) < 4 * float(err), (float(d_eff), d, float(err))
    assert float(err) < 0.03 * d


@pytest.mark.parametrize("index, kind", [(1, "straight"), (2, "circling")])
def test_active_effective_diffusivity_is_abp(walk, reference, index, kind):
    # Active Brownian particle with the robot's mean motion (tj.mean_motion) and the
    # stroke-averaged mobility: D = kT <M_xx + M_yy>/2, D_r = kT <M_thth>; its MSD at a
    # lag t (straight: 4Dt + 2V^2/D_r^2 (D_r t - 1 + exp(-D_r t))), long-time slope
    # D + V^2 D_r / (2 (D_r^2 + Omega^2)). Model error of the comparison (the map's
    # O(Sigma_thth) = 0.005, translation-rotation coupling O(kT c / V)): 2%.
    _, w = walk
    v, omega = reference["speed"][index], reference["omega"][index]
    m = reference["mobility"][index]
    d, d_r = KT_WALK * (m[0, 0] + m[1, 1]) / 2, KT_WALK * m[2, 2]
    if kind == "straight":
        assert abs(omega) < 1e-15  # mirror symmetric: no rotation
    else:
        assert 0.5 < abs(omega) / d_r < 3  # a chiral swimmer with rotation and diffusion comparable
    lag = 50  # 1000 periods, D_r t = 2.5
    t = lag * float(w.times[1])
    d_eff, err = (float(x) for x in tj.effective_diffusivity(w.poses[index], w.times, lag))
    theory = float(tj.abp_msd(t, d, d_r, v, omega)) / (4 * t)
    assert abs(d_eff - theory) < 4 * err + 0.02 * theory, (d_eff, theory, err)
    assert theory - d > 10 * err  # the active part is resolved: a wrong V or D_r would fail
    # The long-time limit of the same model, and the map's own ABP reading of Sigma and G.
    asymptote = float(tj.abp_diffusivity(d, d_r, v, omega))
    noise, _ = walk
    assert float(noise.abp_diffusivity()[index]) == pytest.approx(asymptote, rel=0.02)


def test_bad_input(walk):
    noise, _ = walk
    g = tj.isosceles_gait(0.1)
    with pytest.raises(ValueError, match="kT must be a positive finite scalar"):
        tj.period_noise(g, ROBOT, -1.0)
    with pytest.raises(ValueError, match="multiple of save_every"):
        tj.random_walk(noise, 0, 10, 10, save_every=3)
    with pytest.raises(ValueError, match="random_walk needs a trijax.PeriodNoise"):
        tj.random_walk("noise", 0, 10, 10)
    with pytest.raises(ValueError, match=r"random_walk: initial_pose must be finite"):
        tj.random_walk(noise, 0, 2, 3, initial_pose=(np.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"initial_pose must be one pose \(x, y, theta\), shape \(3,\)"):
        tj.random_walk(noise, 0, 2, 3, initial_pose=np.zeros((2, 3)))


def test_random_walk_takes_an_integer_seed_as_every_sampler_does(walk):
    # An integer seed is the legacy key of that seed (`trijax._checks.key`); the
    # walk drew from `jax.random.bits` of the key given, which refused the integer.
    noise, _ = walk
    by_seed = tj.random_walk(noise, 7, 4, 3, save_every=2)
    by_key = tj.random_walk(noise, jax.random.PRNGKey(7), 4, 3, save_every=2)
    np.testing.assert_array_equal(np.asarray(by_seed.poses), np.asarray(by_key.poses))
    assert by_seed.poses.shape == noise.net.shape[:-1] + (3, 3, 3) and np.isfinite(np.asarray(by_seed.poses)).all()
    other = tj.random_walk(noise, 8, 4, 3, save_every=2)
    assert not np.allclose(np.asarray(other.poses[..., 1:, :]), np.asarray(by_seed.poses[..., 1:, :]))


def test_centroid_path_by_fft_is_the_sum_over_modes():
    # `Z_j = sum_n g_n E(Omega_bar + n, tau_j)` with `E(a, t) = int_0^t exp(i a s) ds`,
    # summed term by term in closed form (the Nyquist coefficient split between +-N/2),
    # against `_centroid_path`'s inverse FFT: mean rotations near zero (where the mode
    # `n = 0` has `a -> 0`), near and at whole turns per period (the mode `n = -1`), and
    # half-way between two modes.
    import jax.numpy as jnp

    from trijax._noise._map import _centroid_path

    nodes = 16
    rng = np.random.default_rng(4)
    g_hat = rng.standard_normal(nodes) + 1j * rng.standard_normal(nodes)
    tau = 2 * np.pi * np.arange(nodes) / nodes
    freq = np.fft.fftfreq(nodes, d=1.0 / nodes)

    def e(a, t):  # (exp(i a t) - 1) / (i a), without its cancellation at small a
        return t * np.exp(0.5j * a * t) * np.sinc(a * t / (2 * np.pi))

    for omega_bar in (0.0, 1e-13, -3e-9, 0.3, -0.5, 0.5, 0.999999, 1.0, -1.7):
        direct = np.zeros(nodes, complex)
        for n, g in zip(freq, g_hat):
            if n == -(nodes // 2):
                direct += g * 0.5 * (e(omega_bar + n, tau) + e(omega_bar - n, tau))
            else:
                direct += g * e(omega_bar + n, tau)
        got = np.asarray(_centroid_path(jnp.asarray(omega_bar), jnp.asarray(g_hat), nodes))
        np.testing.assert_allclose(got, direct, rtol=0, atol=1e-13 * np.abs(g_hat).sum(), err_msg=str(omega_bar))


def test_abp_formulas_at_their_limits():
    # No rotation and no rotational noise: a still particle diffuses (4 d t; it was 0/0 = NaN
    # before 2026-12-24), a moving one is ballistic (4 d t + v^2 t^2; an infinite
    # diffusivity, which abp_diffusivity refuses eagerly).
    t = jnp.array([0.0, 0.5, 2.0])
    np.testing.assert_allclose(tj.abp_msd(t, 0.3, 0.0, 0.0, 0.0), 4 * 0.3 * t, rtol=1e-15)
    for f in (tj.abp_msd, jax.jit(tj.abp_msd)):
        np.testing.assert_allclose(f(t, 0.3, 0.0, 1.5, 0.0), 4 * 0.3 * t + 2.25 * t**2, rtol=1e-15)
    assert float(tj.abp_diffusivity(0.3, 0.0, 0.0, 0.0)) == 0.3
    assert float(jax.jit(tj.abp_diffusivity)(0.3, 0.0, 1.5, 0.0)) == np.inf
    # Long times: MSD / 4t tends to the diffusivity; the small-D_r limit of a straight
    # swimmer, against the two-term expansion 4 d t + v^2 t^2 - v^2 d_r t^3 / 3.
    d, d_r, v, omega = 0.3, 0.7, 1.1, 0.4
    big = 1e7
    assert float(tj.abp_msd(big, d, d_r, v, omega)) / (4 * big) == pytest.approx(
        float(tj.abp_diffusivity(d, d_r, v, omega)), rel=1e-6)
    small = 1e-3
    np.testing.assert_allclose(float(tj.abp_msd(0.5, d, small, v, 0.0)),
                               4 * d * 0.5 + v**2 * 0.25 - v**2 * small * 0.125 / 3, rtol=1e-6)
