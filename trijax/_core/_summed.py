"""The gradient of a sum over gaits of the per-period map, chunk by chunk.

For a scalar that adds one number per gait, `L = sum_b f(summary_b)`, the gradient with
respect to gait `b` depends on gait `b` alone, so each chunk of gaits can take its forward
pass and its backward pass back to back, while its intermediates are in cache:

    dL/dgait_b = d f(summary_b) / dgait_b,   chunk by chunk (`lax.map` of `value_and_grad`).

`jax.grad` of the same sum cannot know that it is a sum: it runs the forward pass over the
whole batch first (the sum's value, whose cotangent it needs), then each chunk's forward
pass again (the per-period map rematerialises its chunks, `_period._over_batch`) and its
backward pass. Here no pass runs twice (README, "Many gaits"; its cost against `jax.grad`'s
in `benchmarks/bench_gradient.py`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from .. import _checks as checks
from ._gait import Gait
from ._guard import kernel_mode, mode_for, raise_invalid
from ._period import CHUNK, _prepare, _summary
from ._sharding import over_batch
from ._validate import is_traced, validate as validate_gait


def value_and_grad_of_sum(fn, gait: Gait, robot, *, nodes: int | None = None, check: bool = True,
                          validate: bool = True):
    """`(L, dL/dgait)` for `L = sum_b fn(period_summary(gait, robot))_b` (module docstring):
    the value (a 0-d array) and its gradient with respect to every coefficient of `gait`, a
    `Gait` of the same shapes (`mean`, `cos`, `sin`).

    - `fn`: a function of a batched `PeriodSummary` (leading axis: a chunk's gaits)
      returning one number per gait, such as `lambda s: s.speed_per_power` or
      `lambda s: -s.mean.speed`; the same `fn` (a function defined once, not a new lambda
      at each call) reuses the compiled program.
    - `gait`: one gait or a batch (any batch axes).
    - `nodes`: quadrature nodes (default `default_nodes(H)`), without refinement, as
      `jax.grad` of `net_motion` has it; `check` and `validate` as for `period_summary`
      (an invalid gait raises, naming its batch index; `check=False` makes the value NaN).

    Equal to `jax.grad` of the same sum of `period_summary(gait, robot, refine=False)` up to
    rounding, without the second forward pass over the batch that `jax.grad` runs there.
    Jit-able; under `jit` the run-time check raises `jax.errors.JaxRuntimeError` as for the
    map.
    """
    if not callable(fn):
        raise ValueError(f"fn must be a function of a PeriodSummary returning one number per gait, got {fn!r}")
    nodes = _prepare(gait, robot, nodes)
    mode = mode_for(check, gait, robot)
    certify = checks.flag("validate", validate) and not is_traced(gait, robot)
    # Dispatched first, the gaits certified on the host while it runs (as `period_summary`
    # does): the kernel's own guard makes it safe on any gait.
    value, grad, diag = _summed(fn, gait, robot, nodes, kernel_mode(mode))
    if certify:
        validate_gait(gait, robot)
    if mode == "flag":
        raise_invalid(gait, robot, diag, nodes)
    return value, grad


@functools.partial(jax.jit, static_argnames=("fn", "nodes", "mode"))
def _summed(fn, gait: Gait, robot, nodes: int, mode: str):
    """`(L, dL/dgait, diagnosis)`, over the per-period map's own chunks of at most `CHUNK`
    gaits (`_sharding.over_batch`: equal chunks, the batch padded with copies of its last
    gait, the padding dropped). Each row's gradient depends on that row alone, so the
    padding's rows, dropped, change nothing."""

    def rows(g):  # one chunk (leading axis): per gait, its value, gradient and diagnosis
        def total(g):
            summary, diag = _summary(g, robot, nodes, mode)
            values = fn(summary)
            if jnp.shape(values) != g.mean.shape[:1]:
                raise ValueError(f"fn must return one number per gait: shape {g.mean.shape[:1]} for a chunk of "
                                 f"{g.mean.shape[0]} gaits, got shape {jnp.shape(values)}")
            return jnp.sum(values), (values, diag)

        (_, (values, diag)), grad = jax.value_and_grad(total, has_aux=True)(g)
        return values, grad, diag

    batch = gait.batch_shape
    one = not batch  # a single gait: a batch of one
    tree = jax.tree_util.tree_map(lambda x: x[None], gait) if one else gait
    values, grad, diag = over_batch(None, tree, batch or (1,), CHUNK, rows=rows)
    if one:
        grad, diag = jax.tree_util.tree_map(lambda x: x[0], (grad, diag))
    return jnp.sum(values), grad, diag
