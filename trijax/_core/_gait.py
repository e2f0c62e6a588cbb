"""Gaits: periodic side lengths given by their Fourier coefficients.

A gait prescribes the three sides `(k, l, m)` as functions of the fast time `tau` (period
`2*pi`), the seed's eq. (constraints) with `eps * tilde` folded into the coefficients:

    side_i(tau) = mean_i + sum_{n=1..H} cos[i, n-1] cos(n tau) + sin[i, n-1] sin(n tau).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from . import _fourier
from .._precision import as_float64
from .._typing import Array, Coefficients, Float, Sides

# Samples of the peak amplitude (`Gait.amplitude`, `Gait.with_amplitude`).
AMPLITUDE_SAMPLES = 4096


class Gait(eqx.Module):
    """Periodic oscillation of the three sides, stored as Fourier coefficients.

    **Arguments:**

    - `mean`: mean side lengths `(kbar, lbar, mbar)`, shape `(..., 3)`.
    - `cos`, `sin`: coefficients of `cos(n tau)` and `sin(n tau)`, `n = 1..H`, shape
      `(..., 3, H)`, absolute lengths (the seed's `eps * k~` etc.).

    Leading axes are batch axes: a batch of gaits is one `Gait`. Shapes are checked here (also
    under `jit`); values (finiteness, a valid triangle all along the period) are checked by
    `trijax.validate`, which every public entry point runs when called eagerly.
    """

    mean: Float[Array, "... 3"]
    cos: Coefficients
    sin: Coefficients

    def __init__(self, mean, cos, sin=None):
        mean = as_float64(mean, "gait.mean")
        cos = as_float64(cos, "gait.cos")
        sin = jnp.zeros_like(cos) if sin is None else as_float64(sin, "gait.sin")
        if mean.ndim < 1 or mean.shape[-1] != 3:
            raise ValueError(f"gait.mean must have shape (..., 3) (k, l, m); got {mean.shape}")
        for name, c in (("cos", cos), ("sin", sin)):
            if c.ndim < 2 or c.shape[-2] != 3 or c.shape[-1] < 1:
                raise ValueError(
                    f"gait.{name} must have shape (..., 3, H) with H >= 1 harmonics; got {c.shape}"
                )
        if cos.shape != sin.shape:
            raise ValueError(f"gait.cos and gait.sin differ in shape: {cos.shape} vs {sin.shape}")
        if cos.shape[:-2] != mean.shape[:-1]:
            raise ValueError(
                f"batch axes differ: gait.mean {mean.shape} vs gait.cos {cos.shape}"
            )
        self.mean = mean
        self.cos = cos
        self.sin = sin

    @property
    def harmonics(self) -> int:
        return self.cos.shape[-1]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.mean.shape[:-1]

    @property
    def length_scale(self) -> Float[Array, "..."]:
        """The seed's `L`, with `3L = kbar + lbar + mbar` (eq. scales)."""
        return jnp.sum(self.mean, axis=-1) / 3.0

    def sides(self, tau) -> Sides:
        """Side lengths at times `tau` (shape `(N,)`): shape `(..., N, 3)`."""
        return jnp.swapaxes(_fourier.values(self.mean, self.cos, self.sin, jnp.atleast_1d(tau)), -1, -2)

    def rates(self, tau) -> Sides:
        """Side rates `d side / d tau` at times `tau`: shape `(..., N, 3)`."""
        return jnp.swapaxes(_fourier.derivatives(self.cos, self.sin, jnp.atleast_1d(tau)), -1, -2)

    def amplitude(self, samples: int = AMPLITUDE_SAMPLES) -> Float[Array, "..."]:
        """Peak relative side amplitude `max_i max_tau |side_i - mean_i| / mean_i`.

        This is how trijax defines the seed's `eps` for a gait (for the equilateral mean with
        `L = 1` and tilde functions of unit peak it is exactly the seed's `eps`). The maximum
        over `tau` is taken on `samples` equispaced points; it lies below the true peak by at
        most `(pi/samples)^2/2 * sum_n n^2 |c_n|` relative (`_fourier.interpolation_slack`).
        """
        peak = _fourier.peak(self.cos, self.sin, samples, xp=jnp)
        return jnp.max(peak / self.mean, axis=-1)

    def with_amplitude(self, eps, samples: int = AMPLITUDE_SAMPLES) -> "Gait":
        """The same shape of oscillation rescaled to peak relative amplitude `eps`
        (`amplitude(samples)` of the result is `eps`). `eps` may carry batch axes that
        broadcast against the gait's."""
        eps = as_float64(eps, "eps")
        factor = (eps / self.amplitude(samples))[..., None, None]
        cos, sin = factor * self.cos, factor * self.sin
        return Gait(jnp.broadcast_to(self.mean, cos.shape[:-1]), cos, sin)

    def with_harmonics(self, harmonics: int) -> "Gait":
        """The same gait with its coefficients padded by zeros to `harmonics` harmonics."""
        return Gait(self.mean, _fourier.pad_harmonics(self.cos, harmonics), _fourier.pad_harmonics(self.sin, harmonics))

    def reversed(self) -> "Gait":
        """The time-reversed gait `side(-tau)`."""
        return Gait(self.mean, self.cos, -self.sin)

    def relabelled(self, shift: int = 1) -> "Gait":
        """Spheres relabelled `(1,2,3) -> (2,3,1)` (`shift` times): sides `(k,l,m) -> (l,m,k)`."""
        idx = jnp.roll(jnp.arange(3), -shift)
        return Gait(self.mean[..., idx], self.cos[..., idx, :], self.sin[..., idx, :])

    def mirrored(self) -> "Gait":
        """The mirror image, relabelled counter-clockwise: the `k` and `l` rows swapped."""
        idx = jnp.array([1, 0, 2])
        return Gait(self.mean[..., idx], self.cos[..., idx, :], self.sin[..., idx, :])

    def shifted(self, phase) -> "Gait":
        """The same loop started at `tau = phase`: `side(tau + phase)`."""
        n = jnp.arange(1, self.harmonics + 1, dtype=jnp.float64)
        c, s = jnp.cos(n * phase), jnp.sin(n * phase)
        return Gait(self.mean, self.cos * c + self.sin * s, self.sin * c - self.cos * s)


def stack(gaits) -> Gait:
    """Stack a sequence of gaits (same `H`) into one batched `Gait`."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *gaits)
