"""Several results of one elementwise computation, computed in one kernel.

XLA's CPU compiler fuses an elementwise producer into every consumer that reads it, so a
computation with several outputs (the twist solve's four, its adjoint's six) becomes one
kernel per output, each recomputing everything the outputs share (it made no multi-output
loop fusion of them in jaxlib 0.10.2), and it removes `lax.optimization_barrier` before
fusing (its pass `cse_barrier_expander`). It does not duplicate an expensive instruction,
such as a division, into several consumers: that instruction ends a kernel and its result
is written once. `in_pairs` packs two results into one complex array divided by `1 + 0i`,
so that both come out of one kernel that computes their shared work once; the consumers
read the real and imaginary parts.

The division by exactly `1 + 0i` leaves finite parts unchanged (a zero may lose its sign);
an infinite part makes its partner NaN, where the computation has failed already. The
`one` must be a run-time value, or XLA folds the division away.

Used where it measured faster: the twist adjoint's six cotangents (`_adjoint`), the
rotation's `cos`/`sin` in their derivative rule (`_trig`) and the six entries of the rigid
mobility before they are stacked into a matrix (`_noise/_mobility`: stacked as they came,
XLA fused the stacking with all nine entries' solves into one slow kernel); the
forward twist, and the rotation in the forward pass, packed the same way ran slower or no
faster (README, "Where the time goes" and "Thermal noise").
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def in_pairs(values, one):
    """`values` (an even number of real arrays of one shape), each pair computed in one
    kernel; `one` an array equal to 1 that XLA cannot fold (`k / k` for a side `k > 0`, or
    `x * 0 + 1` for a finite `x`)."""
    divisor = jax.lax.complex(one, jnp.zeros_like(one))
    pairs = [jax.lax.complex(values[i], values[i + 1]) / divisor for i in range(0, len(values), 2)]
    return [part for p in pairs for part in (jnp.real(p), jnp.imag(p))]
