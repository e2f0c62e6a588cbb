"""The element-by-element dense linear algebra (`trijax._core._linalg`) against numpy's
LAPACK."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from trijax._core._linalg import is_positive_definite, reciprocal, solve_spd, solve_sym3


def _spd(rng, n, batch):
    a = rng.normal(size=(batch, n, n))
    return a @ np.swapaxes(a, -1, -2) / n + 0.1 * np.eye(n)


@pytest.mark.parametrize("n", [3, 6, 9])
def test_positive_definite_is_the_smallest_eigenvalue_above_the_shift(rng, n):
    a = rng.normal(size=(4000, n, n))
    a = a @ np.swapaxes(a, -1, -2) / n  # SPD, smallest eigenvalues spread over a decade or more
    lam = np.linalg.eigvalsh(a)[:, 0]
    # Shifts at the quartiles of the smallest eigenvalue: a quarter to three quarters of the
    # matrices on each side, and matrices as close to the boundary as the sample allows.
    for shift in (0.0, *np.quantile(lam, [0.25, 0.5, 0.75]), -1.0):
        got = np.asarray(is_positive_definite(jnp.asarray(a), shift))
        np.testing.assert_array_equal(got, lam > shift)
    # Indefinite (one eigenvalue pushed just below zero), singular, and NaN: False.
    w, v = np.linalg.eigh(a[:8])
    w[:, 0] = -1e-9 * w[:, -1]
    indefinite = np.einsum("bij,bj,bkj->bik", v, w, v)
    assert not np.asarray(is_positive_definite(jnp.asarray(indefinite))).any()
    assert not bool(is_positive_definite(jnp.zeros((n, n))))
    assert not bool(is_positive_definite(jnp.full((n, n), np.nan)))
    assert bool(is_positive_definite(jnp.eye(n))) and not bool(is_positive_definite(jnp.eye(n), 1.0))


@pytest.mark.parametrize("n", [3, 6])
def test_solves_equal_lapack(rng, n):
    a = _spd(rng, n, 64)
    b = rng.normal(size=(64, n))
    ref = np.linalg.solve(a, b[..., None])[..., 0]
    rows = [[jnp.asarray(a[:, i, j]) for j in range(n)] for i in range(n)]
    x = np.stack(solve_spd(rows, tuple(jnp.asarray(b[:, i]) for i in range(n))), axis=-1)
    np.testing.assert_allclose(x, ref, rtol=1e-10, atol=1e-12)
    if n == 3:
        x3 = np.stack(solve_sym3(rows, tuple(jnp.asarray(b[:, i]) for i in range(3))), axis=-1)
        np.testing.assert_allclose(x3, ref, rtol=1e-10, atol=1e-12)


def test_reciprocal_and_its_derivatives_are_those_of_one_over_x(rng):
    # The value is the division's bit for bit; its derivative rule reuses the value
    # (`-dx / x^2`, `2 dx^2 / x^3`): against the closed forms, in forward and reverse mode,
    # under vmap, and a central difference.
    x = jnp.asarray(rng.uniform(0.2, 3.0, 50) * rng.choice([-1.0, 1.0], 50))
    np.testing.assert_array_equal(np.asarray(reciprocal(x)), np.asarray(1.0 / x))
    first = jax.vmap(jax.grad(reciprocal))(x)
    np.testing.assert_allclose(first, -1.0 / x**2, rtol=1e-15)
    np.testing.assert_allclose(jax.jvp(reciprocal, (x,), (jnp.ones_like(x),))[1], -1.0 / x**2, rtol=1e-15)
    np.testing.assert_allclose(jax.vmap(jax.grad(jax.grad(reciprocal)))(x), 2.0 / x**3, rtol=1e-14)
    h = 1e-6
    np.testing.assert_allclose(first, (1.0 / (x + h) - 1.0 / (x - h)) / (2 * h), rtol=1e-8)
