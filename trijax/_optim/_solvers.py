"""Descent rules of the optimiser (optax), with its numeric settings as array leaves.

A `Solver` carries the settings that every rule shares (stationarity `gtol`, `ftol`,
`patience`; the augmented-Lagrangian schedule `al_every`, `mu0`, `mu_growth`, `mu_max`) as
array leaves, so changing them does not recompile; its class is the rule:

- `Adam` (`"adam"`): `optax.adam` through `optax.inject_hyperparams`, so the learning rate
  is a leaf of the optimiser state. It follows `optax.exponential_decay` in the phase's
  progress `k / steps`, `lr_k = learning_rate * 1e-3^(k / steps)`: large steps to explore,
  small ones to converge. All starts form one pytree; they are independent, so the
  gradient of the summed loss is each start's own gradient.
- `LBFGS` (`"lbfgs"`): `optax.lbfgs` with its zoom line search, vmapped over the starts
  (the line search needs each start's own loss); its memory is reset whenever the
  multipliers change, since the loss has changed.

**Adding a rule** is a subclass with a `name` (registered in `OPTIMIZERS`, accepted by
`OptimizeConfig(optimizer=name)`), any array fields named like `OptimizeConfig` fields
(filled from the configuration), `init(params)` and `descend(...)`.
"""

from __future__ import annotations

import abc
import dataclasses
import types
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import _checks as checks
from .._precision import to_device
from .._registry import register

_REGISTRY: dict[str, type] = {}
OPTIMIZERS = types.MappingProxyType(_REGISTRY)  # name -> class, live

# Adam's learning rate falls by this factor over a phase.
DECAY = 1e-3


def start_norm(tree):
    """Euclidean norm per start (leading axis) over all leaves of `tree`."""
    return jnp.sqrt(sum(jnp.sum(x.reshape(x.shape[0], -1) ** 2, -1) for x in jax.tree_util.tree_leaves(tree)))


def freeze(done, new, old):
    """`old` for the starts that are `done`; leaves without a start axis (such as Adam's
    step count) are shared by all starts and take the `new` value."""

    def pick(a, b):
        if jnp.ndim(a) == 0 or jnp.shape(a)[0] != done.shape[0]:
            return a
        mask = done.reshape(done.shape + (1,) * (jnp.ndim(a) - 1))
        return jnp.where(mask, b, a)

    return jax.tree_util.tree_map(pick, new, old)


class Solver(eqx.Module):
    """A descent rule and the optimiser's numeric settings (module docstring)."""

    name: ClassVar[str]
    gtol: jax.Array
    ftol: jax.Array
    patience: jax.Array
    al_every: jax.Array
    mu0: jax.Array
    mu_growth: jax.Array
    mu_max: jax.Array

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        register(_REGISTRY, cls, "an optimizer")

    # The ranges every setting must lie in: (name, test, what), checked at construction so
    # that a bad number is refused with its name, not met later as a diverged run.
    _RULES: ClassVar[tuple] = (
        ("gtol", lambda v: v > 0, "positive and finite"),
        ("ftol", lambda v: v > 0, "positive and finite"),
        ("patience", lambda v: v >= 1 and v == int(v), "a positive integer"),
        ("al_every", lambda v: v >= 1 and v == int(v), "a positive integer"),
        ("mu0", lambda v: v > 0, "positive and finite"),
        ("mu_growth", lambda v: v >= 1, "at least 1 and finite"),
        ("mu_max", lambda v: v > 0, "positive and finite"),
        ("learning_rate", lambda v: 0 < v <= 1e3, "in (0, 1000] (the parameters are O(1); a larger step "
                                                  "only saturates them)"),
    )

    def __check_init__(self):
        for name, ok, what in self._RULES:
            value = getattr(self, name, None)
            if value is not None:
                checks.leaf(f"{self.name}: {name}", value, ok, what)
        mu0, mu_max = getattr(self, "mu0", None), getattr(self, "mu_max", None)
        if not any(isinstance(x, jax.core.Tracer) for x in (mu0, mu_max)) and float(mu_max) < float(mu0):
            raise ValueError(f"{self.name}: mu_max ({float(mu_max):g}) must be at least mu0 ({float(mu0):g})")

    @classmethod
    def from_config(cls, config) -> "Solver":
        """The solver with every field taken from the `OptimizeConfig` field of that name."""
        ints = ("patience", "al_every")
        # Placed from the host: eagerly, `jnp.asarray` with a dtype compiles a conversion.
        values = {f.name: to_device(np.asarray(getattr(config, f.name), np.int32 if f.name in ints else np.float64))
                  for f in dataclasses.fields(cls)}
        return cls(**values)

    @abc.abstractmethod
    def init(self, params):
        """The optimiser state for a batch of starts."""

    @abc.abstractmethod
    def descend(self, task, state, loss, grad, progress):
        """One update of every start: `(params, opt_state, gradient norm per start)`.

        `loss` `(B,)` and `grad` (a tree like `state.params`) are the augmented Lagrangian
        of `task` and its gradient at `state.params`, with the multipliers in `state`;
        `progress` is `step / steps` of the phase."""

    def reset(self, opt_state, params, where):
        """The state after the multipliers changed for the starts `where` (default: kept)."""
        return opt_state


class Adam(Solver):
    """Adam with an exponentially decaying learning rate (module docstring)."""

    name: ClassVar[str] = "adam"
    learning_rate: jax.Array

    def _transform(self):
        return optax.inject_hyperparams(optax.adam)(learning_rate=self.learning_rate)

    def init(self, params):
        return self._transform().init(params)

    def descend(self, task, state, loss, grad, progress):
        lr = optax.exponential_decay(self.learning_rate, transition_steps=1, decay_rate=DECAY)(progress)
        opt_state = state.opt_state._replace(hyperparams={**state.opt_state.hyperparams, "learning_rate": lr})
        updates, opt_state = self._transform().update(grad, opt_state, state.params)
        return optax.apply_updates(state.params, updates), opt_state, start_norm(grad)


class LBFGS(Solver):
    """L-BFGS with zoom line search, per start (module docstring)."""

    name: ClassVar[str] = "lbfgs"

    def init(self, params):
        # optax leaves a few diagnostics weakly typed; after one update they are strongly
        # typed, which would compile the step a second time.
        state = jax.vmap(optax.lbfgs().init)(params)
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=x.dtype), state)

    def descend(self, task, state, loss, grad, progress):
        transform = optax.lbfgs()

        def one(p, s, value, g, lam_e, lam_i, mu):
            def single(q):  # the line search's loss of one start
                batched = jax.tree_util.tree_map(lambda x: x[None], q)
                return task.lagrangian(task.measures(batched), lam_e[None], lam_i[None], mu[None])[0]

            updates, s = transform.update(g, s, p, value=value, grad=g, value_fn=single)
            return optax.apply_updates(p, updates), s

        # (`optax.tree.norm` per start would need optax > 0.2.4, the declared minimum.)
        params, opt_state = jax.vmap(one)(state.params, state.opt_state, loss, grad, state.lam_eq, state.lam_in,
                                          state.mu)
        return params, opt_state, start_norm(grad)

    def reset(self, opt_state, params, where):
        return freeze(~where, self.init(params), opt_state)
