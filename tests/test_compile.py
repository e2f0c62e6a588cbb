"""`trijax._compile.classic_jit`: the same function at the top level and under every
transformation (JAX refuses compiler options on a nested jit)."""

import jax
import jax.numpy as jnp
import numpy as np

from trijax._compile import classic_jit


def test_classic_jit_at_top_level_and_nested():
    def f(x, k):
        return jnp.sin(x) * k + x**3

    g = classic_jit(f)
    x = jnp.linspace(0.1, 1.0, 7)
    np.testing.assert_allclose(g(x, 2.0), f(x, 2.0), rtol=1e-15)
    np.testing.assert_allclose(jax.jit(lambda y: g(y, 2.0))(x), f(x, 2.0), rtol=1e-15)
    np.testing.assert_allclose(jax.vmap(lambda y: g(y, 2.0))(x), f(x, 2.0), rtol=1e-15)
    dg = jax.grad(lambda y: jnp.sum(g(y, 2.0)))(x)
    np.testing.assert_allclose(dg, 2.0 * jnp.cos(x) + 3 * x**2, rtol=1e-14)
    closure = jax.jit(lambda: g(x, 3.0))  # traced with concrete arguments: still nested
    np.testing.assert_allclose(closure(), f(x, 3.0), rtol=1e-15)
