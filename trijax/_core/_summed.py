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
import numpy as np

from .. import _checks as checks
from .._compile import SERIAL_CPU, cpu_jit, on_default_device
from .._precision import to_device
from ._gait import Gait
from ._guard import kernel_mode, mode_for, raise_invalid
from ._period import CHUNK, _prepare, _summary
from ._sharding import flatten_batch, over_batch
from ._streams import parts_for, split_rows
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
    batch = gait.batch_shape
    size = int(np.prod(batch)) if batch else 0
    split = 1 if is_traced(gait, robot) or size <= CHUNK else parts_for(size)
    if split > 1 and all(on_default_device(x) for x in jax.tree_util.tree_leaves(gait)):
        # A concrete batch split over host threads (`_streams`): per-gait values and
        # gradients of each part, summed and joined on the host.
        flat = flatten_batch(jax.tree_util.tree_map(np.asarray, gait), len(batch))
        finish = split_rows(_per_gait_serial, flat, robot, fn, nodes, kernel_mode(mode), parts=split, wait=False)
        if certify:
            validate_gait(gait, robot)
        values, grad, diag = finish()
        value = to_device(np.sum(values))
        grad = jax.tree_util.tree_map(lambda x: to_device(x.reshape(batch + x.shape[1:])), grad)
        diag = jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), diag)
    else:
        # Dispatched first, the gaits certified on the host while it runs (as
        # `period_summary` does): the kernel's own guard makes it safe on any gait.
        value, grad, diag = _summed(fn, gait, robot, nodes, kernel_mode(mode))
        if certify:
            validate_gait(gait, robot)
    if mode == "flag":
        raise_invalid(gait, robot, diag, nodes)
    return value, grad


def _per_gait_impl(gait: Gait, robot, fn, nodes: int, mode: str):
    """`(values, gradients, diagnosis)` per gait of a flat batch (leading axis), over the
    per-period map's own chunks of at most `CHUNK` gaits (`_sharding.over_batch`: equal
    chunks, the batch padded with copies of its last gait, the padding dropped). Each
    row's gradient depends on that row alone, so the padding's rows, dropped, change
    nothing."""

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

    return over_batch(None, gait, gait.batch_shape, CHUNK, rows=rows)


# For the parts of a large concrete batch, one per host thread (`_streams`).
_per_gait_serial = cpu_jit(_per_gait_impl, SERIAL_CPU, static_argnames=("fn", "nodes", "mode"))


@functools.partial(jax.jit, static_argnames=("fn", "nodes", "mode"))
def _summed(fn, gait: Gait, robot, nodes: int, mode: str):
    """`(L, dL/dgait, diagnosis)` (`_per_gait_impl`, for any batch axes or none)."""
    batch = gait.batch_shape
    one = not batch  # a single gait: a batch of one
    tree = jax.tree_util.tree_map(lambda x: x[None], gait) if one else gait
    values, grad, diag = _per_gait_impl(tree, robot, fn, nodes, mode)
    if one:
        grad, diag = jax.tree_util.tree_map(lambda x: x[0], (grad, diag))
    return jnp.sum(values), grad, diag
