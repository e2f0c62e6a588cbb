"""Random valid gaits and the validity mask (`_core/_sampling.py`, `_core/_validate.is_valid`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

from helpers import MODELS


def _validate_each(gaits, robot):
    ok = []
    for i in range(gaits.batch_shape[0]):
        try:
            tj.validate(jax.tree_util.tree_map(lambda x: x[i], gaits), robot)
            ok.append(True)
        except ValueError:
            ok.append(False)
    return np.array(ok)


@pytest.mark.parametrize("model", MODELS)
def test_mask_agrees_with_the_certified_validation(model):
    # Random gaits from tame to invalid (amplitudes up to 0.7, spheres of radius 0.3 that
    # touch at sides 0.6): the mask never passes an invalid gait, and refuses a valid one
    # only within the grid's interpolation slack of a bound.
    rng = np.random.default_rng(7)
    n = 301  # two chunks of `_mask` (`_validate._MASK_CHUNK` = 256), one row padded
    raw = tj.Gait(np.ones(3), rng.normal(size=(n, 3, 2)), rng.normal(size=(n, 3, 2)))
    gaits = raw.with_amplitude(rng.uniform(0.05, 0.7, n))
    robot = tj.Robot(0.3, model)
    mask = np.asarray(tj.is_valid(gaits, robot))
    ref = _validate_each(gaits, robot)
    assert 0.2 < ref.mean() < 0.9  # both kinds are present
    assert not np.any(mask & ~ref)
    assert np.sum(ref & ~mask) <= 2
    # NaN anywhere: not valid, without raising.
    bad = tj.Gait(gaits.mean, gaits.cos.at[0, 0, 0].set(jnp.nan), gaits.sin)
    assert not bool(tj.is_valid(bad, robot)[0])


@pytest.mark.parametrize("model, radius, wide", [("rpy", 0.3, (0.3, 0.5)), ("oseen", 0.12, (0.6, 0.8))])
def test_mask_skips_the_grid_only_for_chunks_certified_whole(model, radius, wide):
    # Three chunks of tame gaits (all certified by their amplitude bounds, no grid), the
    # second with an invalid gait, the third with a valid one that only the grid certifies:
    # the mask is the certified validation's, batched and under `vmap` (both branches).
    from trijax._core import _validate

    rng = np.random.default_rng(11)
    robot = tj.Robot(radius, model)
    chunk = _validate._MASK_CHUNK

    def draw(n, eps):
        return tj.Gait(np.ones(3), rng.normal(size=(n, 3, 2)), rng.normal(size=(n, 3, 2))).with_amplitude(eps)

    def certain(g):
        return _validate._certain(*(np.asarray(x) for x in (g.mean, g.cos, g.sin)), radius, robot.model,
                                  _validate.DEFAULT_TRIANGLE_MARGIN)

    gaits = draw(3 * chunk, 0.1)
    wide = draw(40, np.linspace(*wide, 40))
    ok, sure = _validate_each(wide, robot), certain(wide)
    assert ok.any() and (~ok).any() and (ok & ~sure).any()
    cos, sin = np.array(gaits.cos), np.array(gaits.sin)
    (bad,), (edge,) = np.flatnonzero(~ok)[:1], np.flatnonzero(ok & ~sure)[:1]
    cos[chunk + 17], sin[chunk + 17] = wide.cos[bad], wide.sin[bad]
    cos[2 * chunk + 40], sin[2 * chunk + 40] = wide.cos[edge], wide.sin[edge]
    if model == "rpy":
        # A gait that the amplitude bound certifies 1e-9 from contact, where the grid's
        # slack (about 4e-6 here) would refuse it: valid in a chunk certified whole and in
        # one checked on the grid alike.
        for row in (5, chunk + 50):
            cos[row], sin[row] = 0.0, 0.0
            cos[row, 0, 0] = 1.0 - 2 * radius - 1e-9
    gaits = tj.Gait(gaits.mean, cos, sin)
    sure = certain(gaits).reshape(3, chunk).all(axis=-1)
    np.testing.assert_array_equal(sure, [True, False, False])
    mask = np.asarray(tj.is_valid(gaits, robot))
    np.testing.assert_array_equal(mask, _validate_each(gaits, robot))
    assert not mask[chunk + 17] and mask[2 * chunk + 40] and mask.sum() == 3 * chunk - 1
    assert model != "rpy" or (mask[5] and mask[chunk + 50])
    np.testing.assert_array_equal(np.asarray(jax.vmap(lambda g: tj.is_valid(g, robot))(gaits)), mask)


def test_mask_is_jittable_vmappable_and_its_margin_is_a_leaf():
    gaits = tj.random_gaits(jax.random.PRNGKey(3), 64, eps=0.3)
    robot = tj.Robot()
    batched = np.asarray(tj.is_valid(gaits, robot))
    mapped = np.asarray(jax.vmap(lambda g: tj.is_valid(g, robot))(gaits))
    np.testing.assert_array_equal(batched, mapped)
    assert batched.all()
    from trijax._core._validate import _mask

    before = _mask._cache_size()
    # A margin so large that no triangle meets it: all refused, with no new compilation.
    assert not np.asarray(tj.is_valid(gaits, robot, triangle_margin=0.4)).any()
    assert _mask._cache_size() == before


def test_random_gaits_are_valid_reproducible_and_at_the_stated_amplitude():
    robot = tj.Robot(0.15, "oseen")
    key = jax.random.PRNGKey(11)
    gaits = tj.random_gaits(key, 2000, eps=0.35, robot=robot, harmonics=3)
    assert gaits.batch_shape == (2000,) and gaits.harmonics == 3
    tj.validate(gaits, robot)  # certified, every one
    np.testing.assert_allclose(np.asarray(gaits.amplitude()), 0.35, rtol=1e-12)
    again = tj.random_gaits(key, 2000, eps=0.35, robot=robot, harmonics=3)
    np.testing.assert_array_equal(np.asarray(gaits.cos), np.asarray(again.cos))
    other = tj.random_gaits(jax.random.PRNGKey(12), 2000, eps=0.35, robot=robot, harmonics=3)
    assert not np.allclose(np.asarray(gaits.cos), np.asarray(other.cos))


def test_random_gaits_distribution():
    # Small amplitude: nothing is rejected, so the stated distribution is seen directly.
    n = 4000
    flat = tj.random_gaits(jax.random.PRNGKey(0), n, eps=0.05, amplitude="uniform", harmonics=2)
    amp = np.asarray(flat.amplitude())
    # Uniform on (0, eps]: Kolmogorov-Smirnov distance below the 1% critical value 1.63/sqrt(n).
    ks = np.max(np.abs(np.sort(amp) / 0.05 - (np.arange(1, n + 1) - 0.5) / n))
    assert ks < 1.63 / np.sqrt(n)
    # Isotropy: every coefficient has mean zero and (flat spectrum) the same spread over
    # sides, harmonics and cos/sin, up to sampling noise (about 3% for 4000 draws).
    coef = np.concatenate([np.asarray(flat.cos), np.asarray(flat.sin)], axis=-1) / amp[:, None, None]
    spread = coef.std(axis=0)
    assert np.abs(coef.mean(axis=0)).max() < 5 * spread.max() / np.sqrt(n)
    assert spread.max() / spread.min() < 1.15
    # The decaying spectrum: harmonic 2 has about half the spread of harmonic 1.
    dec = tj.random_gaits(jax.random.PRNGKey(1), n, eps=0.05, spectrum="decaying", harmonics=2)
    c = np.concatenate([np.asarray(dec.cos), np.asarray(dec.sin)], axis=-2)
    ratio = c[..., 1].std() / c[..., 0].std()
    assert 0.4 < ratio < 0.6, ratio


def test_random_gaits_refuse_impossible_requests():
    # Spheres of radius 0.49 touch at sides 0.98: no stroke of amplitude 0.5 avoids contact.
    with pytest.raises(ValueError, match="draws were valid"):
        tj.random_gaits(jax.random.PRNGKey(0), 10, eps=0.5, robot=tj.Robot(0.49), max_draws=2048)
    for kwargs, match in (({"n": 0}, "n must be"), ({"n": 5, "eps": 1.5}, "eps must"),
                          ({"n": 5, "spectrum": "pink"}, "spectrum"), ({"n": 5, "amplitude": "max"}, "amplitude"),
                          ({"n": 5, "mean": (1, 1)}, "mean must")):
        with pytest.raises(ValueError, match=match):
            tj.random_gaits(jax.random.PRNGKey(0), **kwargs)
