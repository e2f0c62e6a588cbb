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


@pytest.mark.parametrize("xp", ["numpy", "jax", "jit", "jit-summed"])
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
        summed = xp == "jit-summed"  # the harmonic sum written out (`is_valid`'s form)
        f = lambda *a: _fourier.on_grid(*a, nodes, summed=summed)  # noqa: E731
        got = (jax.jit(f) if xp.startswith("jit") else f)(*args)
        assert isinstance(got, jax.Array)
    assert got.shape == (2, 3, nodes)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)
    # A scalar constant broadcasts over the batch (the form `peak` and `peak_bound` use).
    np.testing.assert_allclose(_fourier.on_grid(0.0, cos, sin, nodes), _direct(np.zeros((2, 3)), cos, sin, tau),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(_fourier.on_grid(0.0, jnp.asarray(cos), jnp.asarray(sin), nodes, summed=True),
                               _direct(np.zeros((2, 3)), cos, sin, tau), rtol=0, atol=1e-15)


def _direct_rate(cos, sin, tau):
    """`p'(tau)`: the polynomial with coefficients `(n b_n, -n a_n)`, summed by `_direct`."""
    n = np.arange(1, cos.shape[-1] + 1)
    return _direct(np.zeros(cos.shape[:-1]), n * sin, -n * cos, tau)


def test_at_nodes_and_its_derivatives_are_the_sums_term_by_term(rng):
    # `at_nodes` is written out for the forward pass and its derivative as matrix products
    # (`_at_nodes_jvp`): both against the sums term by term, forward and reverse mode, on a
    # batch of two gaits with three harmonics.
    nodes, h = 12, 3
    tau = 2 * np.pi * np.arange(nodes) / nodes
    mean = 1.0 + 0.1 * rng.standard_normal((2, 3))
    cos, sin = 0.05 * rng.standard_normal((2, 2, 3, h))
    dmean = rng.standard_normal((2, 3))
    dcos, dsin = rng.standard_normal((2, 2, 3, h))
    f = jax.jit(lambda *a: _fourier.at_nodes(*a, nodes))
    sides, rates = f(mean, cos, sin)
    np.testing.assert_allclose(np.stack(sides, -2), _direct(mean, cos, sin, tau), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.stack(rates, -2), _direct_rate(cos, sin, tau), rtol=0, atol=1e-15)
    # The map is affine: its derivative along (dmean, dcos, dsin) is the sums of the tangents.
    _, (ds, dr) = jax.jit(lambda p, t: jax.jvp(f, p, t))((mean, cos, sin), (dmean, dcos, dsin))
    np.testing.assert_allclose(np.stack(ds, -2), _direct(dmean, dcos, dsin, tau), rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.stack(dr, -2), _direct_rate(dcos, dsin, tau), rtol=0, atol=1e-14)
    # Reverse mode is its transpose: <bar, J t> = <J^T bar, t> for random cotangents.
    bars = tuple(rng.standard_normal((2, nodes)) for _ in range(6))
    _, pull = jax.vjp(f, mean, cos, sin)
    gm, gc, gs = pull((bars[:3], bars[3:]))
    lhs = sum(np.sum(b * np.asarray(t)) for b, t in zip(bars, (*ds, *dr)))
    rhs = np.sum(gm * dmean) + np.sum(gc * dcos) + np.sum(gs * dsin)
    np.testing.assert_allclose(rhs, lhs, rtol=1e-13)
    # Second order through the rule: the Hessian of q = sum of squared sides along dcos is
    # 2 sum_k (dcos . cos(n tau_k))(tau_k) cos(n tau_k).
    q = lambda c: sum(jnp.sum(x**2) for x in _fourier.at_nodes(mean, c, sin, nodes)[0])  # noqa: E731
    hvp = jax.jvp(jax.grad(q), (cos,), (dcos,))[1]
    along = _direct(np.zeros((2, 3)), dcos, np.zeros_like(dsin), tau)
    np.testing.assert_allclose(hvp, 2 * along @ np.cos(np.outer(tau, np.arange(1, h + 1))), rtol=1e-12, atol=1e-13)

def test_rate_averages_are_the_period_means_of_side_times_rate(rng):
    # W[j, i] = <p_j p_i'> by the trapezoidal rule on the sums term by term (exact for a
    # trigonometric polynomial of degree < nodes), for 1 and 3 harmonics, with broadcast batch
    # axes; `signed_areas` gives the same entries (to rounding: eagerly against one compiled
    # program), and W is antisymmetric.
    nodes = 16
    tau = 2 * np.pi * np.arange(nodes) / nodes
    for h in (1, 3):
        cos = 0.1 * rng.standard_normal((2, 1, 3, h))
        sin = 0.1 * rng.standard_normal((4, 3, h))
        c, s = np.broadcast_arrays(cos, sin)
        p = _direct(np.zeros(c.shape[:-1]), c, s, tau)  # (2, 4, 3, N)
        dp = _direct_rate(c, s, tau)
        expected = np.mean(p[..., :, None, :] * dp[..., None, :, :], axis=-1)
        w = np.asarray(_fourier.rate_averages(cos, sin))
        np.testing.assert_allclose(w, expected, rtol=0, atol=1e-16)
        np.testing.assert_array_equal(w, -np.swapaxes(w, -1, -2))
        pairs = ((0, 1), (1, 2), (2, 0))
        for (j, i), value in zip(pairs, _fourier.signed_areas(jnp.asarray(cos), jnp.asarray(sin), pairs)):
            np.testing.assert_allclose(np.asarray(value), w[..., j, i], rtol=1e-15, atol=1e-18)


def test_peak_bounds_bracket_the_true_peak(rng):
    # `peak` samples from below, `peak_bound` certifies from above: the true maximum of |p|
    # (here on 2^16 points, far finer than either grid) lies between them.
    cos, sin = rng.standard_normal((2, 50, 3))
    fine = np.max(np.abs(_fourier.on_grid(0.0, cos, sin, 1 << 16)), axis=-1)
    low = _fourier.peak(cos, sin, 64)
    high = _fourier.peak_bound(cos, sin, 64)
    assert np.all(low <= fine + 1e-12) and np.all(fine <= high)
    assert np.max(high - low) > 1e-3  # the two grids are coarse: the bracket is not trivially tight


def _true_minimum(c, s):
    """The minimum over `tau` of `sum_n c_n cos(n tau) + s_n sin(n tau)`, independently of
    `_fourier`: every local minimum of a grid of 4096 points (spacing far below the
    polynomial's shortest period `2 pi / h`), polished by Newton's method on the
    derivatives written out, to rounding."""
    n = np.arange(1, len(c) + 1)
    tau = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    p = np.cos(np.outer(tau, n)) @ c + np.sin(np.outer(tau, n)) @ s
    t = tau[(p <= np.roll(p, 1)) & (p <= np.roll(p, -1))]
    for _ in range(8):
        d1 = np.cos(np.outer(t, n)) @ (n * s) - np.sin(np.outer(t, n)) @ (n * c)
        d2 = -(np.cos(np.outer(t, n)) @ (n**2 * c) + np.sin(np.outer(t, n)) @ (n**2 * s))
        t = t - d1 / np.where(d2 > 0, d2, np.inf)  # a step only where the polynomial is convex
    return min(p.min(), (np.cos(np.outer(t, n)) @ c + np.sin(np.outer(t, n)) @ s).min())


def test_certified_minimum_brackets_true_minimum(rng):
    for _ in range(50):
        h = rng.integers(1, 10)
        c, s = rng.normal(size=(1, h)), rng.normal(size=(1, h))
        true_min = _true_minimum(c[0], s[0])
        ok_below, *_ = _fourier.certified_minimum(np.zeros(1), c, s, threshold=true_min - 1e-6)
        ok_above, *_ = _fourier.certified_minimum(np.zeros(1), c, s, threshold=true_min + 1e-6)
        assert ok_below[0] and not ok_above[0]


def test_amplitude_certificate_is_a_lower_bound_and_tight_for_one_harmonic(rng):
    # Random polynomials: wherever `c0 - sum_n |p_n| >= t` certifies `p >= t`, the true
    # minimum (dense grid and Newton polish) is at least `t`.
    for _ in range(200):
        h = rng.integers(1, 6)
        c, s = rng.normal(size=(1, h)), rng.normal(size=(1, h))
        true_min = _true_minimum(c[0], s[0])
        for t in true_min + np.array([-1e-3, -1e-9, 0.0, 1e-9, 1e-3]):
            if _fourier.certified_by_amplitude(np.zeros(1), c, s, threshold=t)[0]:
                assert true_min >= t
    # One harmonic: min = c0 - |p_1| exactly, so the certificate holds just below it and
    # not just above it (beyond its 1e-12 of slack against rounding).
    c0, a, b = 1.3, 0.3, -0.4
    edge = c0 - np.hypot(a, b)
    below = _fourier.certified_by_amplitude(np.array([c0]), np.array([[a]]), np.array([[b]]), threshold=edge - 1e-9)
    above = _fourier.certified_by_amplitude(np.array([c0]), np.array([[a]]), np.array([[b]]), threshold=edge + 1e-9)
    assert below[0] and not above[0]


def test_certified_minimum_from_given_starting_values(rng):
    # `validate` hands over the starting grid's values (`first`) where it has them; the
    # verdicts, minima and their times are those of the evaluation it replaces, for rows
    # proven at once, disproven at once, and refined (thresholds near the true minima).
    h, b = 3, 400
    const, c, s = 1.0 + 0.1 * rng.standard_normal(b), 0.2 * rng.standard_normal((b, h)), 0.2 * rng.standard_normal((b, h))
    start = _fourier.default_grid(h)
    first = _fourier.on_grid(const, c, s, start)
    for t in (0.2, 0.5, np.median(first.min(axis=-1))):
        plain = _fourier.certified_minimum(const, c, s, threshold=t)
        given = _fourier.certified_minimum(const, c, s, threshold=t, start_nodes=start, first=first)
        for x, y in zip(plain, given):
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-15)
    assert 0 < plain[0].sum() < b  # both verdicts occur at the median threshold
    # The values are used, not recomputed: shifted values change the verdict.
    moved = _fourier.certified_minimum(const, c, s, threshold=t, start_nodes=start, first=first - 1.0)
    assert not moved[0].any()
