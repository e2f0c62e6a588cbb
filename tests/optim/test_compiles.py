"""Changing any number of an optimisation never recompiles.

Every XLA compilation in the process is counted (`jax.monitoring`'s backend-compile
event, which also fires for the small eager operations around the jitted step). A short
optimisation runs once with base numbers; then each numeric setting is changed alone and
the run repeated: no compilation may happen, and where the setting acts within a few steps
the result must differ (so the number reached the computation)."""

import contextlib

import numpy as np
import pytest
from jax import monitoring

import trijax as tj

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


@contextlib.contextmanager
def compilations():
    """The names of the functions XLA compiles inside the block."""
    names = []

    def listener(event, duration, **kwargs):
        if event == COMPILE_EVENT:
            names.append(kwargs.get("fun_name", "?"))

    monitoring.register_event_duration_secs_listener(listener)
    try:
        yield names
    finally:
        monitoring.unregister_event_duration_listener(listener)


# A problem with every numeric setting of the objective and the constraints: speed along a
# direction, on a circle of given radius at a given Omega, above a minimum speed.
BASE = dict(
    radius=0.4 / 3, mean=(1.0, 1.0, 1.0), eps_max=0.1, gap=0.0, margin=0.01,
    direction=0.3, target_omega=2e-3, target_radius=0.25, min_speed=3e-3, tol=1e-6,
    learning_rate=0.05, gtol=1e-6, ftol=1e-12, patience=25, al_every=2, mu0=10.0, mu_growth=3.0, mu_max=1e9,
    init_scale=1.0, seed=0, steps=5,
)
CHANGES = dict(
    radius=0.12, mean=(1.0, 1.1, 0.95), eps_max=0.12, gap=0.01, margin=0.02,
    direction=-0.7, target_omega=3e-3, target_radius=0.4, min_speed=4e-3, tol=1e3,
    learning_rate=0.02, gtol=1e-3, ftol=1.0, patience=3, al_every=3, mu0=30.0, mu_growth=5.0, mu_max=11.0,
    init_scale=0.5, seed=1, steps=6,
)
# Settings that act only through convergence flags of feasible starts, or only on the
# construction check of the space: no visible effect in five steps from random starts.
NO_EFFECT_HERE = {"gap", "margin", "gtol", "patience"}
STARTS = 16  # as in test_optimize.py: the final full-model evaluation is shared


def run(optimizer="adam", problem=None, **numbers):
    n = BASE | numbers
    robot = tj.Robot(n["radius"], "rpy")
    space = tj.GaitSpace(robot, mean=n["mean"], harmonics=1, eps_max=n["eps_max"], gap=n["gap"], margin=n["margin"])
    if problem is None:
        problem = tj.Problem("speed-along", direction=n["direction"], target_omega=n["target_omega"],
                             target_radius=n["target_radius"], min_speed=n["min_speed"], tol=n["tol"])
    config = tj.OptimizeConfig(
        starts=STARTS, steps=n["steps"], optimizer=optimizer, seed=n["seed"], init_scale=n["init_scale"],
        **{k: n[k] for k in ("learning_rate", "gtol", "ftol", "patience", "al_every", "mu0", "mu_growth", "mu_max")})
    trace = []

    def record(phase, step, state):
        trace.append(np.concatenate([np.asarray(state.mu), np.asarray(state.stall, float),
                                     np.asarray(state.done, float)]))

    res = tj.optimize(space, problem, config, callback=record)
    return np.concatenate([res.values, res.violations, res.history["feasible"], np.ravel(trace)])


def test_the_counter_sees_compilations():
    import jax

    with compilations() as names:
        jax.jit(lambda x: x * 3.0 + 1.0)(np.arange(7.0))
    assert len(names) == 1


@pytest.fixture(scope="module")
def base():
    first = run()  # compiles, unless an earlier test compiled the same structure
    with compilations() as names:
        again = run()
    assert names == [], f"rerunning the same optimisation compiled {names}"
    np.testing.assert_array_equal(again, first)
    return first


@pytest.mark.parametrize("setting", sorted(CHANGES))
def test_changing_a_number_does_not_recompile(base, setting):
    with compilations() as names:
        changed = run(**{setting: CHANGES[setting]})
    assert names == [], f"changing {setting} compiled {names}"
    if setting not in NO_EFFECT_HERE:
        assert changed.shape != base.shape or not np.array_equal(changed, base), f"{setting} had no effect"


LBFGS_CHANGES = ("radius", "mean", "eps_max", "tol", "gtol", "ftol", "patience", "seed", "steps")


def test_lbfgs_numbers_do_not_recompile():
    # The problem of test_optimize.py's L-BFGS test, so that the compilation is shared.
    problem = lambda **n: tj.Problem("efficiency", tol=(BASE | n)["tol"])  # noqa: E731
    run("lbfgs", problem())
    for setting in LBFGS_CHANGES:
        with compilations() as names:
            run("lbfgs", problem(**{setting: CHANGES[setting]}), **{setting: CHANGES[setting]})
        assert names == [], f"changing {setting} with L-BFGS compiled {names}"
