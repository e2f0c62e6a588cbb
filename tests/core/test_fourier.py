"""`trijax/_core/_fourier.py`: the trigonometric polynomials' evaluation and certified bounds,
against the sum written out term by term."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from trijax._core import _fourier


def _direct(const, cos, sin, tau):
    """`p(tau)` summed term by term with `math.cos`/`math.sin`: shape `const.shape + (N,)`."""
    out = np.empty(np.shape(const) + (len(tau),))
    for idx in np.ndindex(np.shape(const)):
        for j, t in enumerate(tau):
            out[idx + (j,)] = np.asarray(const)[idx] + sum(
                cos[idx + (n,)] * math.cos((n + 1) * t) + sin[idx + (n,)] * math.sin((n + 1) * t)
                for n in range(cos.shape[-1]))
    return out


@pytest.mark.parametrize("xp", ["numpy", "jax", "jit"])
def test_on_grid_is_the_polynomial_at_the_grid_points(rng, xp):
    const = 1.0 + 0.1 * rng.standard_normal((2, 3))
    cos, sin = 0.05 * rng.standard_normal((2, 2, 3, 4))
    nodes = 16
    tau = 2 * np.pi * np.arange(nodes) / nodes
    expected = _direct(const, cos, sin, tau)
    if xp == "numpy":
        got = _fourier.on_grid(const, cos, sin, nodes)
        assert isinstance(got, np.ndarray)
    else:
        args = [jnp.asarray(x) for x in (const, cos, sin)]
        f = lambda *a: _fourier.on_grid(*a, nodes)  # noqa: E731
        got = (jax.jit(f) if xp == "jit" else f)(*args)
        assert isinstance(got, jax.Array)
    assert got.shape == (2, 3, nodes)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)
    # A scalar constant broadcasts over the batch (the form `peak` and `peak_bound` use).
    np.testing.assert_allclose(_fourier.on_grid(0.0, cos, sin, nodes), _direct(np.zeros((2, 3)), cos, sin, tau),
                               rtol=0, atol=1e-15)


def test_peak_bounds_bracket_the_true_peak(rng):
    # `peak` samples from below, `peak_bound` certifies from above: the true maximum of |p|
    # (here on 2^16 points, far finer than either grid) lies between them.
    cos, sin = rng.standard_normal((2, 50, 3))
    fine = np.max(np.abs(_fourier.on_grid(0.0, cos, sin, 1 << 16)), axis=-1)
    low = _fourier.peak(cos, sin, 64)
    high = _fourier.peak_bound(cos, sin, 64)
    assert np.all(low <= fine + 1e-12) and np.all(fine <= high)
    assert np.max(high - low) > 1e-3  # the two grids are coarse: the bracket is not trivially tight


def test_certified_minimum_brackets_true_minimum(rng):
    for _ in range(50):
        h = rng.integers(1, 10)
        c, s = rng.normal(size=(1, h)), rng.normal(size=(1, h))
        tau = np.linspace(0, 2 * np.pi, 200001)
        true_min = (np.cos(np.outer(tau, np.arange(1, h + 1))) @ c[0] + np.sin(np.outer(tau, np.arange(1, h + 1))) @ s[0]).min()
        ok_below, *_ = _fourier.certified_minimum(np.zeros(1), c, s, threshold=true_min - 1e-6)
        ok_above, *_ = _fourier.certified_minimum(np.zeros(1), c, s, threshold=true_min + 1e-6)
        assert ok_below[0] and not ok_above[0]
