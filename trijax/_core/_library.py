"""Named gaits: the seed's examples, for an equilateral mean triangle of side `L`.

Amplitudes are absolute (`eps * L`), phases as in the seed's section "Examples of
rectilinear self-propulsion" and its remarks on pure rotation.
"""

from __future__ import annotations

import numpy as np

from .. import _checks as checks
from ._gait import Gait


def _gait(cos, sin, length):
    return Gait(np.full(3, float(length)), np.asarray(cos, float), np.asarray(sin, float))


def _check(what: str, eps, length, eps2=None, phase=0.0) -> None:
    """`ValueError` unless the amplitudes are numbers, finite and `>= 0` (a NaN gait, or a
    stroke flipped by a negative one), the side length a finite positive number and the
    phase a finite number."""
    checks.number(f"{what}: eps", eps, ">= 0")
    if eps2 is not None:
        checks.number(f"{what}: eps2", eps2, ">= 0")
    checks.number(f"{what}: length", length, "> 0")
    checks.number(f"{what}: phase", phase, None)


def isosceles_gait(eps: float = 0.1, length: float = 1.0) -> Gait:
    """Isosceles oscillations `k~ = l~ = eps cos tau`, `m~ = eps sin tau` (`k~ = l~ != m~`).

    Mirror symmetric about the body x-axis: no rotation, motion along sphere 1's axis.
    """
    _check("isosceles_gait", eps, length)
    a = eps * length
    return _gait([[a], [a], [0.0]], [[0.0], [0.0], [a]], length)


def travelling_wave_gait(eps: float = 0.1, length: float = 1.0) -> Gait:
    """A wave running round the triangle: `side_j = L + eps L cos(tau - 2 pi j / 3)`, j = 0, 1, 2
    for (k, l, m). Three-fold symmetric, so at leading order it only rotates."""
    _check("travelling_wave_gait", eps, length)
    ph = 2 * np.pi * np.arange(3) / 3
    a = eps * length
    return _gait((a * np.cos(ph))[:, None], (a * np.sin(ph))[:, None], length)


def fixed_angle_gait(eps: float = 0.1, length: float = 1.0, exact: bool = False, harmonics: int = 12) -> Gait:
    """The seed's fixed-angle example (`phi~ = 0`, angle `pi/3` between sides `k` and `l`):
    `k = L + eps L cos tau`, `l = L + eps L sin tau` and

    - `exact=False` (default, the seed's first-order sense): `m~ = (k~ + l~)/2`, the law of
      cosines linearised at the equilateral triangle, so the mean triangle stays equilateral
      and the angle is fixed to first order in `eps`;
    - `exact=True`: `m = sqrt(k^2 + l^2 - k l)`, the angle fixed exactly, represented by its
      first `harmonics` Fourier modes (truncation error below 1e-13 relative at 12 harmonics
      for `eps <= 0.3`); its mean `m` exceeds `L` by `O(eps^2)`.
    """
    _check("fixed_angle_gait", eps, length)
    checks.integer("fixed_angle_gait: harmonics", harmonics)
    if harmonics > 511:  # the 1024-point transform below has 511 harmonics below Nyquist
        raise ValueError(f"fixed_angle_gait: harmonics must be at most 511, got {harmonics}")
    if not exact:
        a = eps * length
        return _gait([[a], [0.0], [a / 2]], [[0.0], [a], [a / 2]], length)
    n = 1024
    tau = 2 * np.pi * np.arange(n) / n
    k = length * (1 + eps * np.cos(tau))
    l = length * (1 + eps * np.sin(tau))
    m = np.sqrt(k * k + l * l - k * l)
    spec = np.fft.rfft(np.stack([k, l, m]), axis=-1) / n
    mean = spec[:, 0].real
    cos = 2 * spec[:, 1 : harmonics + 1].real
    sin = -2 * spec[:, 1 : harmonics + 1].imag
    cos[:2, 1:] = 0.0  # k and l are exactly single-harmonic
    sin[:2, 1:] = 0.0
    return Gait(mean, cos, sin)


def collinear_gait(mean=(1.0, 1.0), cos=None, sin=None) -> Gait:
    """A gait of the collinear robot (`Robot(collinear=True)`) from its two arms: `mean`
    `(..., 2)` the mean arms `(l, m)` (spheres 1-2 and 2-3), `cos`/`sin` `(..., 2, H)`
    their Fourier coefficients (default: none, a rigid robot). Returns the `Gait` with
    `k = l + m` exactly, coefficient by coefficient."""
    mean = np.asarray(mean, float)
    if mean.shape[-1:] != (2,):
        raise ValueError(f"collinear_gait: mean must hold the two arms (l, m), got shape {mean.shape}")
    cos = np.zeros(mean.shape + (1,)) if cos is None else np.asarray(cos, float)
    sin = np.zeros_like(cos) if sin is None else np.asarray(sin, float)
    if cos.shape[-2:-1] != (2,) or sin.shape != cos.shape:
        raise ValueError(f"collinear_gait: cos and sin must have shape (..., 2, H), got {cos.shape} and {sin.shape}")
    full = lambda x, axis: np.concatenate([x.sum(axis=axis, keepdims=True), x], axis=axis)  # noqa: E731
    return Gait(full(mean, -1), full(cos, -2), full(sin, -2))


def najafi_golestanian_gait(eps: float = 0.1, phase: float = np.pi / 2, length: float = 1.0, eps2=None) -> Gait:
    """The classical stroke of the collinear swimmer: arms `l = L + eps L cos(tau)` and
    `m = L + eps2 L cos(tau - phase)` (`eps2 = eps` by default), sphere 2 in the middle."""
    _check("najafi_golestanian_gait", eps, length, eps2=eps2, phase=phase)
    a, b = eps * length, (eps if eps2 is None else eps2) * length
    return collinear_gait((length, length), [[a], [b * np.cos(phase)]], [[0.0], [b * np.sin(phase)]])


_GENERIC_COS = np.array([[1.0, 0.2], [0.3, 0.0], [-0.5, 0.1]])
_GENERIC_SIN = np.array([[0.0, -0.1], [0.8, 0.2], [0.4, 0.0]])


def generic_gait(eps: float = 0.1, length: float = 1.0) -> Gait:
    """A generic two-harmonic gait with no symmetry (it both translates and rotates), of
    peak relative side amplitude `eps` as `Gait.amplitude` measures it."""
    _check("generic_gait", eps, length)
    return _gait(_GENERIC_COS, _GENERIC_SIN, length).with_amplitude(eps)


SEED_GAITS = {
    "isosceles": isosceles_gait,
    "fixed-angle": fixed_angle_gait,
    "travelling-wave": travelling_wave_gait,
    "generic": generic_gait,
}
