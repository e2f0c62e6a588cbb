"""Changing any number of an optimisation never recompiles, nor even retraces.

Every trace of a jitted function (a jit cache miss) and every XLA compilation in the
process is counted (`jax.monitoring`'s trace and backend-compile events, which also fire
for the small eager operations around the jitted step; counting traces too catches a
retrace that a persistent compilation cache would answer without compiling). A short
optimisation runs once with base numbers; then each numeric setting is changed alone and
the run repeated: nothing may be traced or compiled, and where the setting acts within a
few steps the result must differ (so the number reached the computation).

The problems are those of test_optimize.py (same structure and number of starts), so the
compilations are shared with it; only `target_omega` has a problem of its own, and
L-BFGS runs on the small-amplitude theory: both compile in seconds (L-BFGS on the full
model, whose step holds the line search's own reverse passes and compiles for about 30 s,
is test_optimize.py's `test_lbfgs_improves_efficiency`)."""

import contextlib

import jax
import numpy as np
import pytest
import trijax as tj
from helpers import jax_events

EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace", "/jax/core/compile/backend_compile_duration": "compile"}
STARTS = 16  # as in test_optimize.py


@contextlib.contextmanager
def compilations():
    """`"trace: name"` / `"compile: name"` for every trace and compilation inside the block."""
    names = []
    with jax_events() as events:
        yield names
    names.extend(f"{EVENTS[event]}: {name}" for event, name in events if event in EVENTS)


BASE = dict(
    radius=0.4 / 3, mean=(1.0, 1.0, 1.0), eps_max=0.1, gap=0.0, margin=0.01,
    direction=0.3, target_omega=2e-3, target_radius=3.0, min_speed=2e-3, tol=1e-6,
    learning_rate=0.05, gtol=1e-6, ftol=1e-12, patience=25, al_every=2, mu0=10.0, mu_growth=3.0, mu_max=1e9,
    init_scale=1.0, seed=0, steps=5,
)
CHANGES = dict(
    radius=0.12, mean=(1.0, 1.1, 0.95), eps_max=0.12, gap=0.01, margin=0.02,
    direction=-0.7, target_omega=3e-3, target_radius=2.0, min_speed=3e-3, tol=1e3,
    learning_rate=0.02, gtol=1e-3, ftol=1.0, patience=3, al_every=3, mu0=30.0, mu_growth=5.0, mu_max=11.0,
    init_scale=0.5, seed=1, steps=6,
)
# The problem each setting is changed in (default: the zero-rotation efficiency problem of
# the oracle, resume and command-line tests, warm start included): (problem, evaluator).
PROBLEMS = {
    "zero-rotation": (lambda n: tj.Problem("efficiency", zero_rotation=True, tol=n["tol"]), "full"),
    "direction": (lambda n: tj.Problem("speed-along", direction=n["direction"]), "full"),
    "target_radius": (lambda n: tj.Problem("speed", target_radius=n["target_radius"]), "full"),
    "min_speed": (lambda n: tj.Problem("power", min_speed=n["min_speed"], tol=1e-3), "full"),
    "target_omega": (lambda n: tj.Problem("speed", target_omega=n["target_omega"]), "theory"),
    "lbfgs": (lambda n: tj.Problem("efficiency", tol=n["tol"]), "theory"),  # with optimizer="lbfgs"
}
# Settings with no visible effect in five steps: they act only through convergence flags
# of feasible starts (gtol, patience), on the construction check of the space (gap, margin),
# or when the violation stalls between multiplier updates (mu_growth, mu_max), which the
# projection after every step prevents this early.
NO_EFFECT_HERE = {"gap", "margin", "gtol", "patience", "mu_growth", "mu_max"}


def run(problem="zero-rotation", optimizer="adam", **numbers):
    n = BASE | numbers
    make, evaluator = PROBLEMS[problem]
    robot = tj.Robot(n["radius"], "rpy")
    space = tj.GaitSpace(robot, mean=n["mean"], harmonics=1, eps_max=n["eps_max"], gap=n["gap"], margin=n["margin"])
    config = tj.OptimizeConfig(
        starts=STARTS, steps=n["steps"], optimizer=optimizer, evaluator=evaluator, refine_steps=0, seed=n["seed"],
        init_scale=n["init_scale"],
        **{k: n[k] for k in ("learning_rate", "gtol", "ftol", "patience", "al_every", "mu0", "mu_growth", "mu_max")})
    trace = []

    def record(phase, step, state):
        trace.append(np.concatenate([np.asarray(state.mu), np.asarray(state.stall, float),
                                     np.asarray(state.done, float)]))

    res = tj.optimize(space, make(n), config, callback=record)
    return np.concatenate([res.values, res.violations, res.history["feasible"], np.ravel(trace)])


def test_the_counter_sees_traces_and_compilations():
    f = jax.jit(lambda x: x * 3.0 + 1.0)
    with compilations() as names:
        f(np.arange(7.0))
    # The function traced once (jax 0.8 also reports the traces of the jitted `jnp`
    # functions inside it) and compiled at most once (not if a persistent cache has it).
    assert names.count("trace: <lambda>") == 1
    assert names.count("compile: jit(<lambda>)") <= 1 and all(n.startswith(("trace", "compile")) for n in names)
    with compilations() as names:
        f(np.arange(7.0) + 1.0)  # new numbers, same shape: nothing
    assert names == []


@pytest.fixture(scope="module")
def base():
    """The base run of each problem, computed when first needed."""
    runs = {}

    def get(problem):
        if problem not in runs:
            with compilations() as names:  # compiles, unless an earlier test compiled the same structure
                first = run(problem)
            # The step is compiled ahead on a background thread from its shapes alone: the
            # run's own first step must find it compiled, not compile it a second time.
            assert names.count("compile: jit(_iterate)") <= 1, names
            with compilations() as names:
                again = run(problem)
            assert names == [], f"rerunning the same optimisation compiled {names}"
            np.testing.assert_array_equal(again, first)
            runs[problem] = first
        return runs[problem]

    return get


@pytest.mark.parametrize("setting", sorted(CHANGES))
def test_changing_a_number_does_not_recompile(base, setting):
    problem = setting if setting in PROBLEMS else "zero-rotation"
    reference = base(problem)
    with compilations() as names:
        changed = run(problem, **{setting: CHANGES[setting]})
    assert names == [], f"changing {setting} compiled {names}"
    if setting not in NO_EFFECT_HERE:
        assert changed.shape != reference.shape or not np.array_equal(changed, reference), f"{setting} had no effect"


LBFGS_CHANGES = ("radius", "mean", "eps_max", "tol", "gtol", "ftol", "patience", "seed", "steps")


def test_lbfgs_numbers_do_not_recompile():
    # L-BFGS on the unconstrained efficiency problem, searched on the small-amplitude theory.
    reference = run("lbfgs", "lbfgs")
    for setting in LBFGS_CHANGES:
        with compilations() as names:
            changed = run("lbfgs", "lbfgs", **{setting: CHANGES[setting]})
        assert names == [], f"changing {setting} with L-BFGS compiled {names}"
        if setting in ("radius", "mean", "eps_max", "seed", "steps"):
            assert changed.shape != reference.shape or not np.array_equal(changed, reference), f"{setting}: no effect"
