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
steps. Each start then goes back to its best feasible iterate (`State.best_params`) where
that beats the one it ended on, so that a run never returns less than it passed through
(its warm start included), and eight projections polish every start. With a surrogate
evaluator the `refine_top` best starts are refined on the full model for `refine_steps`
steps. The result is the best feasible start on the full model, with the spread over all
starts.

**Warm start.** `init=gait` makes start 0 that gait (a previous result, `tj.load_gait`),
exactly where it lies inside the amplitude box.
Where the problem has a closed-form small-amplitude counterpart (`Problem.stroke`), the
next start is `trijax.optimal_stroke` at half of `eps_max`.

**Progress.** With `progress=True` every phase prints one timing line (`Phases`: setup,
the first step, which compiles, the steps, the polish, the final evaluation) and a progress
line shows the best objective so far among feasible starts, in the seed's units (SI with
`units=`). The final evaluation reuses the compiled step (every start frozen), so the
result costs no second program.

**Checkpoints.** `checkpoint_dir` is a run folder (`trijax._io._runfolder`): its manifest
records the run's options (everything but `steps` and `checkpoint_every`, so a run can be
extended), a lock keeps a second writer out, and every `checkpoint_every` steps, on
SIGINT/SIGTERM and at the end of each phase the whole state (parameters, optimiser state,
best iterates, multipliers, penalties, flags, step, RNG key) is written atomically, with the software
versions and a digest; the history is appended to `history-<phase>.jsonl` (never
rewritten whole), and the checkpoint records how much of it belongs to the saved state.
Resuming reloads them and continues. XLA on the CPU is deterministic, so a resumed run ends
**bit for bit** equal to an uninterrupted one on the same machine and software versions
(tested); on other hardware expect agreement to rounding.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import signal
import threading

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._compile import RUN_ONCE_CPU, stored_jit
from .._core._units import Units
from .._core._gait import Gait, check_finite
from .._io import _ahead
from .._io._progress import Phases, Progress
from .._io._runfolder import RunFolder
from .._precision import on_host, xp_of
from ._evaluators import EVALUATORS, FullEvaluator, Measures, make_evaluator
from ._objectives import Problem, Scales
from ._solvers import OPTIMIZERS, Solver, freeze
from ._space import GaitSpace, _peak
from ._task import Task


_INT_MAX = 2**31 - 1  # step counters and integer settings are int32 leaves of the compiled step


def _integer(lo, hi=_INT_MAX):
    def ok(v):
        return isinstance(v, (int, np.integer)) and not isinstance(v, bool) and lo <= v <= hi
    return ok, f"an integer in [{lo}, {hi}]"


def _real(lo, hi, lo_open=True):
    def ok(v):
        return (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                and math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi)
    return ok, f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"


def _name_in(table):
    return (lambda v: isinstance(v, str) and v in table), f"one of {tuple(table)}"


def _nodes_rule():
    from .._core._period import check_nodes

    def ok(v):
        if v is None:
            return True
        try:
            check_nodes(v, 1)
        except ValueError:
            return False
        return v <= 1 << 20
    return ok, "None or a multiple of 4 in [8, 1048576] (the per-period map's rule)"


# The rule of every setting, checked at construction (and by the command line, whose flags
# are these fields): `name -> (ok(value), what it must be)`.
FIELD_RULES = {
    "starts": _integer(1), "steps": _integer(1), "optimizer": _name_in(OPTIMIZERS),
    # Raw parameters are O(1): a step of 100 already throws every start to the saturated
    # edge of the amplitude box.
    "learning_rate": _real(0.0, 100.0), "evaluator": _name_in(EVALUATORS),
    "refine_steps": _integer(0), "refine_top": _integer(1), "seed": _integer(0, 2**63 - 1),
    "init_scale": _real(0.0, 1e3), "warm_start": ((lambda v: isinstance(v, (bool, np.bool_))), "true or false"),
    "gtol": _real(0.0, 1e3), "ftol": _real(0.0, 1.0), "patience": _integer(1), "al_every": _integer(1),
    "mu0": _real(0.0, 1e12), "mu_growth": _real(1.0, 1e3, lo_open=False), "mu_max": _real(0.0, 1e300),
    "checkpoint_every": _integer(1), "nodes": _nodes_rule(),
}


@dataclasses.dataclass(frozen=True)
class OptimizeConfig:
    """Optimiser settings (see the module docstring). `optimizer` names a rule in
    `OPTIMIZERS`, `evaluator` one in `EVALUATORS`; `nodes` applies to the full model.

    Every field is checked at construction (`FIELD_RULES`: type and range; `mu_max >= mu0`;
    a surrogate evaluator with `refine_steps > 0` refines `refine_top >= 1` starts), so a bad
    number fails here with a message naming it, not later in the run. These fields and their
    defaults are also the command line's (`trijax optimize --help`)."""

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
        for f in dataclasses.fields(self):
            ok, what = FIELD_RULES[f.name]
            v = getattr(self, f.name)
            if not ok(v):
                raise ValueError(f"{f.name} must be {what}, got {v!r}")
        if self.mu_max < self.mu0:
            raise ValueError(f"mu_max must be at least mu0 = {self.mu0:g}, got {self.mu_max!r}")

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
    best_params: dict  # each start's best feasible iterate so far (its `params` until there is one)
    best_value: jax.Array  # its objective (-inf until a feasible iterate)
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
    phases: dict  # seconds per phase (`Phases`): setup, optimise-compile, optimise, polish, ...


# ----------------------------------------------------------------------------------------
# The compiled piece: one module-level jit of (state, task, solver) pytrees. Repeated and
# resumed runs in one process, and runs that differ only in numbers, reuse its code.
# ----------------------------------------------------------------------------------------


@stored_jit  # a new process loads the traced step (trijax/_compile.py)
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
    if max(1, n) == 1:  # one cotangent: the reverse pass traced once, not under `vmap` too
        (back,) = pullback(jax.tree_util.tree_map(lambda x: x[0], cotangents))
        back = jax.tree_util.tree_map(lambda x: x[None], back)
    else:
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
    # The iterate this half-iteration started from, kept where it is the start's best feasible one.
    better = (viol <= problem.tol) & (value > state.best_value)
    new = dataclasses.replace(new, best_value=jnp.where(better, value, state.best_value),
                              best_params=freeze(~better, state.params, state.best_params))
    return new, {"loss": loss, "value": value, "violation": viol, "gnorm": gnorm, "measures": m}


_STEP, _PROJECT = np.bool_(False), np.bool_(True)


def _fresh_state(solver: Solver, params, task: Task, key) -> State:
    b = params["coef"].shape[0]
    return State(
        params=params,
        opt_state=solver.init(params),
        best_params=params,
        best_value=jnp.full((b,), -jnp.inf, jnp.float64),
        # Explicit dtypes: a weakly typed leaf would change type after one step and
        # trigger a second compilation.
        lam_eq=jnp.zeros((b, task.problem.n_eq), jnp.float64),
        lam_in=jnp.zeros((b, task.problem.n_ineq), jnp.float64),
        mu=jnp.broadcast_to(solver.mu0, (b,)),
        viol_prev=jnp.full((b,), jnp.inf, jnp.float64),
        prev_loss=jnp.full((b,), jnp.inf, jnp.float64),
        stall=jnp.zeros((b,), jnp.int32),
        done=jnp.zeros((b,), bool),
        step=jnp.zeros((), jnp.int32),
        key=key,
    )


_fresh_state_jit = stored_jit(_fresh_state, cpu_options=RUN_ONCE_CPU)  # one program, run once per phase


def _lower_step(solver: Solver, task: Task, starts: int, key):
    """The phase's fresh state and `_iterate` lowered for `starts` starts of `task` from the
    shapes alone: the abstract signatures of the phase's first calls, so that those find
    them compiled once `_compile_lowered` has run. Only jitted functions are traced here,
    so a repeated run finds everything in their caches and traces nothing."""
    fresh = _fresh_state_jit.lower(solver, task.space.params_shape(key, starts), task, key)
    state = fresh.out_info
    steps = jnp.asarray(1.0, jnp.float64)
    return fresh, _iterate.lower(state, task, solver, steps, _STEP, state.done)


def _compile_lowered(lowered):
    for program in lowered:  # in the order of the phase's calls
        program.compile()


def _step_ahead(solver: Solver, task: Task, starts: int, key, trace_here: bool):
    """A ticket (`_ahead`) for the phase's programs compiled on the background thread.
    `trace_here`: trace and lower them on this thread first. Tracing holds Python's lock,
    so the first phase's step, on which the run waits first, is traced before anything
    else competes for it; its compilation (in C++, without the lock) then overlaps the
    starts and the warm start. Ahead-of-time work never raises: the real call then
    compiles, or raises, as it would have."""
    if not trace_here:
        return _ahead.submit(lambda: _compile_lowered(_lower_step(solver, task, starts, key)))
    try:
        lowered = _lower_step(solver, task, starts, key)
    except Exception:  # noqa: BLE001 -- as a failed ahead-of-time task (`_ahead`)
        return None
    return _ahead.submit(_compile_lowered, lowered)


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


class _Display:
    """The progress line's numbers in the user's units: the objective's normalised value
    times `ratio`, the ratio of the objective evaluated with the display scales to the
    normalised one (objectives are a measure over a scale, so the ratio is a constant;
    display scales of 1 give the seed's units, those of a `Units` give SI)."""

    def __init__(self, problem: Problem, scales: Scales, units=None):
        self.label = problem.objective.describe()
        if units is None:
            shown, self.unit = Scales(*(jnp.ones((), jnp.float64) for _ in range(3))), "seed units"
        else:
            shown = Scales(speed=jnp.asarray(1.0 / units.speed_m_per_s(1.0)), omega=jnp.asarray(1.0 / units.omega),
                           power=jnp.asarray(1.0 / units.power_w(1.0)))
            self.unit = "SI"
        probe = Measures(velocity=jnp.asarray([0.6, 0.8]), omega=jnp.asarray(0.7), speed=jnp.asarray(1.0),
                         power=jnp.asarray(1.3))
        norm = float(problem.objective.value(probe, scales))
        self.ratio = float(problem.objective.value(probe, shown)) / norm if norm else float("nan")
        self.best = -np.inf  # best feasible normalised value so far

    def value(self, normalised: float) -> str:
        if not np.isfinite(self.ratio):
            return f"{normalised:+.6g} (normalised)"
        return f"{normalised * self.ratio:+.6g} ({self.unit})"

    def status(self, entry) -> str:
        if entry["feasible"]:
            self.best = max(self.best, entry["best_value"])
        head = (f"best so far {self.label} {self.value(self.best)}" if np.isfinite(self.best)
                else f"no feasible start yet (least violation {entry['best_violation']:.1e})")
        return f"{head}; now feasible {entry['feasible']}/{entry['starts']}, converged {entry['done']}"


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
    phases: Phases
    units: object = None

    ahead: dict = dataclasses.field(default_factory=dict)  # phase name -> ticket of its step's compilation

    def fresh_state(self, params, task: Task, key) -> State:
        return _fresh_state_jit(self.solver, params, task, key)

    def phase(self, name: str, label: str, task: Task, steps: int, params, key):
        """Run (or resume) phase `name` for `steps` steps; `(state, history, status)` with
        the final parameters polished. The first step is timed apart: it compiles the step
        (or loads it from JAX's persistent cache)."""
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

        display = _Display(task.problem, task.scales, self.units)
        for h in history:  # a resumed run's best so far
            display.status(h)
        clock = self.phases
        if int(state.step) < steps and not bool(jnp.all(state.done)):
            clock.start(f"{label}-compile", f"compiling the {label} step (the first step; JAX's cache may hold it)")
            _ahead.wait(self.ahead.get(name))  # compiled ahead: never a second compilation
        bar = None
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
            if bar is None:
                clock.stop()
                clock.start(label, f"steps {at + 1}-{steps} of {task.problem.describe()}, "
                                   f"{params['coef'].shape[0]} starts")
                bar = Progress(label, steps, unit="steps", enabled=self.progress, start=at)
            bar.update(at, display.status(entry))
            if self.callback is not None:
                self.callback(label, at, state)
            if self.signals.caught is not None or (self.stop_after is not None and at >= self.stop_after):
                save()
                bar.close()
                clock.stop(f"interrupted at step {at}")
                raise Interrupted(path, at)
            if at % self.config.checkpoint_every == 0:
                save()
        if bar is not None:
            bar.close(display.status(history[-1]))
            clock.stop(f"{taken} taken in all, {int(jnp.sum(state.done))} starts converged")
        if taken or (self.folder and not self.folder.exists(checkpoint)):
            save()
        status = "converged" if bool(jnp.all(state.done)) else "max_steps"
        # Deterministic in the checkpointed state, so a resumed run polishes identically.
        polished = _with_best(self.solver, task, state)
        if constrained:
            clock.start("polish", f"{POLISH} projections onto the constraints")
            none = jnp.zeros_like(state.done)
            for _ in range(POLISH):
                polished, _ = _iterate(polished, task, self.solver, steps_arr, _PROJECT, none)
            jax.block_until_ready(polished.params)
            clock.stop()
        return polished, history, status


def _init_coef(space: GaitSpace, init: Gait):
    """Raw coefficients that give `init`'s oscillation exactly in `space` (about the space's
    mean) where it lies inside the amplitude box, or, where it reaches or leaves the box's
    edge (the map's `tanh` reaches it only at infinity), the same shape at 98% of it."""
    if not isinstance(init, Gait) or init.batch_shape:
        raise ValueError("init must be one trijax.Gait (no batch axes)")
    if space.free_mean:
        raise ValueError("init (a warm start) needs a fixed mean: the free-mean space has no exact preimage")
    if init.harmonics > space.harmonics:
        raise ValueError(f"the init gait has {init.harmonics} harmonics, the space only {space.harmonics}")
    check_finite(init, "init")
    cos = _pad(init.cos, space.harmonics)
    sin = _pad(init.sin, space.harmonics)
    rel = float(jnp.max(_peak(space, cos, sin) / (space.eps_max * space.mean)))  # the space's map's own peak
    if not rel > 0:
        raise ValueError("the init gait has no oscillation (all its coefficients are zero)")
    # Exact up to the edge: an optimiser's result usually lies just inside it (the optimum of
    # a speed or efficiency is on the bound), and 98% of the box lost it 6% of its speed.
    return space.params_from_gait(init, fraction=rel if rel < 1.0 else 0.98)["coef"]


def _pad(x, harmonics):
    from .._core._fourier import pad_harmonics

    return pad_harmonics(jnp.asarray(x, jnp.float64), harmonics)


@jax.jit  # one program, not one per eager operation
def _seed_keys(seed):
    """`(key, sub)`: `jax.random.split(jax.random.PRNGKey(seed))`."""
    key, sub = jax.random.split(jax.random.PRNGKey(seed))
    return key, sub


def _initial_params(task: Task, config: OptimizeConfig, key, init_row=None):
    """Random starts; start 0 is `init_row` (`_init_coef` of the warm start) when given, the
    next the closed-form small-amplitude optimum where the problem has one (module
    docstring)."""
    space = task.space
    params = space.init(key, config.starts, scale=config.init_scale)
    rows = [] if init_row is None else [init_row]
    kind = task.problem.stroke()
    if config.warm_start and kind is not None and not space.free_mean:
        from .._theory._strokes import optimal_stroke

        stroke = optimal_stroke(space.mean, task.robot, kind, amplitude=0.5 * space.eps_max)
        rows.append(space.params_from_gait(stroke.gait, fraction=0.9)["coef"])
    rows = rows[: config.starts]
    if not rows:
        return params

    def with_rows(a):  # on the host where concrete (`on_host`): eager scatters compile per shape
        xp = xp_of(a)
        return xp.concatenate([xp.stack([xp.asarray(r) for r in rows]), a[len(rows):]])

    return dict(params, coef=on_host(with_rows, params["coef"]))


def _run_options(space: GaitSpace, problem: Problem, config: OptimizeConfig, init=None) -> dict:
    """What a run folder of `optimize` records and must match to be resumed."""
    robot = space.robot
    options = {"space": space.options(),
               "robot": {"radius": float(robot.radius), "model": robot.model.name, **robot.structure_options()},
               "problem": problem.options(), "optimizer": config.options()}
    if init is not None:
        options["init"] = {k: np.asarray(getattr(init, k)).tolist() for k in ("mean", "cos", "sin")}
    return options


def optimize(space: GaitSpace, problem: Problem, config: OptimizeConfig = OptimizeConfig(), *,
             checkpoint_dir: str | None = None, resume: bool = False, progress: bool = False,
             stop_after: int | None = None, callback=None, init: Gait | None = None, units=None,
             phases: Phases | None = None) -> OptimizeResult:
    """Optimise `problem` over `space` (module docstring); the robot is `space.robot`.

    - `checkpoint_dir`: the run folder (`manifest.json`, `checkpoint-main.eqx`,
      `checkpoint-refine.eqx`); a folder holding this run is resumed with `resume=True` and
      refused otherwise, one holding another run is refused.
    - `stop_after`: stop (checkpoint saved, `Interrupted` raised) after this many steps of the
      current phase, as a signal would; for tests and time-sliced runs.
    - `callback(phase, step, state)`: called on the host after every step (e.g. to inspect
      `space.gait(state.params)`).
    - `init`: a warm start (e.g. `tj.load_gait("result.json").gait`): start 0 is this gait's
      oscillation about the space's mean (exactly, if it lies within `eps_max`; else the
      same shape at 98% of the bound), padded to the space's harmonics.
    - `progress`: a progress line and one timing line per phase on stderr (compiling,
      optimising, polishing, evaluating); `units` (a `tj.Units`) shows the objective in SI
      instead of the seed's units; `phases` (a `Phases`) collects the timings (also in
      `result.phases`).
    """
    if not isinstance(space, GaitSpace) or not isinstance(problem, Problem):
        raise ValueError("optimize(space, problem, config) needs a GaitSpace (which holds the robot) and a Problem")
    if not isinstance(config, OptimizeConfig):
        raise ValueError(f"config must be an OptimizeConfig, got {type(config).__name__}")
    checks.flag("resume", resume)
    checks.flag("progress", progress)
    checks.integer("stop_after", stop_after, optional=True)
    if not (checkpoint_dir is None or isinstance(checkpoint_dir, (str, os.PathLike))):
        raise ValueError(f"checkpoint_dir must be a folder's path or None, got {type(checkpoint_dir).__name__}")
    if callback is not None and not callable(callback):
        raise ValueError(f"callback must be a callable or None, got {type(callback).__name__}")
    for name, value, cls, kind in (("units", units, Units, "a trijax.Units"), ("phases", phases, Phases, "a Phases")):
        if value is not None and not isinstance(value, cls):
            raise ValueError(f"{name} must be {kind} or None, got {type(value).__name__}")
    evaluator = make_evaluator(config.evaluator, config.nodes)
    if evaluator.needs_equilateral and (space.free_mean or np.ptp(np.asarray(space.mean)) > 0):
        raise ValueError(f"the {config.evaluator} evaluator needs an equilateral fixed mean triangle")
    task = Task(space, problem, evaluator)
    full = task if isinstance(evaluator, FullEvaluator) else task.with_evaluator(FullEvaluator(config.nodes))
    clock = Phases(enabled=progress) if phases is None else phases
    # A bad warm start, and a folder that refuses this run, are refused before anything is
    # compiled ahead (which the error would otherwise wait for).
    init_row = None if init is None else _init_coef(space, init)
    folder = RunFolder(checkpoint_dir, "optimize", _run_options(space, problem, config, init),
                       claims=("checkpoint-", "history-")) if checkpoint_dir else None
    # A start that fails leaves nothing in the folder to block the rerun (`RunFolder`).
    with folder.open(resume) if folder else contextlib.nullcontext():
        clock.start("setup", "starts" + (" with the warm start" if init_row is not None or problem.stroke() else ""))
        key, sub = _seed_keys(config.seed)
        solver = config.solver()
        # The phases' steps compile on a background thread (`_ahead`) while the starts are drawn.
        ahead = {"main": _step_ahead(solver, task, config.starts, key, trace_here=True)}
        if not isinstance(evaluator, FullEvaluator) and config.refine_steps > 0:
            refine_starts = min(config.refine_top, config.starts)
            ahead["refine"] = _step_ahead(solver, full, refine_starts, key, trace_here=False)
        try:
            params = _initial_params(task, config, sub, init_row)
            jax.block_until_ready(params)
            clock.stop()
            with _Signals() as signals:
                run = _Run(solver, config, folder, progress, stop_after, signals, callback, clock, units, ahead)
                state, history, status = run.phase("main", "optimise", task, config.steps, params, key)
                state_task = task if isinstance(evaluator, FullEvaluator) else None
                history = [dict(h, phase="main") for h in history]
                if not isinstance(evaluator, FullEvaluator) and config.refine_steps > 0:
                    values, violations, _ = _evaluate(full, state.params)
                    order = _ranking(values, violations, float(problem.tol))[:refine_starts]
                    top = jax.tree_util.tree_map(lambda x: x[jnp.asarray(order)], state.params)
                    state, refined, status = run.phase("refine", "refine", full, config.refine_steps, top, key)
                    state_task = full
                    history += [dict(h, phase="refine") for h in refined]
        finally:  # nothing compiled ahead outlives the run
            for ticket in ahead.values():
                _ahead.settle(ticket)
    clock.start("evaluate", "every final start on the full model")
    if state_task is full:  # the last phase ran on the full model: its compiled step evaluates
        values, violations, measures = _evaluate_by_step(run.solver, full, state)
    else:
        values, violations, measures = _evaluate(full, state.params)
    best = int(_ranking(values, violations, float(problem.tol))[0])
    feasible = violations <= float(problem.tol)
    display = _Display(problem, task.scales, units)
    clock.stop(f"feasible {int(feasible.sum())}/{values.size}, best {display.label} "
               f"{display.value(float(values[best]))}" + ("" if feasible[best] else " (infeasible)"))
    gaits = space.gait(state.params)
    pick = lambda x: on_host(lambda a: a[best], x)  # noqa: E731  (eager indexing compiles per shape)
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
        phases=dict(clock.seconds),
    )


def _with_best(solver: Solver, task: Task, state: State):
    """`state` with each start's parameters those of its best feasible iterate
    (`State.best_params`) where that beats the iterate the start ended on, or where that one
    is infeasible: a run never returns less than it passed through (a warm start that the
    first steps left, the oscillation of Adam's last steps). The end's values come from the
    phase's own compiled step (`_evaluate_by_step`)."""
    value, viol, _ = _evaluate_by_step(solver, task, state)
    end = np.where(viol <= float(task.problem.tol), value, -np.inf)
    back = np.asarray(state.best_value) > end
    if not back.any():
        return state

    def pick(best, now):  # on the host (`on_host`): an eager `where` compiles per shape
        rows = back.reshape(back.shape + (1,) * (np.ndim(now) - 1))
        return on_host(lambda x: xp_of(x).where(rows, np.asarray(best), x), now)

    return dataclasses.replace(state, params=jax.tree_util.tree_map(pick, state.best_params, state.params))


def _evaluate(task: Task, params):
    """Objective, violation (numpy) and measures of every start, eagerly (the full model's
    per-period kernel is compiled once per shape, whatever the problem)."""
    m = task.measures(params)
    value, viol = task.score(m)
    return np.asarray(value), np.asarray(viol), m


def _evaluate_by_step(solver: Solver, task: Task, state: State):
    """`_evaluate` by the compiled step itself (no second program to compile): a step with
    every start frozen leaves the parameters as they are and reports the measures there."""
    frozen = jnp.ones_like(state.done)
    _, info = _iterate(dataclasses.replace(state, done=frozen), task, solver, jnp.asarray(1.0, jnp.float64), _PROJECT,
                       frozen)
    return np.asarray(info["value"]), np.asarray(info["violation"]), info["measures"]


def _ranking(values, violations, tol):
    """Start indices, best first: the feasible ones by value, then the others by violation."""
    feasible = violations <= tol
    return np.lexsort((np.where(feasible, -values, violations), ~feasible))
