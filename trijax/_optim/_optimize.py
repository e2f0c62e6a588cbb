"""Multi-start gait optimisation: one jitted step for all starts.

`optimize(space, problem, config)` maximises `problem`'s objective over the valid gaits of
`space` (a `GaitSpace`, which holds the robot: every iterate is a valid gait by
construction) from `config.starts` starts at once. The compiled code takes three pytrees,
the `Task` (space, problem, evaluator), the `Solver` (descent rule and numeric settings)
and the `State`; all numbers are array leaves, so runs that differ only in numbers
(tolerances, targets, directions, `eps_max`, the radius, learning rate, `gtol`, `ftol`,
`mu0`, `mu_growth`, `mu_max`, `patience`, `al_every`, the phase length) share one
compilation.

Constraints are handled by an **augmented Lagrangian** (`trijax._optim._task`), minimised
by the solver's rule (`trijax._optim._solvers`: Adam or L-BFGS). Every `al_every` steps
the multipliers are updated, `lam <- lam + mu c`, and `mu` grows by `mu_growth` (up to
`mu_max`) where the violation did not fall by 4x; after every step one Gauss-Newton
projection keeps the iterates on the constraint manifold while the multipliers converge.
A start is *done* when it is feasible (normalised violation <= `problem.tol`) and
stationary (gradient norm <= `gtol`, or relative loss change <= `ftol` for `patience`
steps); done starts are frozen, and the run stops when all are done or after `steps`
steps. Eight projections then polish every start. With a surrogate evaluator the
`refine_top` best starts are refined on the full model for `refine_steps` steps. The result
is the best feasible start on the full model, with the spread over all starts.

**Warm start.** Where the problem has a closed-form small-amplitude counterpart
(`Problem.stroke`), start 0 is `trijax.optimal_stroke` at half of `eps_max`.

**Checkpoints.** `checkpoint_dir` is a run folder (`trijax._io._runfolder`): its manifest
records the run's options (everything but `steps` and `checkpoint_every`, so a run can be
extended), a lock keeps a second writer out, and every `checkpoint_every` steps, on
SIGINT/SIGTERM and at the end of each phase the whole state (parameters, optimiser state,
multipliers, penalties, flags, step, RNG key) is written atomically, with the software
versions and a digest; the history is appended to `history-<phase>.jsonl` (never
rewritten whole), and the checkpoint records how much of it belongs to the saved state.
Resuming reloads them and continues. XLA on the CPU is deterministic, so a resumed run ends
**bit for bit** equal to an uninterrupted one on the same machine and software versions
(tested); on other hardware expect agreement to rounding.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import threading

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._core._gait import Gait
from .._io._progress import Progress
from .._io._runfolder import RunFolder
from ._evaluators import EVALUATORS, FullEvaluator, Measures, make_evaluator
from ._objectives import Problem, Scales
from ._solvers import OPTIMIZERS, Solver, freeze
from ._space import GaitSpace
from ._task import Task


@dataclasses.dataclass(frozen=True)
class OptimizeConfig:
    """Optimiser settings (see the module docstring). `optimizer` names a rule in
    `OPTIMIZERS`, `evaluator` one in `EVALUATORS`; `nodes` applies to the full model."""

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
            raise ValueError(f"unknown optimizer {self.optimizer!r}; choose one of {tuple(OPTIMIZERS)}")
        if self.evaluator not in EVALUATORS:
            raise ValueError(f"unknown evaluator {self.evaluator!r}; choose one of {tuple(EVALUATORS)}")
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

    def solver(self) -> Solver:
        return OPTIMIZERS[self.optimizer].from_config(self)

    def options(self) -> dict:
        """The settings a run folder must match: all but `steps` and `checkpoint_every`."""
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
        where = f"checkpoint saved to {checkpoint}" if checkpoint else "no checkpoint folder given"
        super().__init__(f"interrupted at step {step}; {where}")
        self.checkpoint = checkpoint
        self.step = step


class OptimizeResult(eqx.Module):
    """The outcome of `optimize`. `values`/`violations`: every final start on the full model
    (normalised units, see `trijax._optim._objectives`)."""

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
# The compiled piece: one module-level jit of (state, task, solver) pytrees. Repeated and
# resumed runs in one process, and runs that differ only in numbers, reuse its code.
# ----------------------------------------------------------------------------------------


@jax.jit
def _iterate(state: State, task: Task, solver: Solver, steps, project, keep):
    """Half an iteration for all starts, chosen by the traced flag `project`:

    - a **step** (`project` false): every `al_every` steps the multiplier update
      (`lam <- lam + mu c`, `mu` grown where the violation did not fall 4x), then the
      solver's update of the augmented Lagrangian, then the stationarity and done flags;
    - a **projection** (`project` true): one Gauss-Newton step of the starts not in `keep`.

    Both need the measures at `state.params` and one batched reverse pass through the
    evaluator (the step: the Lagrangian's gradient; the projection: the residual's Jacobian
    rows), so they share this one function and the physics' reverse pass, the costly part
    to compile, is compiled once per problem. The reverse pass takes `max(1, n)` cotangents
    (`n` constraint components); a step uses the first. Returns `(state, info)`, `info`
    the loss, objective, violation and gradient norm at the iterate the step started from.
    """
    problem, scales = task.problem, task.scales
    n = problem.n_eq + problem.n_ineq
    m, pullback = jax.vjp(task.measures, state.params)
    value, viol = task.score(m)
    due = ~project & (state.step > 0) & (state.step % solver.al_every == 0)
    update = due & ~state.done
    ce, ci = problem.equality(m, scales), problem.inequality(m, scales)
    mu = state.mu[:, None]
    grow = update & (viol > 0.25 * state.viol_prev) & (viol > problem.tol)
    stepped = dataclasses.replace(
        state,
        lam_eq=jnp.where(update[:, None], state.lam_eq + mu * ce, state.lam_eq),
        lam_in=jnp.where(update[:, None], jnp.maximum(0.0, state.lam_in + mu * ci), state.lam_in),
        mu=jnp.where(grow, jnp.minimum(state.mu * solver.mu_growth, solver.mu_max), state.mu),
        viol_prev=jnp.where(due, viol, state.viol_prev),
        stall=jnp.where(due, 0, state.stall),
        opt_state=solver.reset(state.opt_state, state.params, update),
    )

    def lagrangian(mm):
        return task.lagrangian(mm, stepped.lam_eq, stepped.lam_in, stepped.mu)

    loss = lagrangian(m)
    dloss = jax.grad(lambda mm: jnp.sum(lagrangian(mm)))(m)
    if n:
        residual, pull_residual = jax.vjp(task.residual, m)
        (drows,) = jax.vmap(pull_residual)(jnp.broadcast_to(jnp.eye(n)[:, None, :], (n,) + residual.shape))
        first = jax.tree_util.tree_map(lambda d, g: jnp.zeros_like(d).at[0].set(g), drows, dloss)
        cotangents = jax.tree_util.tree_map(lambda a, b: jnp.where(project, a, b), drows, first)
    else:
        cotangents = jax.tree_util.tree_map(lambda g: g[None], dloss)
    (back,) = jax.vmap(pullback)(cotangents)  # like params, leading axis: the cotangents

    def step(_):
        grad = jax.tree_util.tree_map(lambda x: x[0], back)
        params, opt_state, gnorm = solver.descend(task, stepped, loss, grad, state.step / steps)
        small = jnp.abs(loss - state.prev_loss) <= solver.ftol * jnp.maximum(1.0, jnp.abs(loss))
        stall = jnp.where(small, stepped.stall + 1, 0)
        stationary = (gnorm <= solver.gtol) | (stall >= solver.patience)
        new = dataclasses.replace(
            stepped,
            params=freeze(state.done, params, state.params),
            opt_state=freeze(state.done, opt_state, stepped.opt_state),
            prev_loss=loss,
            stall=stall,
            done=state.done | (stationary & (viol <= problem.tol)),
            step=state.step + 1,
        )
        return new, gnorm

    def projection(_):
        moved = task.gauss_newton(state.params, residual, back)
        params = freeze(keep, moved, state.params)
        return dataclasses.replace(state, params=params), jnp.zeros_like(loss)

    new, gnorm = jax.lax.cond(project, projection, step, None) if n else step(None)
    return new, {"loss": loss, "value": value, "violation": viol, "gnorm": gnorm}


_STEP, _PROJECT = np.bool_(False), np.bool_(True)


POLISH = 8  # projections after a phase: meet the constraint tolerance to rounding


# ----------------------------------------------------------------------------------------
# The driver
# ----------------------------------------------------------------------------------------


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


def _status_text(entry):
    return (f"best {entry['best_value']:+.5g}, violation {entry['best_violation']:.1e}, "
            f"feasible {entry['feasible']}/{entry['starts']}, done {entry['done']}")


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


@dataclasses.dataclass
class _Run:
    """The host side of one `optimize` call: what every phase shares."""

    solver: Solver
    config: OptimizeConfig
    folder: RunFolder | None
    progress: bool
    stop_after: int | None
    signals: _Signals
    callback: object

    def fresh_state(self, params, task: Task, key) -> State:
        b = params["coef"].shape[0]
        return State(
            params=params,
            opt_state=self.solver.init(params),
            # Explicit dtypes: a weakly typed leaf would change type after one step and
            # trigger a second compilation.
            lam_eq=jnp.zeros((b, task.problem.n_eq), jnp.float64),
            lam_in=jnp.zeros((b, task.problem.n_ineq), jnp.float64),
            mu=jnp.broadcast_to(self.solver.mu0, (b,)),
            viol_prev=jnp.full((b,), jnp.inf, jnp.float64),
            prev_loss=jnp.full((b,), jnp.inf, jnp.float64),
            stall=jnp.zeros((b,), jnp.int32),
            done=jnp.zeros((b,), bool),
            step=jnp.zeros((), jnp.int32),
            key=key,
        )

    def phase(self, name: str, label: str, task: Task, steps: int, params, key):
        """Run (or resume) phase `name` for `steps` steps; `(state, history, status)` with
        the final parameters polished."""
        checkpoint, log = f"checkpoint-{name}.eqx", f"history-{name}.jsonl"
        path = self.folder.file(checkpoint) if self.folder else None
        state = self.fresh_state(params, task, key)
        history = []
        if self.folder:
            # The history is appended to its log; the checkpoint records the log's length,
            # and lines of steps after it (to be recomputed) are cut off here.
            size = 0
            if self.folder.exists(checkpoint):
                state, extra = self.folder.load_tree(checkpoint, state)
                size = extra.get("history_bytes", 0)
            history = self.folder.read_lines(log, size)
        logged = len(history)

        def save():
            nonlocal logged
            if self.folder:
                size = self.folder.append_lines(log, history[logged:])
                logged = len(history)
                self.folder.save_tree(checkpoint, state, {"phase": name, "history_bytes": size})

        bar = Progress(label, steps, unit="steps", enabled=self.progress, start=int(state.step))
        steps_arr = jnp.asarray(steps, jnp.float64)
        constrained = task.problem.n_eq + task.problem.n_ineq > 0
        taken = 0
        while int(state.step) < steps and not bool(jnp.all(state.done)):
            before = state.done
            state, info = _iterate(state, task, self.solver, steps_arr, _STEP, before)
            if constrained:
                state, _ = _iterate(state, task, self.solver, steps_arr, _PROJECT, before)
            taken += 1
            at = int(state.step)
            entry = _history_entry(at, info, float(task.problem.tol))
            entry["done"] = int(jnp.sum(state.done))
            history.append(entry)
            bar.update(at, _status_text(entry))
            if self.callback is not None:
                self.callback(label, at, state)
            if self.signals.caught is not None or (self.stop_after is not None and at >= self.stop_after):
                save()
                bar.close()
                raise Interrupted(path, at)
            if at % self.config.checkpoint_every == 0:
                save()
        if history:
            bar.close(_status_text(history[-1]))
        if taken or (self.folder and not self.folder.exists(checkpoint)):
            save()
        status = "converged" if bool(jnp.all(state.done)) else "max_steps"
        # Deterministic in the checkpointed state, so a resumed run polishes identically.
        polished = state
        if constrained:
            none = jnp.zeros_like(state.done)
            for _ in range(POLISH):
                polished, _ = _iterate(polished, task, self.solver, steps_arr, _PROJECT, none)
        return polished, history, status


def _initial_params(task: Task, config: OptimizeConfig, key):
    space = task.space
    params = space.init(key, config.starts, scale=config.init_scale)
    kind = task.problem.stroke()
    if config.warm_start and kind is not None and not space.free_mean:
        from .._theory._strokes import optimal_stroke

        stroke = optimal_stroke(space.mean, task.robot, kind, amplitude=0.5 * space.eps_max)
        warm = space.params_from_gait(stroke.gait, fraction=0.9)["coef"]
        params = dict(params, coef=params["coef"].at[0].set(warm))
    return params


def _run_options(space: GaitSpace, problem: Problem, config: OptimizeConfig) -> dict:
    """What a run folder of `optimize` records and must match to be resumed."""
    robot = space.robot
    return {"space": space.options(),
            "robot": {"radius": float(robot.radius), "model": robot.model.name},
            "problem": problem.options(), "optimizer": config.options()}


def optimize(space: GaitSpace, problem: Problem, config: OptimizeConfig = OptimizeConfig(), *,
             checkpoint_dir: str | None = None, resume: bool = False, progress: bool = False,
             stop_after: int | None = None, callback=None) -> OptimizeResult:
    """Optimise `problem` over `space` (module docstring); the robot is `space.robot`.

    - `checkpoint_dir`: the run folder (`manifest.json`, `checkpoint-main.eqx`,
      `checkpoint-refine.eqx`); a folder holding this run is resumed with `resume=True` and
      refused otherwise, one holding another run is refused.
    - `stop_after`: stop (checkpoint saved, `Interrupted` raised) after this many steps of the
      current phase, as a signal would; for tests and time-sliced runs.
    - `callback(phase, step, state)`: called on the host after every step (e.g. to inspect
      `space.gait(state.params)`).
    """
    if not isinstance(space, GaitSpace) or not isinstance(problem, Problem):
        raise ValueError("optimize(space, problem, config) needs a GaitSpace (which holds the robot) and a Problem")
    if not isinstance(config, OptimizeConfig):
        raise ValueError(f"config must be an OptimizeConfig, got {type(config).__name__}")
    evaluator = make_evaluator(config.evaluator, config.nodes)
    if evaluator.needs_equilateral and (space.free_mean or np.ptp(np.asarray(space.mean)) > 0):
        raise ValueError(f"the {config.evaluator} evaluator needs an equilateral fixed mean triangle")
    task = Task(space, problem, evaluator)
    full = task.with_evaluator(FullEvaluator(config.nodes))
    key = jax.random.PRNGKey(config.seed)
    key, sub = jax.random.split(key)
    params = _initial_params(task, config, sub)
    folder = RunFolder(checkpoint_dir, "optimize", _run_options(space, problem, config), claims=("checkpoint-", "history-")) \
        if checkpoint_dir else None
    with _Signals() as signals:
        if folder:
            folder.open(resume)
        try:
            run = _Run(config.solver(), config, folder, progress, stop_after, signals, callback)
            state, history, status = run.phase("main", "optimise", task, config.steps, params, key)
            history = [dict(h, phase="main") for h in history]
            if not isinstance(evaluator, FullEvaluator) and config.refine_steps > 0:
                values, violations, _ = _evaluate(full, state.params)
                order = _ranking(values, violations, float(problem.tol))[: min(config.refine_top, config.starts)]
                top = jax.tree_util.tree_map(lambda x: x[jnp.asarray(order)], state.params)
                state, refined, status = run.phase("refine", "refine", full, config.refine_steps, top, key)
                history += [dict(h, phase="refine") for h in refined]
        finally:
            if folder:
                folder.close()
    values, violations, measures = _evaluate(full, state.params)
    best = int(_ranking(values, violations, float(problem.tol))[0])
    gaits = space.gait(state.params)
    pick = lambda x: x[best]  # noqa: E731
    return OptimizeResult(
        gait=jax.tree_util.tree_map(pick, gaits),
        value=float(values[best]),
        violation=float(violations[best]),
        feasible=bool(violations[best] <= float(problem.tol)),
        measures=jax.tree_util.tree_map(pick, measures),
        values=values,
        violations=violations,
        gaits=gaits,
        history={k: np.asarray([h[k] for h in history]) for k in (history[0] if history else {})},
        status=status,
        steps=int(state.step),
        scales=task.scales,
    )


def _evaluate(task: Task, params):
    """Objective, violation (numpy) and measures of every start, eagerly (the full model's
    per-period kernel is compiled once per shape, whatever the problem)."""
    m = task.measures(params)
    value, viol = task.score(m)
    return np.asarray(value), np.asarray(viol), m


def _ranking(values, violations, tol):
    """Start indices, best first: the feasible ones by value, then the others by violation."""
    feasible = violations <= tol
    return np.lexsort((np.where(feasible, -values, violations), ~feasible))
