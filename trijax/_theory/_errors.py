"""Where the surrogates can be trusted: `surrogate_errors` maps their error against the full
per-period map on a grid of amplitudes and sphere sizes."""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core._gait import Gait
from .._core._period import check_nodes, period_summary
from .._core._robot import Robot
from .._core._validate import validate as validate_gait
from .._typing import Array, Float
from ._seed import paper_surrogate
from ._small_amplitude import small_amplitude


class SurrogateErrors(eqx.Module):
    """Relative errors of the surrogates against the full simulation on an `(eps, delta)`
    grid (`[i, j]` is `eps[i]`, `delta[j]`). `*_velocity`: `|V_pred - V_sim| / |V_sim|`;
    `*_omega`: `|Omega_pred - Omega_sim| / |Omega_sim|`, or NaN where the simulated rotation
    vanishes by symmetry (`|Omega_sim| < 1e-9 eps^2`); `seed` / `theory`: the larger of the
    two. The seed surrogate is compared in its mean axes (`velocity_mean_axes`), the
    generalised theory in the body axes at `tau = 0`. `seed` is NaN for a non-equilateral
    mean triangle."""

    eps: Float[Array, " E"]
    delta: Float[Array, " D"]
    seed_velocity: Float[Array, "E D"]
    seed_omega: Float[Array, "E D"]
    theory_velocity: Float[Array, "E D"]
    theory_omega: Float[Array, "E D"]

    @property
    def seed(self):
        return jnp.fmax(self.seed_velocity, self.seed_omega)

    @property
    def theory(self):
        return jnp.fmax(self.theory_velocity, self.theory_omega)


def surrogate_errors(shape: Gait, eps, delta, model: str = "oseen-linear", *, nodes: int | None = None) -> SurrogateErrors:
    """Relative error of `paper_surrogate` and `small_amplitude` against `period_summary`
    for the gait `shape` rescaled to peak relative amplitude `eps[i]`, robot with
    `delta[j] = 3R/(4L)`, all in one vmapped evaluation: each error `(len(eps), len(delta))`
    (a number for `eps` or `delta` is read as a list of one)."""
    if not isinstance(shape, Gait) or shape.batch_shape:
        raise ValueError(f"surrogate_errors: shape must be one trijax.Gait, got {type(shape).__name__}")
    checks.values("surrogate_errors", "> 0", eps=eps, delta=delta)
    eps = jnp.atleast_1d(jnp.asarray(eps, jnp.float64))
    delta = jnp.atleast_1d(jnp.asarray(delta, jnp.float64))
    if eps.ndim != 1 or delta.ndim != 1:
        raise ValueError(f"surrogate_errors: eps and delta must be numbers or 1-d lists, got shapes {eps.shape} and "
                         f"{delta.shape}")
    gaits = shape.with_amplitude(eps)  # (E,) gaits
    length = shape.length_scale
    radii = 4.0 * delta * length / 3.0
    validate_gait(gaits, Robot(float(jnp.max(radii)), model))  # the largest spheres: all radii
    nodes = check_nodes(nodes, shape.harmonics)
    equilateral = bool(np.ptp(np.asarray(shape.mean)) <= 1e-9 * float(np.max(np.asarray(shape.mean))))
    floor = 1e-9 * (eps / length) ** 2  # below this a simulated rotation is zero by symmetry
    sv, so, tv, to = (x.T for x in _error_map(gaits, radii, floor, model, nodes, equilateral))
    return SurrogateErrors(eps=eps, delta=delta, seed_velocity=sv, seed_omega=so, theory_velocity=tv, theory_omega=to)


# One module-level program (the model, node count and mean shape static): a call with
# shapes seen before is neither traced nor compiled again (a fresh `jit` of a closure per
# call traced the whole vmapped map each time).
@functools.partial(jax.jit, static_argnames=("model", "nodes", "equilateral"))
def _error_map(gaits, radii, floor, model, nodes, equilateral):
    def for_radius(radius):
        robot = Robot(radius, model)
        sim = period_summary(gaits, robot, nodes=nodes, validate=False)
        th = small_amplitude(gaits, robot, validate=False)
        vs = sim.mean.velocity
        om = sim.mean.omega
        rel_v = lambda p, v: jnp.linalg.norm(p - v, axis=-1) / jnp.linalg.norm(v, axis=-1)  # noqa: E731
        rel_o = lambda p: jnp.where(jnp.abs(om) > floor, jnp.abs(p - om) / jnp.abs(om), jnp.nan)  # noqa: E731
        out = [rel_v(th.velocity, vs), rel_o(th.omega)]
        if equilateral:
            sp = paper_surrogate(gaits, robot, validate=False)
            out = [rel_v(sp.velocity, sim.velocity_mean_axes), rel_o(sp.omega)] + out
        else:
            out = [jnp.full_like(out[0], jnp.nan)] * 2 + out
        return out

    return jax.vmap(for_radius)(radii)
