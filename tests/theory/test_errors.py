"""The surrogate error maps (`_theory/_errors.py`)."""

import numpy as np
import pytest

import trijax as tj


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
    # A number for eps or delta is a list of one: the same row or column of the map (a
    # scalar delta was JAX's vmap error before 2026-12-25). Other shapes are refused.
    one = tj.surrogate_errors(tj.isosceles_gait(1.0), 0.05, 0.02)
    assert np.asarray(one.seed).shape == (1, 1)
    np.testing.assert_allclose(np.asarray(one.seed)[0, 0], seed[1, 1], rtol=1e-12)
    with pytest.raises(ValueError, match="eps and delta must be numbers or 1-d lists"):
        tj.surrogate_errors(tj.isosceles_gait(1.0), [[0.01]], 0.02)
