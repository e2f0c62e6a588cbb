"""`cos` and `sin` together, as vectorisable float64 arithmetic.

On the CPU, XLA evaluates `cos` and `sin` of float64 arrays as scalar libm calls, one
element at a time, and it recomputes them inside every kernel that reads them. The
per-period map needs `exp(i theta)` at every node: in its gradient that became about 20
libm calls per node. Here the same functions are written with the classical algorithm of
fdlibm/musl (Cody-Waite reduction by `pi/2`, minimax polynomials on `[-pi/4, pi/4]`), in
plain multiply-adds that XLA vectorises and may duplicate cheaply; the derivative reuses
the values (`d cos = -sin dx`, `d sin = cos dx`).

Only the CPU takes this route (`jax.lax.platform_dependent`); other platforms use their
native functions.

Accuracy: within a few ulp of libm for `|x| < 1e5` (the reduction carries `pi/2` to 85
bits); the arguments in trijax are angles of a few turns.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from ._fusion import in_pairs

_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # pi/2 - _PIO2_1

# fdlibm's __kernel_sin / __kernel_cos coefficients (|error| < 2^-58 on [-pi/4, pi/4]).
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _kernels(x, y):
    """`(sin, cos)` of `x + y`, `|x| <= pi/4`, `y` the tail of the reduced argument."""
    z = x * x
    w = z * z
    r = _S[1] + z * (_S[2] + z * _S[3]) + z * w * (_S[4] + z * _S[5])
    v = z * x
    sin = x - ((z * (0.5 * y - v * r) - y) - v * _S[0])
    r = z * (_C[0] + z * (_C[1] + z * _C[2])) + w * w * (_C[3] + z * (_C[4] + z * _C[5]))
    hz = 0.5 * z
    w = 1.0 - hz
    cos = w + (((1.0 - w) - hz) + (z * r - x * y))
    return sin, cos


def _vectorised(x):
    n = jnp.round(x * _INV_PIO2)
    r = x - n * _PIO2_1
    w = n * _PIO2_1T
    hi = r - w
    lo = (r - hi) - w
    s, c = _kernels(hi, lo)
    q = n - 4.0 * jnp.floor(0.25 * n)  # quadrant, 0..3
    cos = jnp.where(q == 0, c, jnp.where(q == 1, -s, jnp.where(q == 2, -c, s)))
    sin = jnp.where(q == 0, s, jnp.where(q == 1, c, jnp.where(q == 2, -s, -c)))
    return cos, sin


def _native(x):
    return jnp.cos(x), jnp.sin(x)


@jax.custom_jvp
def cos_sin(x):
    """`(cos x, sin x)` for a float64 array `x`: the vectorised algorithm above on the CPU,
    the platform's own `cos` and `sin` elsewhere (a GPU evaluates them natively and in
    parallel), chosen when the program is lowered for its platform."""
    return jax.lax.platform_dependent(x, cpu=_vectorised, default=_native)


@cos_sin.defjvp
def _cos_sin_jvp(primals, tangents):
    x = primals[0]
    # In a derivative both values are read by several kernels (the rotation, its tangent,
    # its transpose): computed once, as one complex pair (`_fusion.in_pairs`), which made
    # the per-period map's gradient faster. The forward pass keeps the plain pair: packed
    # there, it measured slower (README, "Where the time goes").
    c, s = in_pairs(cos_sin(x), x * 0.0 + 1.0)
    return (c, s), (-s * tangents[0], c * tangents[0])


# sinc(x) = sum_k (-1)^k (pi x)^(2k) / (2k+1)!, to k = 7: for |pi x| <= 0.1 pi the first
# omitted term is below 1e-22 of the sum.
_SINC_SERIES = tuple((-1.0) ** k / float(math.factorial(2 * k + 1)) for k in range(8))
_SINC_SMALL = 0.1


def sinc(x):
    """`sin(pi x) / (pi x)` (1 at 0), with derivatives of every order correct near 0.

    `jnp.sinc` is exact at `x = 0`, but its derivative just off 0 comes from the quotient
    rule and cancels catastrophically: `d sinc(1e-19)/dx` was -311 by forward mode and
    `d sinc(1e-17)/dx` -12.6 by reverse mode, where the true value is `-(pi^2/3) x`. The
    per-period map's rotation `delta` of a mirror-symmetric (straight) gait is zero to
    rounding, exactly there. Here `|x| < 0.1` takes the Taylor series (a polynomial, whose
    derivatives are exact) and only larger `|x|` the quotient.
    """
    x = jnp.asarray(x)
    small = jnp.abs(x) < _SINC_SMALL
    xs = jnp.where(small, 0.0, x)  # the quotient never sees a small x, nor its derivative
    quotient = jnp.sin(jnp.pi * xs) / (jnp.pi * jnp.where(small, 1.0, xs))
    z = (jnp.pi * jnp.where(small, x, 0.0)) ** 2
    series = _SINC_SERIES[-1]
    for c in reversed(_SINC_SERIES[:-1]):
        series = c + z * series
    return jnp.where(small, series, quotient)
