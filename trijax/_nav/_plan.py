"""Open-loop planning: a sequence of per-period gaits from a start pose to a target pose.

Unknowns: the raw coefficients of `N` members of a `Family`, one per period, `(N, 3, 2, H)`
(`Family.bounded`: every iterate is a valid gait within the amplitude bound). The pose
after the `N` periods is the exact product of their per-period maps (`_family`), so its
gradient with respect to every coefficient is exact too (reverse mode through the
per-period quadrature and the product).

**Problem.** Minimise the energy `E = sum_k 2 pi <P_k>` subject to reaching the target:
`e = ((x - x*) / tol_position, (y - y*) / tol_position, wrap(theta - theta*) / tol_angle)`,
`|e_i| <= 1`. Phase 1 (all starts together, `optax.adam`): minimise
`E / E_0 + mu |e|^2` with the penalty `mu` growing geometrically from `mu_start` to
`mu_end` over the steps (a continuation: energy first, then the target). Phase 2: a few
minimum-norm Gauss-Newton steps on the three components of the end pose (the target hit
to rounding, energy nearly unchanged). The plan with the least energy among the starts
that reach the target within tolerance is returned.

**Starts.** Start 0 is the constant-twist arc: every period the cheapest small-amplitude
stroke (`StrokeModel.stroke`) of `xi = log(g_0^-1 g*) / (2 pi N)`, whose flow reaches the
target in `N` periods. Sequences passed as `init` (for example the library's
`baseline`, brought to `N` periods) are further starts, so that the plan is never worse
than they are; the remaining starts perturb the arc at random (`init_scale`, `key`).

**Time.** The fewest periods that reach a target: `plan_fewest` tries `N` upwards.

**Surrogate.** The arc start alone (`arc_start`) is the plan of the small-amplitude
theory: executed open-loop on the full model (`open_loop`) it measures the model mismatch
that the feedback controller (`_feedback`) has to correct. (Optimising through the theory
itself would differentiate the connection's autodiff inside the planner: slower to compile
than the full model's quadrature, and the full model is exact.)
"""

from __future__ import annotations


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import _checks as checks
from .._compile import stored_jit
from .._core._period import period_summary
from .._core._se2 import PERIOD, compose, inverse, log as se2_log, wrap_angle
from .._typing import Array, Float, Motion
from ._family import Family, chain, compose_chain
from ._library import Sequence, _pose, coefficients_of
from ._stroke import StrokeModel


class Plan(eqx.Module):
    """The result of `plan`: the best `sequence`, whether it reaches the target within
    tolerance (`reached`), the end pose's miss `(position, angle)`, and per start the
    energy and miss after polishing (`start_energy`, `start_miss` `(S, 2)`); `best` the
    start it came from, and `as_given` whether it is that start itself (a sequence passed
    as `init` that reaches the target and that no optimised start beat)."""

    sequence: Sequence
    target: Motion
    reached: bool
    miss: Float[Array, "2"]
    start_energy: Float[Array, "S"]
    start_miss: Float[Array, "S 2"]
    best: int
    as_given: bool = False

    @property
    def energy(self):
        return self.sequence.energy

    @property
    def duration(self):
        return self.sequence.duration


def _end(family, raw, start):
    cos, sin = family.bounded(raw)
    # Inside the planner's descent: the fixed default (refining inside the program would
    # double its compile time); the plan's final chain, evaluated eagerly, is refined and
    # checked. No check here: every iterate lies in the family's certified box, and a check
    # would put a host callback in the program, which JAX's persistent cache never keeps.
    s = period_summary(family.gait(cos, sin), family.robot, validate=False, check=False, refine=False)
    return compose_chain(start, s.net)[-1], jnp.sum(PERIOD * s.mean_power)


@jax.jit  # also called eagerly, on the plan found: one program, not one per operation
def _miss(end, target):
    """`(position, angle)` distance of the pose `end` from `target`."""
    return jnp.stack([jnp.hypot(end[0] - target[0], end[1] - target[1]), jnp.abs(wrap_angle(end[2] - target[2]))])


@jax.jit
def _error(end, target, tols):
    return jnp.stack([(end[0] - target[0]) / tols[0], (end[1] - target[1]) / tols[0],
                      wrap_angle(end[2] - target[2]) / tols[1]])


@stored_jit(static_argnames=("steps", "polish"))
def _optimise(family, raw0, start, target, tols, energy0, lr, mu, steps, polish):
    opt = optax.adam(lr)

    def loss(raw, mu_k):
        end, energy = _end(family, raw, start)
        e = _error(end, target, tols)
        return energy / energy0 + mu_k * jnp.sum(e * e)

    grad = jax.grad(loss)

    def one_start(raw):
        def step(carry, k):
            raw, state = carry
            mu_k = mu[0] * (mu[1] / mu[0]) ** (k / max(steps - 1, 1))
            upd, state = opt.update(grad(raw, mu_k), state, raw)
            return (optax.apply_updates(raw, upd), state), None

        (raw, _), _ = jax.lax.scan(step, (raw, opt.init(raw)), jnp.arange(steps))

        def newton(raw, _):  # minimum-norm Gauss-Newton on the end pose (in tolerance units)
            f = lambda r: _error(_end(family, r, start)[0], target, tols)  # noqa: E731
            e, vjp = jax.vjp(f, raw)
            jac = jax.vmap(lambda v: vjp(v)[0])(jnp.eye(3)).reshape(3, -1)
            jj = jac @ jac.T
            d = jac.T @ jnp.linalg.solve(jj + 1e-12 * jnp.trace(jj) * jnp.eye(3), e)
            d = d * jnp.minimum(1.0, 1.0 / (jnp.linalg.norm(d) + 1e-300))  # trust region
            return raw - d.reshape(raw.shape), None

        raw, _ = jax.lax.scan(newton, raw, None, length=polish)
        end, energy = _end(family, raw, start)
        e = _error(end, target, tols)
        miss = _miss(end, target)
        return raw, energy, miss, jnp.max(jnp.abs(e))

    return jax.vmap(one_start)(raw0)


def arc_start(model: StrokeModel, start, target, periods: int):
    """`(cos, sin)` `(N, 3, H)`: the constant-twist arc from `start` to `target` in
    `periods` periods, each period the theory's cheapest stroke of that twist."""
    if not isinstance(model, StrokeModel):
        raise ValueError(f"arc_start needs a trijax.StrokeModel, got {type(model).__name__}")
    checks.integer("periods", periods)
    start, target = _pose(start, "start"), _pose(target, "target")  # a tuple was a pytree of three scalars
    rel = compose(inverse(start), target)
    twist = se2_log(rel) / (PERIOD * periods)
    c, s, _ = model.stroke(twist)
    return jnp.broadcast_to(c, (periods,) + c.shape), jnp.broadcast_to(s, (periods,) + s.shape)


def plan(family: Family, start, target, periods: int, *, starts: int = 4, steps: int = 150,
         learning_rate: float = 0.05, tol_position: float = 1e-4, tol_angle: float = 1e-3, key=0,
         init=(), init_scale: float = 0.3, polish: int = 6, mu=(1e-2, 1e2), stroke_model: StrokeModel | None = None) -> Plan:
    """Plan `periods` periods of `family`'s gaits from `start` to `target` (poses
    `(x, y, theta)`) with the least energy (module docstring). `init`: sequences (a
    `Sequence` or `(cos, sin)` of `periods` periods) used as extra starts, and each also a
    candidate as it is (a reaching `init` is never beaten by a worse plan; for the baseline,
    `tj.baseline(..., periods=periods)`); `stroke_model`:
    the theory used for the arc start (built from `family` if not given)."""
    if not isinstance(family, Family):
        raise ValueError(f"plan needs a trijax.Family, got {type(family).__name__}")
    start, target = _pose(start, "start"), _pose(target, "target")
    for name, v in (("periods", periods), ("starts", starts), ("steps", steps)):
        checks.integer(name, v)
    for name, v in (("tol_position", tol_position), ("tol_angle", tol_angle), ("learning_rate", learning_rate)):
        checks.number(name, v, "> 0")
    checks.integer("polish", polish, minimum=0)
    checks.number("init_scale", init_scale, ">= 0")
    m = np.asarray(mu, dtype=np.float64) if not isinstance(mu, str) else np.array([np.nan])
    if m.shape != (2,) or not (np.isfinite(m).all() and (m > 0).all()):
        raise ValueError(f"mu must be two positive numbers (the penalty's first and last), got {mu!r}")
    k = checks.key(key)
    sm = stroke_model if stroke_model is not None else StrokeModel(family)
    arc = arc_start(sm, start, target, periods)
    seqs = [arc]
    if isinstance(init, (Sequence, str)) or not hasattr(init, "__iter__"):
        raise ValueError(f"init must be a list of Sequences or (cos, sin) pairs, got {type(init).__name__}")
    for s in init:
        c, si = coefficients_of(s, "an init sequence", family.harmonics)
        if c.shape[0] != periods:
            raise ValueError(f"an init sequence has {c.shape[0]} periods, the plan {periods}")
        seqs.append((c, si))
    raws = [family.unbounded(c, s) for c, s in seqs]
    n_random = max(0, starts - len(raws))
    if n_random:
        noise = init_scale * jax.random.normal(k, (n_random,) + raws[0].shape)
        raws += list(raws[0][None] + noise)
    raw0 = jnp.stack(raws)
    # Energy scale: the arc's (full model).
    energy0 = _end(family, raw0[0], start)[1]
    tols = jnp.array([tol_position, tol_angle])
    raw, energy, miss, err = _optimise(family, raw0, start, target, tols, energy0, jnp.asarray(learning_rate),
                                       jnp.asarray(mu, jnp.float64), int(steps), int(polish))
    ok = np.asarray(err) <= 1.0
    e = np.asarray(energy)
    best = int(np.argmin(np.where(ok, e, np.inf))) if ok.any() else int(np.argmin(np.asarray(err)))
    cos, sin = family.bounded(raw[best])
    ch_ = chain(family, cos, sin, start)
    result = Plan(sequence=Sequence(cos=cos, sin=sin, chain=ch_), target=target, reached=bool(ok[best]),
                  miss=miss[best], start_energy=energy, start_miss=miss, best=best)
    # A sequence given as `init` is a candidate as it is: the optimiser's descent from it
    # may end higher than it started (the penalty's path), and the plan must never be worse
    # than a start that already reaches the target.
    for i, (c, si) in enumerate(seqs[1:], start=1):
        given = chain(family, c, si, start)
        reaches = float(jnp.max(jnp.abs(_error(given.end, target, tols)))) <= 1.0
        if reaches and (not result.reached or float(jnp.sum(given.energy)) < float(result.energy)):
            result = Plan(sequence=Sequence(cos=jnp.asarray(c), sin=jnp.asarray(si), chain=given), target=target,
                          reached=True, miss=_miss(given.end, target), start_energy=energy, start_miss=miss, best=i,
                          as_given=True)
    return result


def plan_fewest(family: Family, start, target, periods, **options):
    """`(plan, tried)`: the plan with the fewest periods among `periods` (an increasing
    sequence of counts) that reaches the target; `tried` maps each count tried to whether it
    reached. `options` as for `plan`. Returns the last plan tried if none reaches."""
    counts = ([periods] if isinstance(periods, (int, np.integer)) else
              list(periods) if hasattr(periods, "__iter__") and not isinstance(periods, str) else [None])
    if not counts or any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 for n in counts):
        raise ValueError(f"periods must be a non-empty sequence of positive integers, got {periods!r}")
    tried = {}
    result = None
    for n in counts:
        result = plan(family, start, target, int(n), **options)
        tried[int(n)] = result.reached
        if result.reached:
            break
    return result, tried
