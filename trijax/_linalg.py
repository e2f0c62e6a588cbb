"""Tiny dense linear algebra written out element by element.

The twist solve is a 3x3 system repeated millions of times (nodes x gaits). Batched LAPACK
calls on the CPU cost far more than the arithmetic, so matrices here are nested tuples of
arrays of the batch shape; the Python loops run at trace time and XLA fuses everything into
one elementwise kernel over the batch.
"""

from __future__ import annotations


def solve_sym3(a, b):
    """Solve `A x = b` for symmetric `A` by LDL^T without pivoting (fine for SPD `A`).

    `a[i][j]` for `j <= i` are read; `b` is a 3-tuple. Returns a 3-tuple.
    """
    d0 = a[0][0]
    l10 = a[1][0] / d0
    l20 = a[2][0] / d0
    d1 = a[1][1] - l10 * l10 * d0
    l21 = (a[2][1] - l20 * l10 * d0) / d1
    d2 = a[2][2] - l20 * l20 * d0 - l21 * l21 * d1
    y0 = b[0]
    y1 = b[1] - l10 * y0
    y2 = b[2] - l20 * y0 - l21 * y1
    x2 = y2 / d2
    x1 = y1 / d1 - l21 * x2
    x0 = y0 / d0 - l10 * x1 - l20 * x2
    return x0, x1, x2
