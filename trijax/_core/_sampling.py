"""Random valid gaits: `random_gaits`.

**The distribution.** A gait's oscillation has `6H` coefficients (`cos`, `sin` of the three
sides over `H` harmonics). `random_gaits` draws them independently from centred normal
distributions whose standard deviation depends only on the harmonic `n` (the *spectrum*:
`"flat"`, all equal; `"decaying"`, proportional to `1/n`; or any `H` positive weights), so
the direction of the coefficient vector is uniform on the (spectrum-weighted) sphere: no
side, phase or time origin is preferred. Each draw is then scaled to a peak relative side
amplitude (`Gait.amplitude`): exactly `eps` (`amplitude="fixed"`), or uniform in
`(0, eps]` (`amplitude="uniform"`). Draws that are not valid for the robot
(`trijax.is_valid`: contact, triangle inequalities with margin, definiteness) are rejected,
so the result is this distribution conditioned on validity; the acceptance rate is
reported when it is too low to finish.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from ._gait import Gait
from ._robot import Robot
from ._validate import DEFAULT_TRIANGLE_MARGIN, is_valid

SPECTRA = ("flat", "decaying")
AMPLITUDES = ("fixed", "uniform")
_ROUND = 512  # gaits drawn per round: bounded memory for the peak samples


def _weights(spectrum, harmonics: int) -> np.ndarray:
    if isinstance(spectrum, str):
        if spectrum == "flat":
            return np.ones(harmonics)
        if spectrum == "decaying":
            return 1.0 / np.arange(1, harmonics + 1)
        raise ValueError(f"unknown spectrum {spectrum!r}; choose one of {SPECTRA} or pass {harmonics} weights")
    w = np.asarray(spectrum, dtype=np.float64)
    if w.shape != (harmonics,) or not np.all(np.isfinite(w)) or not np.all(w > 0):
        raise ValueError(f"spectrum must be {SPECTRA} or {harmonics} positive finite weights, got {spectrum!r}")
    return w


@functools.partial(jax.jit, static_argnames=("count", "harmonics", "uniform"))
def _draw(key, mean, weights, eps, robot, margin, *, count: int, harmonics: int, uniform: bool):
    k1, k2, k3 = jax.random.split(key, 3)
    shape = (count, 3, harmonics)
    raw = Gait(mean, weights * jax.random.normal(k1, shape), weights * jax.random.normal(k2, shape))
    peak = eps * jax.random.uniform(k3, (count,), minval=0.0, maxval=1.0) if uniform else jnp.full((count,), eps)
    # (0, eps]: a zero draw of the uniform amplitude would be the rigid triangle.
    peak = jnp.where(peak > 0, peak, eps)
    gaits = raw.with_amplitude(peak)
    return gaits, is_valid(gaits, robot, triangle_margin=margin)


def random_gaits(
    key,
    n: int,
    *,
    mean=(1.0, 1.0, 1.0),
    harmonics: int = 2,
    eps: float = 0.1,
    robot: Robot | None = None,
    spectrum="flat",
    amplitude: str = "fixed",
    triangle_margin: float = DEFAULT_TRIANGLE_MARGIN,
    max_draws: int | None = None,
) -> Gait:
    """`n` random gaits, all valid for `robot` (module docstring), as one batched `Gait` of
    batch shape `(n,)`; reproducible from the PRNG `key`.

    - `mean`: the mean sides `(kbar, lbar, mbar)`; `harmonics`: `H`.
    - `eps`: peak relative side amplitude (`amplitude="fixed"`) or its upper end
      (`"uniform"`).
    - `robot`: validity is checked for its radius and model (default `tj.Robot()`).
    - `spectrum`: `"flat"`, `"decaying"` (`1/n`) or `H` weights of the harmonics.
    - `max_draws`: give up (a `ValueError` with the acceptance rate) after this many draws
      (default `max(100 n, 10^5)`).
    """
    key = checks.key(key)
    robot = Robot() if robot is None else robot
    if not isinstance(robot, Robot):
        raise ValueError(f"robot must be a trijax.Robot, got {type(robot).__name__}")
    if robot.collinear:
        raise ValueError("random_gaits draws triangles; for a collinear robot build gaits with trijax.collinear_gait")
    checks.integer("n", n)
    checks.integer("harmonics", harmonics)
    mean = np.asarray(mean, dtype=np.float64)
    if mean.shape != (3,) or not np.all(np.isfinite(mean)) or not np.all(mean > 0):
        raise ValueError(f"mean must be three positive finite side lengths, got {mean.tolist()}")
    checks.number("eps", eps, "(0, 1)")
    if amplitude not in AMPLITUDES:
        raise ValueError(f"unknown amplitude {amplitude!r}; choose one of {AMPLITUDES}")
    checks.number("triangle_margin", triangle_margin, ">= 0")
    weights = jnp.asarray(_weights(spectrum, int(harmonics)))
    limit = max(100 * int(n), 100_000) if max_draws is None else int(max_draws)
    kept_mean, kept_cos, kept_sin = [], [], []
    have, drawn, round_ = 0, 0, 0
    while have < n:
        if drawn >= limit:
            raise ValueError(
                f"random_gaits: only {have} of {drawn} draws were valid for mean {mean.tolist()}, eps {eps:g}, "
                f"R = {float(robot.radius):g} ({robot.model.name}); lower eps or the radius"
            )
        gaits, ok = _draw(jax.random.fold_in(key, round_), jnp.asarray(mean), weights, jnp.asarray(float(eps)),
                          robot, jnp.asarray(float(triangle_margin)), count=_ROUND, harmonics=int(harmonics),
                          uniform=amplitude == "uniform")
        idx = np.nonzero(np.asarray(ok))[0][: n - have]
        kept_mean.append(np.asarray(gaits.mean)[idx])
        kept_cos.append(np.asarray(gaits.cos)[idx])
        kept_sin.append(np.asarray(gaits.sin)[idx])
        have += idx.size
        drawn += _ROUND
        round_ += 1
    return Gait(np.concatenate(kept_mean), np.concatenate(kept_cos), np.concatenate(kept_sin))
