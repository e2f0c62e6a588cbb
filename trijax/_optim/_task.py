"""The task of one optimisation: a problem, over a space of valid gaits, by an evaluator.

`Task(space, problem, evaluator)` is the one object the optimiser's compiled code takes.
Its static structure is which objective and constraints (`problem`), which evaluator, the
space's harmonics and free-mean flag and the robot's hydrodynamic model; every number (the
robot's radius, the mean sides, `eps_max`, the tolerance, targets, directions) is an array
leaf, so tasks that differ only in numbers share compiled code.

For raw parameters `x` (a batch of starts) with measures `m(x)` and normalised
objective `f`, equality residuals `c` and inequality residuals `g`, the task gives

- the augmented Lagrangian per start,
  `L(x) = -f + sum_eq (lam c + mu c^2 / 2) + sum_ineq (max(0, lam + mu g)^2 - lam^2) / (2 mu)`;
- the Gauss-Newton projection onto the constraints,
  `x <- x - J^T (J J^T + 1e-12 I)^-1 r(x)`, `r` the equality residuals and the violated
  inequalities, `J = dr/dx`: the least move that removes the residual to first order;
  repeated, it converges quadratically onto the constraint manifold (the optimiser forms
  `J` by reverse passes through `measures`, `trijax._optim._optimize`);
- the objective and the largest violation (`score`).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core._robot import Robot
from ._evaluators import Evaluator, Measures
from ._objectives import Problem, Scales
from ._space import GaitSpace


class Task(eqx.Module):
    """What the optimiser minimises and projects onto (module docstring)."""

    space: GaitSpace
    problem: Problem
    evaluator: Evaluator

    @property
    def robot(self) -> Robot:
        return self.space.robot

    @property
    def scales(self) -> Scales:
        return Scales.of(self.space.eps_max, self.robot.radius, jnp.mean(self.space.mean))

    def with_evaluator(self, evaluator: Evaluator) -> "Task":
        return Task(self.space, self.problem, evaluator)

    def measures(self, params) -> Measures:
        return self.evaluator(self.space.gait(params), self.robot)

    def score(self, m: Measures):
        """`(objective, largest violation)`, normalised."""
        return self.problem.value(m, self.scales), self.problem.violation(m, self.scales)

    def lagrangian(self, m: Measures, lam_eq, lam_in, mu):
        """The augmented Lagrangian per start (module docstring), shape `mu.shape`."""
        s = self.scales
        ce, ci = self.problem.equality(m, s), self.problem.inequality(m, s)
        mu_ = mu[..., None]
        loss = -self.problem.value(m, s) + jnp.sum(lam_eq * ce + 0.5 * mu_ * ce**2, axis=-1)
        return loss + jnp.sum((jnp.maximum(0.0, lam_in + mu_ * ci) ** 2 - lam_in**2) / (2 * mu_), axis=-1)

    def residual(self, m: Measures):
        """Equality residuals and violated inequalities, `(B, n_eq + n_ineq)`."""
        s = self.scales
        return jnp.concatenate([self.problem.equality(m, s), jnp.maximum(self.problem.inequality(m, s), 0.0)], -1)

    def gauss_newton(self, params, residual, rows):
        """The Gauss-Newton step (module docstring) for every start, from the residual
        `(B, n)` and its Jacobian rows: a tree like `params` with a leading axis `n`, row
        `k` the gradient of residual `k` (the starts are independent, so one reverse pass
        per component gives every start's row)."""
        n, b = residual.shape[-1], residual.shape[0]
        flat = jnp.concatenate([x.reshape(n, b, -1) for x in jax.tree_util.tree_leaves(rows)], axis=-1)
        flat = jnp.swapaxes(flat, 0, 1)  # (B, n, dim)
        gram = flat @ jnp.swapaxes(flat, 1, 2) + 1e-12 * jnp.eye(n)
        y = jnp.linalg.solve(gram, residual[..., None])[..., 0]  # (B, n)
        return jax.tree_util.tree_map(lambda x, row: x - jnp.einsum("kb,kb...->b...", y.T, row), params, rows)
