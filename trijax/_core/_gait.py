"""Gaits: periodic side lengths given by their Fourier coefficients.

A gait prescribes the three sides `(k, l, m)` as functions of the fast time `tau` (period
`2*pi`), the seed's eq. (constraints) with `eps * tilde` folded into the coefficients:

    side_i(tau) = mean_i + sum_{n=1..H} cos[i, n-1] cos(n tau) + sin[i, n-1] sin(n tau).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _fourier
from .. import _checks as checks
from .._precision import as_float64, on_host, stack_on_host
from ._shapes import row_label
from .._typing import Array, Coefficients, Float, Sides

# Samples of the peak amplitude (`Gait.amplitude`, `Gait.with_amplitude`).
AMPLITUDE_SAMPLES = 4096


class Gait(eqx.Module):
    """Periodic oscillation of the three sides, stored as Fourier coefficients.

    **Arguments:**

    - `mean`: mean side lengths `(kbar, lbar, mbar)`, shape `(..., 3)`.
    - `cos`, `sin`: coefficients of `cos(n tau)` and `sin(n tau)`, `n = 1..H`, shape
      `(..., 3, H)`, absolute lengths (the seed's `eps * k~` etc.).

    Leading axes are batch axes: a batch of gaits is one `Gait`; the batch axes of `mean`,
    `cos` and `sin` broadcast (one mean for a batch of oscillations). Shapes are checked here
    (also under `jit`); values (finiteness, a valid triangle all along the period) are
    checked by `trijax.validate`, which every public entry point runs when called eagerly.

    **Arithmetic** acts on the oscillation about the mean: `f * gait` scales it (`f` a number
    or an array over the batch), `gait_a + gait_b` superposes two oscillations about the same
    mean (harmonics padded to the larger count), `-gait` is the oscillation reversed in sign.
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
        if cos.shape[-1] != sin.shape[-1]:
            raise ValueError(f"gait.cos and gait.sin differ in harmonics: {cos.shape} vs {sin.shape}")
        try:  # batch axes broadcast: one mean for a batch of oscillations, and so on
            batch = jnp.broadcast_shapes(mean.shape[:-1], cos.shape[:-2], sin.shape[:-2])
        except ValueError:
            raise ValueError(
                f"batch axes differ and do not broadcast: gait.mean {mean.shape}, gait.cos {cos.shape}, "
                f"gait.sin {sin.shape}"
            ) from None
        mean = jnp.broadcast_to(mean, batch + mean.shape[-1:])
        cos = jnp.broadcast_to(cos, batch + cos.shape[-2:])
        sin = jnp.broadcast_to(sin, batch + sin.shape[-2:])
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
        tau = as_float64(tau, "tau")
        checks.values(None, None, tau=tau)
        return _sides_at(self.mean, self.cos, self.sin, tau)

    def rates(self, tau) -> Sides:
        """Side rates `d side / d tau` at times `tau`: shape `(..., N, 3)`."""
        tau = as_float64(tau, "tau")
        checks.values(None, None, tau=tau)
        return _rates_at(self.cos, self.sin, tau)

    def amplitude(self, samples: int = AMPLITUDE_SAMPLES) -> Float[Array, "..."]:
        """Peak relative side amplitude `max_i max_tau |side_i - mean_i| / mean_i`.

        This is how trijax defines the seed's `eps` for a gait (for the equilateral mean with
        `L = 1` and tilde functions of unit peak it is exactly the seed's `eps`). The maximum
        over `tau` is taken on `samples` equispaced points; it lies below the true peak by at
        most `(pi/samples)^2/2 * sum_n n^2 |c_n|` relative (`_fourier.interpolation_slack`).
        """
        return _relative_peak(self.mean, self.cos, self.sin, checks.integer("samples", samples))

    def with_amplitude(self, eps, samples: int = AMPLITUDE_SAMPLES) -> "Gait":
        """The same shape of oscillation rescaled to peak relative amplitude `eps`
        (`amplitude(samples)` of the result is `eps`). `eps` may carry batch axes that
        broadcast against the gait's. Called eagerly, `eps` must be finite and `>= 0`, and
        the gait must oscillate (a rigid triangle has no shape to rescale: `0/0`)."""
        eps = as_float64(eps, "eps")
        peak = self.amplitude(samples)
        checks.values(None, ">= 0", eps=eps)
        if not _is_traced(eps, peak):
            batch = np.broadcast_shapes(np.shape(peak), np.shape(eps))
            flat = np.broadcast_to(np.asarray(peak), batch).reshape(-1)
            if not (flat > 0).all():
                i = int(np.argmin(flat > 0))
                where = row_label("gait", i, batch)
                raise ValueError(f"with_amplitude: {where} does not oscillate (amplitude 0): no shape to rescale")
        return Gait(*_rescaled(self.mean, self.cos, self.sin, eps, peak))

    def with_harmonics(self, harmonics: int) -> "Gait":
        """The same gait with its coefficients padded by zeros to `harmonics` harmonics."""
        checks.integer("harmonics", harmonics)
        return Gait(self.mean, _fourier.pad_harmonics(self.cos, harmonics), _fourier.pad_harmonics(self.sin, harmonics))

    # -- arithmetic on the oscillation -------------------------------------------------

    # numpy arrays on the left of `*` defer to `Gait.__rmul__` instead of broadcasting.
    __array_ufunc__ = None

    def __mul__(self, factor) -> "Gait":
        f = as_float64(factor, "gait scale factor")
        checks.values(None, None, **{"gait scale factor": f})
        f = f[..., None, None]
        return Gait(self.mean, f * self.cos, f * self.sin)

    __rmul__ = __mul__

    def __truediv__(self, factor) -> "Gait":
        f = as_float64(factor, "gait divisor")
        checks.values(None, None, **{"gait divisor": f})
        if not isinstance(f, jax.core.Tracer) and (np.asarray(f) == 0).any():  # not "an infinite factor"
            raise ValueError(f"gait divisor must be non-zero, got {np.asarray(f).tolist()}")
        return self * (1.0 / f)

    def __neg__(self) -> "Gait":
        return Gait(self.mean, -self.cos, -self.sin)

    def __add__(self, other) -> "Gait":
        if not isinstance(other, Gait):
            return NotImplemented
        if not _is_traced(self.mean, other.mean):
            a, b = np.asarray(self.mean), np.asarray(other.mean)
            if a.shape[-1:] != b.shape[-1:] or not np.allclose(a, b, rtol=1e-12, atol=0.0):
                raise ValueError("gait + gait superposes oscillations about one mean; the means differ "
                                 f"({a.tolist()} vs {b.tolist()}): change one mean first")
        h = max(self.harmonics, other.harmonics)
        x, y = self.with_harmonics(h), other.with_harmonics(h)
        return Gait(self.mean, x.cos + y.cos, x.sin + y.sin)

    def __sub__(self, other) -> "Gait":
        if not isinstance(other, Gait):
            return NotImplemented
        return self + (-other)

    def reversed(self) -> "Gait":
        """The time-reversed gait `side(-tau)`."""
        return Gait(self.mean, self.cos, -self.sin)

    def relabelled(self, shift: int = 1) -> "Gait":
        """Spheres relabelled `(1,2,3) -> (2,3,1)` (`shift` times): sides `(k,l,m) -> (l,m,k)`."""
        if not isinstance(shift, jax.core.Tracer):
            checks.integer("shift", shift, minimum=None)
        if isinstance(shift, jax.core.Tracer):
            return self._sides_in_order(jnp.roll(jnp.arange(3), -shift))
        return self._sides_in_order(np.roll(np.arange(3), -int(shift)))

    def mirrored(self) -> "Gait":
        """The mirror image, relabelled counter-clockwise: the `k` and `l` rows swapped."""
        return self._sides_in_order(np.array([1, 0, 2]))

    def _sides_in_order(self, idx) -> "Gait":
        """The sides taken in the order `idx` (on the host where `idx` and the gait are
        concrete: eager indexing compiles a program per shape)."""
        take = (lambda fn, a: fn(a)) if isinstance(idx, jax.core.Tracer) else on_host
        return Gait(take(lambda a: a[..., idx], self.mean), take(lambda a: a[..., idx, :], self.cos),
                    take(lambda a: a[..., idx, :], self.sin))

    def shifted(self, phase) -> "Gait":
        """The same loop started at `tau = phase`: `side(tau + phase)`."""
        checks.values(None, None, phase=phase)
        return Gait(self.mean, *_shift(self.cos, self.sin, as_float64(phase, "phase")))


# The methods' arithmetic, one compiled program each: called eagerly (figures, scripts,
# tests), the operations written out would each be compiled on their own, per shape.


@jax.jit
def _sides_at(mean, cos, sin, tau):
    return jnp.swapaxes(_fourier.values(mean, cos, sin, jnp.atleast_1d(tau)), -1, -2)


@jax.jit
def _rates_at(cos, sin, tau):
    return jnp.swapaxes(_fourier.derivatives(cos, sin, jnp.atleast_1d(tau)), -1, -2)


@functools.partial(jax.jit, static_argnums=3)
def _relative_peak(mean, cos, sin, samples):
    return jnp.max(_fourier.peak(cos, sin, samples, xp=jnp) / mean, axis=-1)


@jax.jit
def _rescaled(mean, cos, sin, eps, peak):
    factor = (eps / peak)[..., None, None]
    cos, sin = factor * cos, factor * sin
    return jnp.broadcast_to(mean, cos.shape[:-1]), cos, sin


@jax.jit
def _shift(cos, sin, phase):
    n = jnp.arange(1, cos.shape[-1] + 1, dtype=jnp.float64)
    c, s = jnp.cos(n * phase), jnp.sin(n * phase)
    return cos * c + sin * s, sin * c - cos * s


def check_finite(gait: Gait, label: str = "gait") -> None:
    """`ValueError` "{label}[row]: non-finite value in gait.{field}" for the first batch row of
    a concrete `gait` holding a NaN or an infinity (`validate`'s first check, and the doors
    that take a gait without validating it). Traced fields pass: they are checked where they
    are used (`_guard`)."""
    for field, item in (("mean", 1), ("cos", 2), ("sin", 2)):
        x = getattr(gait, field)
        if isinstance(x, jax.core.Tracer):
            continue
        arr = np.asarray(x, dtype=np.float64)
        batch = arr.shape[: arr.ndim - item]
        bad = ~np.isfinite(arr.reshape((int(np.prod(batch)), -1))).all(axis=-1)
        if bad.any():
            raise ValueError(f"{row_label(label, int(np.argmax(bad)), batch)}: non-finite value in gait.{field}")


def stack(gaits) -> Gait:
    """Stack a sequence of gaits (same `H`; `with_harmonics` pads) into one batched `Gait`."""
    if isinstance(gaits, Gait) or not hasattr(gaits, "__iter__"):
        raise ValueError(f"stack_gaits needs a sequence of trijax.Gait (a list), got one {type(gaits).__name__}")
    gaits = list(gaits)
    if not gaits or not all(isinstance(g, Gait) for g in gaits):
        raise ValueError(f"stack_gaits needs a non-empty sequence of trijax.Gait, got "
                         f"{[type(g).__name__ for g in gaits] or 'nothing'}")
    shapes = {(g.mean.shape, g.cos.shape) for g in gaits}
    if len(shapes) > 1:
        raise ValueError(f"stack_gaits needs gaits of one shape (pad with Gait.with_harmonics), got "
                         f"{sorted(str(c) for _, c in shapes)} (cos)")
    return jax.tree_util.tree_map(lambda *xs: stack_on_host(xs), *gaits)


def _is_traced(*xs) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in xs)
