"""Multi-start gait optimisation with optax: one jitted step for all starts.

`optimize(space, robot, problem, config)` maximises `problem`'s objective over the valid
gaits of `space` (a `GaitSpace`: every iterate is a valid gait by construction) from
`config.starts` starts at once. Constraints are handled by an **augmented Lagrangian**,

    L(x) = -f(x) + sum_eq (lam c + mu c^2 / 2) + sum_ineq (max(0, lam + mu g)^2 - lam^2) / (2 mu),

minimised by Adam (`optax.adam`; all starts form one pytree: they are independent, so the
gradient of the summed loss is each start's own gradient) or L-BFGS (`optax.lbfgs`, vmapped
per start, because its line search needs each start's own loss). Every `al_every` steps the
multipliers are updated, `lam <- lam + mu c`, and `mu` grows by `mu_growth` where the
violation did not fall by 4x. A start is *done* when it is feasible (normalised violation
<= `problem.tol`) and stationary (gradient norm <= `gtol`, or relative loss change <= `ftol`
for `patience` steps); done starts are frozen, and the run stops when all are done or after
`steps` steps. With a surrogate evaluator the `refine_top` best starts are then refined on
the full model for `refine_steps` steps. The result is the best feasible start on the full
model, with the spread over all starts.

**Checkpoints.** Every `checkpoint_every` steps, on SIGINT/SIGTERM and at the end of each
phase, the whole state (parameters, optimiser state, multipliers, penalties, flags, step,
RNG key) and the history are written atomically (`trijax._checkpoint`). Resuming reloads
them and continues. XLA on the CPU is deterministic, so a resumed run ends **bit for bit**
equal to an uninterrupted one on the same machine and software versions (tested); on other
hardware expect agreement to rounding. The configuration fingerprint that a checkpoint must
match covers everything except `steps` and `checkpoint_every`, so a run can be extended.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import signal
import sys
import threading
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._io import _checkpoint
from .._core._gait import Gait
from ._objectives import EVALUATORS, Measures, Problem, Scales, make_evaluator
from ._space import GaitSpace
from .._core._robot import Robot

OPTIMIZERS = ("adam", "lbfgs")


@dataclasses.dataclass(frozen=True)
class OptimizeConfig:
    """Optimiser settings (see the module docstring)."""

    starts: int = 256
    steps: int = 300
    optimizer: str = "adam"
    learning_rate: float = 0.05
    evaluator: str = "full"
    refine_steps: int = 150
    refine_top: int = 8
    seed: int = 0
    init_scale: float = 1.0
    warm_start: bool = True
    gtol: float = 1e-6
    ftol: float = 1e-12
    patience: int = 25
    al_every: int = 20
    mu0: float = 10.0
    mu_growth: float = 3.0
    mu_max: float = 1e9
    checkpoint_every: int = 50
    nodes: int | None = None

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {self.optimizer!r}; choose one of {OPTIMIZERS}")
        if self.evaluator not in EVALUATORS:
            raise ValueError(f"unknown evaluator {self.evaluator!r}; choose one of {EVALUATORS}")
        for name in ("starts", "steps", "al_every", "patience", "checkpoint_every"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("refine_steps", "refine_top", "seed"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
        for name in ("learning_rate", "init_scale", "gtol", "ftol", "mu0", "mu_growth", "mu_max"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")

    def kernel(self) -> "OptimizeConfig":
        """This configuration with the fields that the compiled kernels do not read reset,
        so that runs differing only in those share compiled code."""
        return dataclasses.replace(self, starts=1, steps=1, evaluator="full", refine_steps=0, refine_top=0, seed=0,
                                   init_scale=1.0, warm_start=False, al_every=1, checkpoint_every=1)

    def fingerprint_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("steps")
        d.pop("checkpoint_every")
        return d


class State(eqx.Module):
    """Everything a step needs; leading axis of every array but `step`/`key`: the starts."""

    params: dict
    opt_state: object
    lam_eq: jax.Array
    lam_in: jax.Array
    mu: jax.Array
    viol_prev: jax.Array
    prev_loss: jax.Array
    stall: jax.Array
    done: jax.Array
    step: jax.Array
    key: jax.Array


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal or a step limit, after saving its checkpoint."""

    def __init__(self, checkpoint: str | None, step: int):
        where = f"checkpoint saved to {checkpoint}" if checkpoint else "no checkpoint path given"
        super().__init__(f"interrupted at step {step}; {where}")
        self.checkpoint = checkpoint
        self.step = step


class OptimizeResult(eqx.Module):
    """The outcome of `optimize`. `values`/`violations`: every final start on the full model
    (normalised units, see `trijax._objectives`)."""

    gait: Gait
    value: float
    violation: float
    feasible: bool
    measures: Measures
    values: np.ndarray
    violations: np.ndarray
    gaits: Gait
    history: dict
    status: str
    steps: int
    scales: Scales


# ----------------------------------------------------------------------------------------
# The pieces: loss, projection, step, multiplier update, polish. They are jitted at module
# level with the run's static configuration (`OptimizeConfig`, the evaluator) as static
# arguments and the space, robot, problem and scales as pytree arguments, so repeated and
# resumed runs in one process reuse the compiled code.
# ----------------------------------------------------------------------------------------


def _optimizer(config: OptimizeConfig):
    # Adam's direction only: the decaying learning rate is applied in the step from the
    # traced step count, so the schedule's length is not compiled in.
    return optax.scale_by_adam() if config.optimizer == "adam" else optax.lbfgs()


def _loss(params, lam_eq, lam_in, mu, space, robot, problem, scales, evaluate):
    """Augmented Lagrangian per start: `(L, (value, violation))`, shape `(B,)`."""
    m = evaluate(space.gait(params), robot)
    f = problem.value(m, scales)
    ce = problem.equality(m, scales)
    ci = problem.inequality(m, scales)
    mu_ = mu[..., None]
    l = -f + jnp.sum(lam_eq * ce + 0.5 * mu_ * ce**2, axis=-1)
    l = l + jnp.sum((jnp.maximum(0.0, lam_in + mu_ * ci) ** 2 - lam_in**2) / (2 * mu_), axis=-1)
    return l, (f, problem.violation(m, scales))


def _project(params, space, robot, problem, scales, evaluate):
    """One Gauss-Newton step onto the constraints for every start:
    `x <- x - J^T (J J^T + 1e-12 I)^-1 c(x)`, with `c` the equality residuals and the violated
    inequalities (normalised) and `J = dc/dx`. The starts are independent, so `J` comes from
    `m` reverse passes through the batched evaluation. It moves each start the least
    distance that removes the residual to first order; repeated, it converges
    quadratically onto the constraint manifold."""
    m_con = problem.n_eq + problem.n_ineq
    if m_con == 0:
        return params

    def residual(p):
        m = evaluate(space.gait(p), robot)
        return jnp.concatenate([problem.equality(m, scales), jnp.maximum(problem.inequality(m, scales), 0.0)], -1)

    c, pullback = jax.vjp(residual, params)
    rows = [pullback(jnp.zeros_like(c).at[:, k].set(1.0))[0] for k in range(m_con)]
    flat = jnp.stack([jnp.concatenate([x.reshape(x.shape[0], -1) for x in jax.tree_util.tree_leaves(r)], 1)
                      for r in rows], axis=1)  # (B, m, n)
    gram = flat @ jnp.swapaxes(flat, 1, 2) + 1e-12 * jnp.eye(m_con)
    y = jnp.linalg.solve(gram, c[..., None])[..., 0]  # (B, m)

    def shift(x, *r):
        return x - sum(y[:, k].reshape((-1,) + (1,) * (x.ndim - 1)) * r[k] for k in range(m_con))

    return jax.tree_util.tree_map(shift, params, *rows)


def _freeze(done, new, old):
    """Keep `old` for the starts that are done (leaves without a start axis, such as Adam's
    step count, are shared by all starts and advance)."""

    def pick(a, b):
        if jnp.ndim(a) == 0 or jnp.shape(a)[0] != done.shape[0]:
            return a
        mask = done.reshape(done.shape + (1,) * (jnp.ndim(a) - 1))
        return jnp.where(mask, b, a)

    return jax.tree_util.tree_map(pick, new, old)


@functools.partial(jax.jit, static_argnames=("config", "evaluator"))
def _step(state: State, space, robot, problem, scales, steps, *, config: OptimizeConfig, evaluator: str):
    """One step for all starts: an optimiser update of the augmented Lagrangian, then (with
    constraints) one projection, so the iterates track the constraint manifold while the
    multipliers converge. Returns `(state, info)`."""
    evaluate = make_evaluator(evaluator, config.nodes)
    optimizer = _optimizer(config)

    def loss(p, lam_e, lam_i, mu):
        return _loss(p, lam_e, lam_i, mu, space, robot, problem, scales, evaluate)

    if config.optimizer == "adam":

        def total(p):
            l, aux = loss(p, state.lam_eq, state.lam_in, state.mu)
            return jnp.sum(l), (l, aux)

        (_, (l, (f, viol))), g = jax.value_and_grad(total, has_aux=True)(state.params)
        direction, opt_state = optimizer.update(g, state.opt_state, state.params)
        # Exponential decay to 1e-3 of the initial rate over the phase: large steps to
        # explore, small ones to converge.
        lr = config.learning_rate * 1e-3 ** (state.step / steps)
        params = jax.tree_util.tree_map(lambda x, d: x - lr * d, state.params, direction)
        gnorm = jnp.sqrt(sum(jnp.sum(x.reshape(x.shape[0], -1) ** 2, -1) for x in jax.tree_util.tree_leaves(g)))
    else:

        def one(p, s, lam_e, lam_i, mu):
            def single(q):
                batched = jax.tree_util.tree_map(lambda x: x[None], q)
                return loss(batched, lam_e[None], lam_i[None], mu[None])[0][0]

            value, g = jax.value_and_grad(single)(p)
            updates, s = optimizer.update(g, s, p, value=value, grad=g, value_fn=single)
            return optax.apply_updates(p, updates), s, optax.tree_utils.tree_norm(g)

        l, (f, viol) = loss(state.params, state.lam_eq, state.lam_in, state.mu)
        params, opt_state, gnorm = jax.vmap(one)(state.params, state.opt_state, state.lam_eq, state.lam_in, state.mu)
    params = _project(params, space, robot, problem, scales, evaluate)
    small = jnp.abs(l - state.prev_loss) <= config.ftol * jnp.maximum(1.0, jnp.abs(l))
    stall = jnp.where(small, state.stall + 1, 0)
    stationary = (gnorm <= config.gtol) | (stall >= config.patience)
    new = dataclasses.replace(
        state,
        params=_freeze(state.done, params, state.params),
        opt_state=_freeze(state.done, opt_state, state.opt_state),
        prev_loss=l,
        stall=stall,
        done=state.done | (stationary & (viol <= problem.tol)),
        step=state.step + 1,
    )
    return new, {"loss": l, "value": f, "violation": viol, "gnorm": gnorm}


@functools.partial(jax.jit, static_argnames=("config", "evaluator"))
def _multipliers(state: State, space, robot, problem, scales, *, config: OptimizeConfig, evaluator: str):
    """`lam <- lam + mu c` and a growing `mu` for the live starts; L-BFGS memories are reset
    because the loss has changed."""
    m = make_evaluator(evaluator, config.nodes)(space.gait(state.params), robot)
    ce = problem.equality(m, scales)
    ci = problem.inequality(m, scales)
    viol = problem.violation(m, scales)
    live = ~state.done
    mu = state.mu[:, None]
    lam_eq = jnp.where(live[:, None], state.lam_eq + mu * ce, state.lam_eq)
    lam_in = jnp.where(live[:, None], jnp.maximum(0.0, state.lam_in + mu * ci), state.lam_in)
    grow = live & (viol > 0.25 * state.viol_prev) & (viol > problem.tol)
    opt_state = state.opt_state
    if config.optimizer == "lbfgs":
        opt_state = _freeze(~live, jax.vmap(_optimizer(config).init)(state.params), opt_state)
    return dataclasses.replace(
        state,
        lam_eq=lam_eq,
        lam_in=lam_in,
        mu=jnp.where(grow, jnp.minimum(state.mu * config.mu_growth, config.mu_max), state.mu),
        viol_prev=viol,
        stall=jnp.zeros_like(state.stall),
        opt_state=opt_state,
    )


@functools.partial(jax.jit, static_argnames=("evaluator", "nodes", "iterations"))
def _polish(params, space, robot, problem, scales, *, evaluator: str, nodes, iterations: int = 8):
    """`iterations` projection steps: meets the constraint tolerance to rounding."""
    evaluate = make_evaluator(evaluator, nodes)
    return jax.lax.fori_loop(0, iterations, lambda _, p: _project(p, space, robot, problem, scales, evaluate), params)


# ----------------------------------------------------------------------------------------
# The driver
# ----------------------------------------------------------------------------------------


class _Progress:
    """A one-line progress bar on stderr (every 10% when stderr is not a terminal)."""

    def __init__(self, name, total, enabled):
        self.name, self.total, self.enabled = name, total, enabled
        self.tty = enabled and sys.stderr.isatty()
        self.last = 0.0
        self.printed = -1

    def update(self, step, entry, final=False):
        if not self.enabled:
            return
        now = time.monotonic()
        every = max(1, self.total // 10)
        if self.tty and not final and now - self.last < 0.2:
            return
        if not self.tty and not final and step % every:
            return
        if not self.tty and step == self.printed:
            return
        self.last, self.printed = now, step
        width = 24
        filled = int(width * step / max(self.total, 1))
        line = (f"{self.name} [{'#' * filled}{'.' * (width - filled)}] {step}/{self.total}  "
                f"best {entry['best_value']:+.5g}  violation {entry['best_violation']:.1e}  "
                f"feasible {entry['feasible']}/{entry['starts']}  done {entry['done']}")
        sys.stderr.write(("\r" if self.tty else "") + line + ("\n" if (final or not self.tty) else ""))
        sys.stderr.flush()


def _history_entry(step, info, tol):
    value = np.asarray(info["value"])
    viol = np.asarray(info["violation"])
    feas = viol <= tol
    best = int(np.argmax(np.where(feas, value, -np.inf))) if feas.any() else int(np.argmin(viol))
    return {
        "step": int(step),
        "best_value": float(value[best]),
        "best_violation": float(viol[best]),
        "median_value": float(np.median(value)),
        "feasible": int(feas.sum()),
        "starts": int(value.size),
        "median_gnorm": float(np.median(np.asarray(info["gnorm"]))),
    }


class _Signals:
    """Turn SIGINT/SIGTERM into a flag checked between steps (main thread only)."""

    def __init__(self):
        self.caught = None
        self.old = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        self.caught = signum

    def __exit__(self, *exc):
        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        return False


def _stroke_objective(problem: Problem):
    """The closed-form small-amplitude counterpart of `problem`, if any."""
    if problem.target_omega is not None or problem.target_radius is not None or problem.min_speed is not None:
        return None
    if problem.objective in ("speed", "efficiency"):
        return "speed-zero-rotation" if problem.zero_rotation else "speed"
    if problem.objective in ("rotation", "rotation-efficiency"):
        return "pure-rotation" if problem.no_translation else "rotation"
    return None


def _initial_params(space: GaitSpace, robot: Robot, problem: Problem, config: OptimizeConfig, starts: int, key):
    params = space.init(key, starts, scale=config.init_scale)
    kind = _stroke_objective(problem)
    if config.warm_start and kind is not None and not space.free_mean:
        from .._theory._theory import optimal_stroke

        stroke = optimal_stroke(space.mean, robot, kind, amplitude=0.5 * float(space.eps_max))
        warm = space.params_from_gait(stroke.gait, fraction=0.9)["coef"]
        params = dict(params, coef=params["coef"].at[0].set(warm))
    return params


def _fresh_state(params, opt_init, problem, config, key):
    b = params["coef"].shape[0]
    return State(
        params=params,
        opt_state=opt_init(params),
        # Explicit dtypes: a weakly typed leaf would change type after one step and
        # trigger a second compilation.
        lam_eq=jnp.zeros((b, problem.n_eq), jnp.float64),
        lam_in=jnp.zeros((b, problem.n_ineq), jnp.float64),
        mu=jnp.full((b,), config.mu0, jnp.float64),
        viol_prev=jnp.full((b,), jnp.inf, jnp.float64),
        prev_loss=jnp.full((b,), jnp.inf, jnp.float64),
        stall=jnp.zeros((b,), jnp.int32),
        done=jnp.zeros((b,), bool),
        step=jnp.zeros((), jnp.int32),
        key=key,
    )


def _run_config(space, robot, problem, config, phase):
    return {
        "space": {"mean": np.asarray(space.mean).tolist(), "harmonics": space.harmonics, "eps_max": float(space.eps_max),
                  "radius": space.radius, "gap": space.gap, "margin": space.margin, "free_mean": space.free_mean},
        "robot": {"radius": float(robot.radius), "model": robot.model},
        "problem": dataclasses.asdict(problem) if dataclasses.is_dataclass(problem) else {},
        "optimizer": config.fingerprint_dict(),
        "phase": phase,
    }


def _phase(name, space, robot, problem, scales, config, evaluator, steps, params0, key, checkpoint, resume, progress,
           stop_after, signals, callback):
    if config.optimizer == "adam":
        opt_init = _optimizer(config).init
    else:
        opt_init = jax.vmap(_optimizer(config).init)
    steps_arr = jnp.asarray(steps, jnp.float64)
    step_fn = functools.partial(_step, config=config.kernel(), evaluator=evaluator)
    update = functools.partial(_multipliers, config=config.kernel(), evaluator=evaluator)
    run_cfg = _run_config(space, robot, problem, config, name)
    state = _fresh_state(params0, opt_init, problem, config, key)
    history = []
    if checkpoint and os.path.exists(checkpoint):
        if not resume:
            raise ValueError(f"{checkpoint} exists: pass resume=True (--resume) to continue that run, "
                             f"or choose another output folder; it is never overwritten")
        state, extra = _checkpoint.load(checkpoint, state, run_cfg)
        history = extra.get("history", [])
    bar = _Progress(name, steps, progress)

    def save():
        if checkpoint:
            _checkpoint.save(checkpoint, state, run_cfg, {"history": history, "complete": False})

    while int(state.step) < steps and not bool(jnp.all(state.done)):
        k = int(state.step)
        if k > 0 and k % config.al_every == 0:
            state = update(state, space, robot, problem, scales)
        state, info = step_fn(state, space, robot, problem, scales, steps_arr)
        entry = _history_entry(int(state.step), info, problem.tol)
        entry["done"] = int(jnp.sum(state.done))
        history.append(entry)
        bar.update(int(state.step), entry)
        at = int(state.step)
        if callback is not None:
            callback(name, at, state)
        if signals.caught is not None or (stop_after is not None and at >= stop_after):
            save()
            bar.update(at, entry, final=True)
            raise Interrupted(checkpoint, at)
        if at % config.checkpoint_every == 0:
            save()
    if history:
        bar.update(int(state.step), history[-1], final=True)
    if checkpoint:
        _checkpoint.save(checkpoint, state, run_cfg, {"history": history, "complete": True})
    status = "converged" if bool(jnp.all(state.done)) else "max_steps"
    # Deterministic in the checkpointed state, so a resumed run polishes identically.
    polished = _polish(state.params, space, robot, problem, scales, evaluator=evaluator, nodes=config.nodes)
    return dataclasses.replace(state, params=polished), history, status


def optimize(space: GaitSpace, robot: Robot, problem: Problem, config: OptimizeConfig = OptimizeConfig(), *,
             checkpoint_dir: str | None = None, resume: bool = False, progress: bool = False,
             stop_after: int | None = None, callback=None) -> OptimizeResult:
    """Optimise `problem` over `space` for `robot` (module docstring).

    - `checkpoint_dir`: where checkpoints go (`checkpoint-main.npz`, `checkpoint-refine.npz`);
      an existing checkpoint is resumed with `resume=True` and otherwise refused.
    - `stop_after`: stop (checkpoint saved, `Interrupted` raised) after this many steps of the
      current phase, as a signal would; for tests and time-sliced runs.
    - `callback(phase, step, state)`: called on the host after every step (e.g. to inspect
      `space.gait(state.params)`).
    """
    if not isinstance(space, GaitSpace) or not isinstance(robot, Robot) or not isinstance(problem, Problem):
        raise ValueError("optimize(space, robot, problem, config) needs a GaitSpace, a Robot and a Problem")
    if abs(space.radius - float(robot.radius)) > 1e-12 * max(1.0, space.radius):
        raise ValueError(f"the GaitSpace was built for R = {space.radius}, the robot has R = {float(robot.radius)}")
    if config.evaluator == "seed" and np.ptp(np.asarray(space.mean)) > 0:
        raise ValueError("the seed evaluator needs an equilateral (fixed) mean triangle")
    scales = Scales.of(float(space.eps_max), float(robot.radius), float(np.mean(np.asarray(space.mean))))
    key = jax.random.PRNGKey(config.seed)
    key, sub = jax.random.split(key)
    params = _initial_params(space, robot, problem, config, config.starts, sub)

    def path(name):
        return os.path.join(checkpoint_dir, f"checkpoint-{name}.npz") if checkpoint_dir else None

    with _Signals() as signals:
        state, history, status = _phase("optimise", space, robot, problem, scales, config, config.evaluator,
                                        config.steps, params, key, path("main"), resume, progress, stop_after, signals,
                                        callback)
        history = [dict(h, phase="main") for h in history]
        if config.evaluator != "full" and config.refine_steps > 0:
            final = _evaluate_full(space, robot, problem, scales, config, state.params)
            order = _ranking(final[0], final[1], problem.tol)[: min(config.refine_top, config.starts)]
            top = jax.tree_util.tree_map(lambda x: x[jnp.asarray(order)], state.params)
            state, refine_hist, status = _phase("refine", space, robot, problem, scales, config, "full",
                                                config.refine_steps, top, key, path("refine"), resume, progress,
                                                stop_after, signals, callback)
            history += [dict(h, phase="refine") for h in refine_hist]
    values, violations, measures = _evaluate_full(space, robot, problem, scales, config, state.params)
    best = int(_ranking(values, violations, problem.tol)[0])
    gaits = space.gait(state.params)
    pick = lambda x: x[best]  # noqa: E731
    return OptimizeResult(
        gait=jax.tree_util.tree_map(pick, gaits),
        value=float(values[best]),
        violation=float(violations[best]),
        feasible=bool(violations[best] <= problem.tol),
        measures=jax.tree_util.tree_map(pick, measures),
        values=values,
        violations=violations,
        gaits=gaits,
        history={k: np.asarray([h[k] for h in history]) for k in (history[0] if history else {})},
        status=status,
        steps=int(state.step),
        scales=scales,
    )


def _evaluate_full(space, robot, problem, scales, config, params):
    m = make_evaluator("full", config.nodes)(space.gait(params), robot)
    return np.asarray(problem.value(m, scales)), np.asarray(problem.violation(m, scales)), m


def _ranking(values, violations, tol):
    """Start indices, best first: the feasible ones by value, then the others by violation."""
    feasible = violations <= tol
    return np.lexsort((np.where(feasible, -values, violations), ~feasible))
