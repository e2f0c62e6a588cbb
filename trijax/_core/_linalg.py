"""Tiny dense linear algebra written out element by element.

The twist solve is a 3x3 system repeated millions of times (nodes x gaits). Batched LAPACK
calls on the CPU cost far more than the arithmetic, so matrices here are nested tuples of
arrays of the batch shape; the Python loops run at trace time and XLA fuses everything into
one elementwise kernel over the batch.
"""

from __future__ import annotations

import jax


@jax.custom_jvp
def reciprocal(x):
    """`1 / x`, whose derivative `-dx (1/x)^2` reuses the value: JAX's rule for `1 / x`
    divides again (`dx / x^2`), and divisions are the slow elementwise operations on the
    CPU, in the forward pass and more so in derivatives. Where the same `x` is inverted in
    several places, XLA computes the one division once."""
    return 1.0 / x


@reciprocal.defjvp
def _reciprocal_jvp(primals, tangents):
    r = reciprocal(primals[0])
    return r, -tangents[0] * r * r


def solve_sym3(a, b):
    """Solve `A x = b` for symmetric `A` by LDL^T without pivoting (fine for SPD `A`).

    `a[i][j]` for `j <= i` are read; `b` is a 3-tuple. Returns a 3-tuple. The three pivots
    are inverted once and every other division is a product: divisions are the slow
    operations here, in the forward pass and even more in its derivative (`d(1/x) =
    -dx / x^2` costs no further division once `1/x` is known).
    """
    r0 = reciprocal(a[0][0])
    l10 = a[1][0] * r0
    l20 = a[2][0] * r0
    d1 = a[1][1] - l10 * a[1][0]
    r1 = reciprocal(d1)
    l21 = (a[2][1] - l20 * a[1][0]) * r1
    r2 = reciprocal(a[2][2] - l20 * a[2][0] - l21 * l21 * d1)
    y1 = b[1] - l10 * b[0]
    y2 = b[2] - l20 * b[0] - l21 * y1
    x2 = y2 * r2
    x1 = y1 * r1 - l21 * x2
    x0 = b[0] * r0 - l10 * x1 - l20 * x2
    return x0, x1, x2


def _ldl(a, n):
    """The LDL^T factorisation without pivoting of the symmetric `n x n` matrix `a`
    (`a[i][j]` for `j <= i` read, each an array of the batch shape): the unit lower factor
    `low[i][j]` (`j < i`), the pivots `d` and their inverses."""
    low = [[None] * n for _ in range(n)]
    d_inv = [None] * n
    d = [None] * n
    for i in range(n):
        for j in range(i):
            s = a[i][j]
            for k in range(j):
                s = s - low[i][k] * low[j][k] * d[k]
            low[i][j] = s * d_inv[j]
        s = a[i][i]
        for k in range(i):
            s = s - low[i][k] * low[i][k] * d[k]
        d[i] = s
        d_inv[i] = reciprocal(s)
    return low, d, d_inv


def solve_spd(a, b):
    """Solve `A x = b` for symmetric positive definite `A` of any small size `n` by LDL^T
    without pivoting, element by element (`a[i][j]` for `j <= i` are read, `b` an
    `n`-tuple; returns an `n`-tuple). The sphere-spin solve uses it for its 6x6 system;
    `solve_sym3` is the hand-unrolled 3x3 case of the hot path."""
    n = len(b)
    low, _, d_inv = _ldl(a, n)
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - low[i][k] * y[k]
        y[i] = s
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i] * d_inv[i]
        for k in range(i + 1, n):
            s = s - low[k][i] * x[k]
        x[i] = s
    return tuple(x)


@jax.jit  # eagerly (validation), one program rather than one per pivot operation
def is_positive_definite(a, shift=0.0):
    """True where the symmetric matrix `a` (`(..., n, n)`, lower triangle read) minus
    `shift * I` is positive definite, elementwise over the batch: every pivot of its LDL^T
    factorisation without pivoting is positive (Sylvester's criterion: the pivots are the
    ratios of consecutive leading principal minors). Equivalent to `min eig(a) > shift`,
    without a batched eigensolver (on the CPU a LAPACK call per matrix, thousands of times
    the arithmetic of a 6x6). A pivot that is not positive (or NaN) gives False."""
    n = a.shape[-1]
    _, d, _ = _ldl([[a[..., i, j] - (shift if i == j else 0.0) for j in range(i + 1)] for i in range(n)], n)
    ok = d[0] > 0
    for pivot in d[1:]:
        ok = ok & (pivot > 0)
    return ok
