"""The surrogate error maps (`_theory/_errors.py`)."""

import numpy as np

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
