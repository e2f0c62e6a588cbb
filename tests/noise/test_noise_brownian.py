"""Resolved Brownian trajectories (diffrax, Stratonovich body form, Heun): the spurious drift,
the factor 2 of fluctuation-dissipation, agreement with the per-period map, the weak-noise
limit, reproducibility. One compiled kernel serves every test (the ensembles of
`conftest.sde`, three gaits x 1000 realisations x 20 periods).

Statistical tolerances: 4 standard errors of the ensemble mean (1000 realisations), and for
variances 4 x sqrt(2/R) relative (Gaussian sample variance); the wrong variants must lie
beyond 6 standard errors."""

import jax
import numpy as np
import pytest

import trijax as tj
from noise_common import KT_WALK, ROBOT, SDE

pytestmark = pytest.mark.optimised  # ensembles of SDE paths: they run far longer than they compile


def _passive_mean_theory(run, reference, kT, t):
    # The centre of mobility p* does not drift (no Ito drift there, translation noise
    # uncorrelated with rotation) and sphere 1 turns about it: E[X_1] = p* + exp(-D_r t)(rho_1 - p*)
    # (theta(0) = 0, centroid at the origin).
    m = reference["mobility"][0]
    star = np.asarray(tj.centre_of_mobility(m))
    return star + np.exp(-kT * m[2, 2] * t) * (run.rho1 - star)


def test_spurious_drift_about_a_point_off_the_centre_of_mobility(sde, reference):
    kT = 0.01
    tr = sde(kT)
    t = float(tr.times[-1])
    x = np.asarray(tr.poses[0, :, -1, :2])  # sphere 1 of the passive triangle
    mean, se = x.mean(0), x.std(0, ddof=1) / np.sqrt(x.shape[0])
    theory = _passive_mean_theory(sde, reference, kT, t)
    assert np.all(np.abs(mean - theory) < 4 * se), (mean, theory, se)
    # Without the divergence drift (the Ito form with it left out: Stratonovich minus the
    # correction) or with it counted twice, sphere 1 is off by kT t J c_p: beyond 6 SE.
    for extra in (-1.0, 1.0):
        y = np.asarray(sde(kT, extra).poses[0, :, -1, :2]).mean(0)
        assert np.max(np.abs(y - theory) / se) > 6, (extra, y, theory, se)


def test_rotational_variance_is_2_kT_integral_of_mobility(sde, reference):
    # theta has additive noise: Var theta(t) = 2 kT int M_thth dt exactly, for every gait.
    kT = 0.01
    th = np.asarray(sde(kT).theta[:, :, -1])  # (3, R)
    t = float(sde(kT).times[-1])
    r = th.shape[1]
    for g in range(3):
        expect = 2 * kT * reference["mobility"][g][2, 2] * t
        var = th[g].var(ddof=1)
        assert abs(var / expect - 1) < 4 * np.sqrt(2 / r), (g, var, expect)
        assert abs(var / (expect / 2) - 1) > 6 * np.sqrt(2 / r)  # kT M instead of 2 kT M fails


def test_resolved_sde_against_per_period_map(sde, walk):
    # Pose distribution after 20 periods at kT = KT_WALK: the map's first saved pose (its own
    # ensemble of 1000) against the resolved SDE; the passive gait at sphere 1 (the map's
    # centroid poses moved to it).
    _, w = walk
    tr = sde(KT_WALK)
    assert float(tr.times[-1]) == pytest.approx(float(w.times[1]), rel=1e-14)
    for g in range(3):
        a = np.asarray(tr.poses[g, :, -1])
        b = np.asarray(w.poses[g, :, 1])
        if g == 0:
            c, s = np.cos(b[:, 2]), np.sin(b[:, 2])
            p = sde.rho1
            b = np.stack([b[:, 0] + c * p[0] - s * p[1], b[:, 1] + s * p[0] + c * p[1], b[:, 2]], axis=-1)
        se = np.sqrt(a.var(0, ddof=1) / a.shape[0] + b.var(0, ddof=1) / b.shape[0])
        assert np.all(np.abs(a.mean(0) - b.mean(0)) < 4 * se), (g, a.mean(0), b.mean(0), se)
        ratio = a.var(0, ddof=1) / b.var(0, ddof=1)
        tol = 4 * np.sqrt(4 / a.shape[0])  # ratio of two sample variances
        assert np.all(np.abs(ratio - 1) < tol), (g, ratio)
        assert np.all(np.abs(ratio - 2) > 2 * tol) and np.all(np.abs(ratio - 0.5) > tol)  # a factor 2 fails


def test_weak_noise_limit_is_the_deterministic_motion(sde, noise_gaits):
    tr = sde(1e-14)
    net = tj.net_motion(noise_gaits, ROBOT)
    n = np.arange(SDE["periods"] + 1)
    det = np.asarray(tj.power_motion(net[:, None, :], n[None, :]))  # (3, P + 1, 3), centroid
    got = np.asarray(tr.poses[1:, 0])  # the swimmers (followed at the centroid)
    scale = np.abs(det[1:, -1, :2]).max()
    # Heun with 32 steps per period: deterministic error 2e-3 of the net motion per period.
    np.testing.assert_allclose(got[..., :2], det[1:, :, :2], atol=5e-3 * scale)
    np.testing.assert_allclose(got[..., 2], det[1:, :, 2], atol=1e-5)
    # The passive triangle stays put (up to the noise, sqrt(2 kT M t) = 1e-6).
    np.testing.assert_allclose(np.asarray(tr.poses[0, 0, :, :2]), sde.rho1 + 0 * n[:, None], atol=1e-5)


def test_reproducible_from_the_key(sde, noise_gaits):
    a = sde(0.01)
    b = sde(0.01, None, 1)  # another key: other paths
    assert not np.allclose(np.asarray(a.poses[:, :, -1]), np.asarray(b.poses[:, :, -1]))
    c = sde(0.01, 0.0, 0)  # the Stratonovich default spelled out: a fresh run, the same paths
    np.testing.assert_array_equal(np.asarray(a.poses), np.asarray(c.poses))


def test_bad_input(noise_gaits):
    with pytest.raises(ValueError, match="calculus must be one of"):
        tj.brownian_trajectories(noise_gaits, ROBOT, 1e-3, jax.random.key(0), calculus="klimontovich")
    with pytest.raises(ValueError, match="kT must be a positive finite scalar"):
        tj.brownian_trajectories(noise_gaits, ROBOT, float("nan"), jax.random.key(0))
    with pytest.raises(ValueError, match="point must have shape"):
        tj.brownian_trajectories(noise_gaits, ROBOT, 1e-3, jax.random.key(0), point=np.zeros(3))
    with pytest.raises(ValueError, match="key must be an integer seed or a jax.random key, got str"):
        tj.brownian_trajectories(noise_gaits, ROBOT, 1e-3, "seed")
