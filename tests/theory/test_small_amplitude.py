"""The generalised small-amplitude theory (`_theory/_small_amplitude.py`) against the full
simulation."""

import numpy as np
import pytest

import trijax as tj

from helpers import MODELS, check_directional_derivatives, padded, rel


@pytest.mark.parametrize("model", MODELS)
def test_generalised_theory_error_is_third_order(model):
    rng = np.random.default_rng(8)
    mean = np.array([1.0, 1.2, 0.85])  # scalene
    for h in (1, 2, 3):
        c, s = rng.normal(size=(3, h)), rng.normal(size=(3, h))
        eps = np.array([0.02, 0.01, 0.005])
        ev, eo = [], []
        for e in eps:
            g = padded(tj.Gait(mean, e * c / h, e * s / h))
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
    g = padded(tj.Gait([1.0, 1.1, 0.95], 1e-3 * np.eye(3)[:, :2], 1e-3 * np.roll(np.eye(3), 1, 0)[:, :2]))
    for model in MODELS:
        robot = tj.Robot(0.1, model)
        np.testing.assert_allclose(tj.small_amplitude(g, robot).mean_power,
                                   tj.period_summary(g, robot).mean_power, rtol=5e-3)


def test_theory_gradients_against_finite_differences():
    # With respect to the Fourier coefficients (what the optimiser uses). (Derivatives in the
    # mean shape or the radius differentiate through the connection's own Jacobian; they
    # work, but compiling them costs minutes, so they are not part of the suite.)
    g = tj.generic_gait(0.02)

    def theory_obj(cos):
        th = tj.small_amplitude(tj.Gait(g.mean, cos, g.sin), tj.Robot(0.05, "rpy"))
        return th.speed / th.mean_power + 0.01 * th.omega

    check_directional_derivatives(theory_obj, (g.cos,))
