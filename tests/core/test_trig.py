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


def test_sinc_and_its_derivatives_near_zero():
    """`jnp.sinc`'s derivative just off 0 cancels catastrophically (forward mode gave -311 at
    1e-19); trijax's `sinc` against the closed forms: the quotient in long double away from
    0, the Taylor series `1 - z/6 + z^2/120`, `z = (pi x)^2`, next to it."""
    from trijax._core._trig import sinc

    d1 = jax.grad(sinc)
    d1_fwd = lambda x: jax.jvp(sinc, (x,), (1.0,))[1]  # noqa: E731
    d2 = jax.grad(d1)
    pi = np.longdouble(np.pi)
    for x in (0.0, 1e-19, -1e-17, 1e-15, 1e-10, 1e-6, 1e-3, 0.0999, 0.1001, 0.3, -0.5, 2.5):
        xl = np.longdouble(x)
        if abs(x) < 1e-3:  # series: value, first and second derivative
            z = (pi * xl) ** 2
            want = (1 - z / 6 + z * z / 120, -(pi**2) * xl / 3 * (1 - z / 10), -(pi**2) / 3 * (1 - 3 * z / 10))
        else:
            s, c, px = np.sin(pi * xl), np.cos(pi * xl), pi * xl
            want = (s / px, (px * c - s) / (px * xl), (-(px**2) * s - 2 * px * c + 2 * s) / (px * xl * xl))
        got = (sinc(x), d1(x), d1_fwd(x), d2(x))
        for value, expected in zip(got, (want[0], want[1], want[1], want[2])):
            np.testing.assert_allclose(float(value), float(expected), rtol=1e-12, atol=1e-300)
