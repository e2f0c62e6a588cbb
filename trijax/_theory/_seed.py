"""The seed's closed forms, corrected: `paper_surrogate`.


**The seed's surrogate** (its eqs. A-B, D, eqn-X-theta, eqn-X-final, circle, V), for an
equilateral mean triangle of side `L` at first order in `delta = 3R/(4L)`:

    V_bar = (delta L / 9) (A a^ + B a^'),   Omega = D,   |V_bar| = delta L sqrt(A^2 + B^2) / 9,

with (absolute coefficients, so `eps` is folded in; `w_xy = <x~ y~_tau>` in units of `L^2`)

    A = (sqrt3/2) <(l~ + k~) m~_tau>        = (sqrt3/2) (w_lm - w_mk)          (as printed)
    B = (1/2) <l~ m~_tau + m~ k~_tau - 2 k~ l~_tau>                            (printed: opposite sign)
    D = +(4/(3 sqrt3)) <l~ m~_tau + k~ l~_tau + m~ k~_tau>                     (printed: opposite sign)

**Corrections to the printed text** (found by the full simulation and confirmed by
re-deriving; `tests/theory/test_seed.py` checks each):

1. eq. (A-B), `B`: the printed `B = (1/2)<2 k~ l~_tau - l~ m~_tau - m~ k~_tau>` has the wrong
   sign. The seed's own eq. (eqn-X-3), written in medians `a~, b~, c~`, is right; converting
   it with `a~ = (sqrt3/9)(2k~ + 2l~ - m~)` (and cyclically) gives the sign above. The
   fixed-angle example (`B = 3<l~ k~_tau>/2`, motion along `m_bar`) and eq. (D1) for `B`
   already carry the right sign.
2. eq. (eqn-theta-2) lacks a minus sign: torque balance at `O(delta^0)`,
   `sum a x a_t = 0`, averages to `sum a_bar x a_bar_s = -<sum a~ x a~_tau>`. The sign
   propagates to eqs. (eqn-theta-3), (D), (D1) and (circle): with the stated conventions
   (counter-clockwise labelling, `theta` the angle of `a`), `D` is positive for a wave
   running k -> l -> m. The printed eq. (eqn-theta-3) also repeats a term; the right form is
   `theta_bar_s = (4/sqrt3) <a~ b~_tau + b~ c~_tau + c~ a~_tau>`.
3. The law of cosines before eq. (D1): `m~ = (k~ + l~ + sqrt3 phi~)/2`, not
   `(k~ + l~ + sqrt3 phi~/2)/2`. So every `phi~` term of eq. (D1) and of the isosceles
   example is too small by a factor 2: `A = (3/4)<(l~ + k~) phi~_tau>`,
   `B = (1/2)<-3 k~ l~_tau + (sqrt3/2)(l~ - k~) phi~_tau>`, `D = (2/3)<(l~ - k~) phi~_tau>`,
   and for `k~ = l~`, `A = sqrt3 <k~ m~_tau> = (3/2)<l~ phi~_tau>`.
4. After eq. (circle) the radius reads `delta sqrt(A^2+B^2)/9 Omega`; it is
   `delta L sqrt(A^2+B^2)/(9 |D|)` (equal to the printed form only with `eps` folded into
   the coefficients, as here).

The mean velocity of the surrogate lives in the seed's *mean* body axes (`a^` at the mean
angle `theta_bar`); compare it with `PeriodSummary.velocity_mean_axes`.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core import _fourier
from .._core._gait import Gait
from .._core._robot import Robot
from .._core._guard import guard_at_nodes, guarded
from .._core._validate import is_traced, validate as validate_gait
from .._precision import require_float64
from .._typing import Array, Float


SQRT3 = float(np.sqrt(3.0))


class SeedSurrogate(eqx.Module):
    """The seed's closed forms, corrected (see module docstring). Velocities in units of
    `L omega` along the seed's mean body axes `(a^, a^')`; `omega` in units of `omega`."""

    A: Float[Array, "..."]
    B: Float[Array, "..."]
    D: Float[Array, "..."]
    velocity: Float[Array, "... 2"]
    omega: Float[Array, "..."]
    speed: Float[Array, "..."]  # eq. (V)
    radius: Float[Array, "..."]  # circle radius delta L sqrt(A^2 + B^2) / (9 |D|)


def _require_equilateral(gait: Gait):
    if is_traced(gait):
        return
    mean = np.asarray(gait.mean)
    spread = np.abs(mean - mean.mean(axis=-1, keepdims=True)).max()
    if spread > 1e-9 * np.abs(mean).max():
        raise ValueError(
            "the seed's surrogate holds only for an equilateral mean triangle "
            f"(kbar = lbar = mbar); got mean sides {mean.tolist()}; use trijax.small_amplitude"
        )


def paper_surrogate(gait: Gait, robot: Robot, *, as_printed: bool = False, validate: bool = True,
                    check: bool = True) -> SeedSurrogate:
    """The seed's `A`, `B`, `D` and its predicted mean velocity, `Omega`, speed and circle
    radius for `gait` (equilateral mean triangle only: a `ValueError` otherwise, when called
    eagerly), under trijax's conventions.

    Pure, jittable, vmappable and differentiable; costs a few flops per gait. With
    `as_printed=True` the signs of `B` and `D` are those printed in the text (wrong: see the
    module docstring), for comparison. `validate`: called eagerly, the gait is certified over
    its period first, as for `trijax.net_motion`. `check`: the sides at the per-period
    map's nodes are checked at run time, as for `trijax.net_motion` (an invalid gait
    raises, also under `jit`/`vmap`/`grad`; `check=False`: NaN in every field of its row).
    """
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError("paper_surrogate(gait, robot) needs a trijax.Gait and a trijax.Robot")
    require_float64()
    _require_equilateral(gait)
    if checks.flag("validate", validate) and not is_traced(gait, robot):
        validate_gait(gait, robot)
    return guarded(_paper_surrogate, gait, robot, check, as_printed=checks.flag("as_printed", as_printed))


@functools.partial(jax.jit, static_argnames=("as_printed", "mode"))
def _paper_surrogate(gait: Gait, robot: Robot, as_printed: bool, mode: str) -> SeedSurrogate:
    length = gait.length_scale
    # The three entries of `averages(gait)` the closed forms read, not the whole matrix
    # (which XLA does not reduce to them).
    w_kl, w_lm, w_mk = (w / length**2 for w in _fourier.signed_areas(gait.cos, gait.sin, ((0, 1), (1, 2), (2, 0))))
    a = 0.5 * SQRT3 * (w_lm - w_mk)
    b = 0.5 * (w_lm + w_mk - 2.0 * w_kl)
    d = 4.0 / (3.0 * SQRT3) * (w_kl + w_lm + w_mk)
    if as_printed:
        b, d = -b, -d
    delta = robot.delta(gait)
    scale = delta * length / 9.0
    speed = scale * jnp.hypot(a, b)
    out = SeedSurrogate(
        A=a,
        B=b,
        D=d,
        velocity=jnp.stack([scale * a, scale * b], axis=-1),
        omega=d,
        speed=speed,
        radius=speed / jnp.abs(d),
    )
    return guard_at_nodes(out, gait, robot, mode, "paper_surrogate", result=(a, b, d))


