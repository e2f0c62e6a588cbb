"""`GaitSpace` (`trijax/_optim/_space.py`): the map from raw parameters to valid gaits, its
inverse, and the random starts."""

import jax
import numpy as np
import pytest

import trijax as tj

ROBOT = tj.Robot(0.1)


def _gait(harmonics):
    rng = np.random.default_rng(harmonics)
    cos, sin = rng.normal(size=(2, 3, harmonics)) * 0.02 / np.arange(1, harmonics + 1)
    return tj.Gait((1.0, 1.0, 1.0), cos, sin)


@pytest.mark.parametrize("harmonics", [1, 2, 3])
def test_params_from_gait_reproduces_the_shape_and_its_fraction_of_the_bound(harmonics):
    # gait(params_from_gait(g, f)) = g's oscillation times one factor, f / max_i rel_i: the
    # same shape. With one harmonic the inverse used the certified grid bound while the map
    # uses the exact peak sqrt(a^2 + b^2): the factor differed from side to side by 5e-4.
    space = tj.GaitSpace(ROBOT, harmonics=harmonics, eps_max=0.2)
    g = _gait(harmonics)
    out = space.gait(space.params_from_gait(g, fraction=0.9))
    factor = np.asarray(out.cos) / np.asarray(g.cos)
    np.testing.assert_allclose(factor, factor.flat[0], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(out.sin) / np.asarray(g.sin), factor.flat[0], rtol=1e-12)
    # The relatively largest side sits at 0.9 of its bound, computed here independently for
    # one harmonic (the exact peak), and no side beyond it.
    if harmonics == 1:
        peak = np.hypot(np.asarray(out.cos)[:, 0], np.asarray(out.sin)[:, 0])
        np.testing.assert_allclose(np.max(peak / (0.2 * 1.0)), 0.9, rtol=1e-12)


@pytest.mark.parametrize("harmonics", [1, 3])
def test_every_start_is_a_valid_gait_within_the_amplitude_box(harmonics):
    space = tj.GaitSpace(ROBOT, harmonics=harmonics, eps_max=0.2)
    gaits = space.gait(space.init(0, starts=64, scale=3.0))  # large raw values: near the box
    assert bool(np.all(np.asarray(tj.is_valid(gaits, ROBOT))))
    peak = np.asarray(gaits.amplitude(8192))  # sampled: below the true peak
    assert peak.max() < 0.2 and peak.max() > 0.15


def test_init_takes_an_integer_seed_and_scales_harmonic_n_by_one_over_n():
    space = tj.GaitSpace(ROBOT, harmonics=3)
    by_seed = space.init(5, starts=4000, scale=0.5)
    by_key = space.init(jax.random.PRNGKey(5), starts=4000, scale=0.5)
    np.testing.assert_array_equal(np.asarray(by_seed["coef"]), np.asarray(by_key["coef"]))
    std = np.asarray(by_seed["coef"]).std(axis=(0, 1, 2))  # per harmonic, over 24000 draws each
    np.testing.assert_allclose(std, 0.5 / np.arange(1, 4), rtol=0.03)  # one standard error 0.46%
    assert space.params_shape(5, starts=7)["coef"].shape == (7, 3, 2, 3)


def test_a_non_finite_gait_and_bad_options_are_refused():
    # An infinite coefficient in a warm start ran the whole optimisation to NaN values, its
    # message named "no oscillation" for a NaN one, and `free_mean="yes"` was taken as
    # True, before 2026-12-25.
    space = tj.GaitSpace(ROBOT, harmonics=2)
    cos = np.zeros((3, 2))
    cos[1, 0] = np.inf
    bad = tj.Gait((1.0, 1.0, 1.0), cos, np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"^params_from_gait: gait: non-finite value in gait\.cos$"):
        space.params_from_gait(bad)
    with pytest.raises(ValueError, match=r"^init: non-finite value in gait\.cos$"):
        tj.optimize(space, tj.Problem("efficiency"), tj.OptimizeConfig(starts=2, steps=2), init=bad)
    with pytest.raises(ValueError, match="^free_mean must be True or False, got 'yes'"):
        tj.GaitSpace(ROBOT, free_mean="yes")
    with pytest.raises(ValueError, match="^mean must be three positive finite side lengths, got 'abc'"):
        tj.GaitSpace(ROBOT, mean="abc")
