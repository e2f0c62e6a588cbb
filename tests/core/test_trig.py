"""The vectorised `cos`/`sin` of the hot path (`trijax._core._trig.cos_sin`) against libm."""

import jax
import jax.numpy as jnp
import numpy as np

import trijax  # noqa: F401  (float64)
from trijax._core._trig import cos_sin


def test_cos_sin_matches_libm_and_its_derivative():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-s, s, 20000) for s in (1e-6, 1.0, 4.0, 50.0, 1e4)]
                       + [np.pi / 4 * np.arange(-40, 41), [0.0, 1e-300, -1e-300]])
    c, s = jax.jit(cos_sin)(x)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=2.3e-16)
    grad = jax.jit(jax.vmap(jax.grad(lambda t: 2.0 * cos_sin(t)[0] + 3.0 * cos_sin(t)[1])))(jnp.asarray(x))
    np.testing.assert_allclose(grad, -2.0 * np.sin(x) + 3.0 * np.cos(x), rtol=0, atol=1e-15)
    jvp = jax.jit(lambda t: jax.jvp(cos_sin, (t,), (jnp.ones_like(t),))[1])(jnp.asarray(x))
    np.testing.assert_allclose(jvp[0], -np.sin(x), rtol=0, atol=2.3e-16)
    assert np.isnan(np.asarray(cos_sin(jnp.array([np.nan, np.inf])))).all()


def test_only_the_cpu_takes_the_vectorised_route():
    """Lowered for a GPU (no GPU needed: `jax.export` lowers for any platform), the program
    calls the native `cos`/`sin`; for the CPU it is the polynomial route, which never calls
    them."""
    from jax import export

    f = jax.jit(cos_sin)
    x = jnp.linspace(0.0, 1.0, 8)
    text = {p: export.export(f, platforms=[p])(x).mlir_module() for p in ("cpu", "cuda")}
    assert "stablehlo.cosine" in text["cuda"] and "stablehlo.sine" in text["cuda"]
    assert "stablehlo.cosine" not in text["cpu"] and "stablehlo.sine" not in text["cpu"]
    assert "stablehlo.round_nearest_even" in text["cpu"] and "round" not in text["cuda"]
