"""Run-time guards: every output of an invalid gait raises, or is NaN, also under `jit`.

`trijax.validate` certifies a gait over its whole period on the host; traced values cannot
be validated that way. Every public kernel therefore also checks, inside the program, the
sides at its quadrature nodes: finite coefficients, no side below the contact distance
`2R`, every triangle inequality `s_j + s_k - s_i > 0`, and (where the kernel has one) a
finite result. The check is a `Diagnosis` per gait (what failed, which side, at which
node, by how much), and a public entry point runs in one of three modes (`mode_for`):

- `"nan"`: NaN in every output of an invalid gait's row; the other rows untouched;
- `"flag"`: the same, and the caller raises on the host from the returned `Diagnosis` (no
  callback in the program, so the compiled kernel can be kept in JAX's persistent cache);
- `"raise"`: the same, plus one checked scalar added to every output: a host callback
  that raises when a gait is invalid, with a message naming its row, side and time. An
  unused output cannot drop the check, since every output depends on that scalar, and
  neither can a derivative that needs no output's value (the scalar also scales each
  output's derivative, by exactly 1 when the check passes: `_with_token`). With several
  devices every device runs the callback (`checked_zero`). Under `jit`/`vmap`/`grad` the
  caller catches it as `jax.errors.JaxRuntimeError`.

The kernels are compiled for two modes only (`kernel_mode`): `"nan"` and `"flag"` differ on
the host alone, so they run one program, which always returns the `Diagnosis`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from equinox.internal import unvmap_any
from jax.sharding import PartitionSpec

from .. import _checks as checks
from . import _fourier
from ._gait import Gait
from ._sharding import batch_mesh
from ._shapes import NAMES as SIDES, row_label, triangle_inequality
from ._validate import is_traced, validate as validate_gait


OK, NON_FINITE, OVERLAP, TRIANGLE, RESULT = 0, 1, 2, 3, 4


class InvalidGaitError(ValueError):
    """An invalid gait found by a run-time guard (a `ValueError`; under `jit` it reaches
    the caller inside a `jax.errors.JaxRuntimeError`)."""


class Diagnosis(eqx.Module):
    """Per gait: `code` (0 valid, 1 non-finite coefficient, 2 overlap, 3 not a triangle,
    4 non-finite result), the `side` (0 k, 1 l, 2 m) and `node` of the worst violation,
    and its `value` (the side's length, or `s_j + s_k - s_i`)."""

    code: jax.Array
    side: jax.Array
    node: jax.Array
    value: jax.Array

    @property
    def bad(self):
        return self.code != OK


def diagnose(gait: Gait, sides, robot, result=None) -> Diagnosis:
    """The `Diagnosis` of (batched) gaits for `robot` from their `sides` at `N` nodes (a
    3-tuple of `(..., N)` arrays); `result`: arrays of the kernel's result that must be
    finite (the last axes of each are reduced). A collinear robot (`k = l + m`, certified by
    `trijax.validate`) has no triangle check."""
    mean, cos, sin, radius, collinear = gait.mean, gait.cos, gait.sin, robot.radius, robot.collinear
    batch = sides[0].shape[:-1]
    finite = (jnp.all(jnp.isfinite(mean), axis=-1) & jnp.all(jnp.isfinite(cos), axis=(-2, -1))
              & jnp.all(jnp.isfinite(sin), axis=(-2, -1)))
    ok_result = jnp.ones(batch, bool)
    for r in result or ():
        ok_result = ok_result & jnp.all(jnp.isfinite(r).reshape(batch + (-1,)), axis=-1)
    # Plain minima decide validity; where the worst violation lies (an argmin over the
    # nodes, several times their cost in the per-period map) is computed only when some
    # gait of the batch is invalid. The sides' three checks are one reduction over the
    # nodes, which XLA fuses with the sides (separate `jnp.min`s each read the sides from
    # memory in a library kernel, and the map ran slower: README). A non-finite side
    # makes the minima NaN or meaningless, and `finite` then decides the code.
    total = sides[0] + sides[1] + sides[2]
    per_node = jax.lax.stop_gradient((
        jnp.minimum(jnp.minimum(sides[0], sides[1]), sides[2]),
        jnp.minimum(jnp.minimum(total - 2.0 * sides[0], total - 2.0 * sides[1]), total - 2.0 * sides[2]),
        jnp.where(jnp.isfinite(sides[0]) & jnp.isfinite(sides[1]) & jnp.isfinite(sides[2]), 1.0, 0.0)))
    low_side, tri_min, all_finite = jax.lax.reduce(
        per_node, (jnp.inf, jnp.inf, 1.0), lambda a, b: tuple(jnp.minimum(x, y) for x, y in zip(a, b)),
        (len(batch),))
    finite = finite & (all_finite == 1.0)
    gap_min = low_side - 2.0 * radius
    overlap, triangle = gap_min < 0.0, tri_min <= 0.0
    if collinear:
        triangle = jnp.zeros_like(overlap)
    code = jnp.where(~finite, NON_FINITE,
                     jnp.where(overlap, OVERLAP, jnp.where(triangle, TRIANGLE, jnp.where(ok_result, OK, RESULT))))

    def worst(x):  # (..., N, 3) -> value, node, side of the minimum
        flat = x.reshape(batch + (-1,))
        at = jnp.argmin(flat, axis=-1)
        return jnp.take_along_axis(flat, at[..., None], axis=-1)[..., 0], at // 3, at % 3

    def located():
        stacked = jnp.stack(sides, axis=-1)  # (..., N, 3)
        safe = jnp.where(jnp.isfinite(stacked), stacked, 0.0)
        tri = jnp.sum(safe, axis=-1, keepdims=True) - 2.0 * safe
        gap, gap_node, gap_side = worst(safe - 2.0 * radius)
        tri_v, tri_node, tri_side = worst(tri)
        side = jnp.where(overlap, gap_side, tri_side)
        node = jnp.where(overlap, gap_node, tri_node)
        value = jnp.where(overlap, gap + 2.0 * radius, tri_v)
        return side.astype(jnp.int32), node.astype(jnp.int32), value.astype(jnp.float64)

    def nowhere():
        zero = jnp.zeros(batch, jnp.int32)
        return zero, zero, jnp.zeros(batch, jnp.float64)

    side, node, value = jax.lax.cond(unvmap_any(jnp.any(code != OK)), located, nowhere)
    return Diagnosis(code.astype(jnp.int32), side, node, value)


def message(code, side, node, value, index, shape, radius, nodes: int) -> str:
    """The one-line description of the invalid gait at flat `index` of a batch `shape`."""
    where = row_label("gait", index, shape)
    tau = 2.0 * np.pi * int(node) / nodes
    at = f"at tau = {tau:.4f} (quadrature node {int(node)} of {nodes})"
    name = SIDES[int(side)]
    if code == NON_FINITE:
        text = "non-finite value in the gait's coefficients"
    elif code == OVERLAP:
        text = f"spheres overlap: side {name} reaches {float(value):.6g} < 2R = {2 * float(radius):.6g} {at}"
    elif code == TRIANGLE:
        text = f"not a valid triangle: {triangle_inequality(int(side))} reaches {float(value):.6g} <= 0 {at}"
    else:
        text = ("the hydrodynamic solve gives a non-finite result (the model's matrix is singular or "
                "indefinite for this shape?); call trijax.validate(gait, robot) for details")
    return f"{where}: {text}"


def first_invalid(diag: Diagnosis):
    """`(flat index, code, side, node, value)` of the first invalid gait (host arrays), or `None`."""
    code = np.asarray(diag.code)
    flat = code.reshape(-1)
    if not (flat != OK).any():
        return None
    i = int(np.argmax(flat != OK))
    pick = lambda x: np.asarray(x).reshape(-1)[i]  # noqa: E731
    return i, int(flat[i]), int(pick(diag.side)), int(pick(diag.node)), float(pick(diag.value))


def _raise_if_invalid(nodes, what, code, side, node, value, radius):
    found = first_invalid(Diagnosis(code, side, node, value))
    if found is not None:
        i, c, s, n, v = found
        raise InvalidGaitError(f"trijax: invalid gait{' for ' + what if what else ''}: "
                               + message(c, s, n, v, i, np.shape(code), np.max(radius), nodes))
    return np.zeros((), np.float64) if np.ndim(code) == 0 else np.zeros(np.shape(code), np.float64)


def checked_zero(diag: Diagnosis, radius, nodes: int, what: str):
    """A zero scalar that raises on the host when a gait of `diag` is invalid."""
    diag = jax.lax.stop_gradient(diag)
    radius = jax.lax.stop_gradient(jnp.asarray(radius, jnp.float64))

    def checked(diag, radius):
        def check():
            struct = jax.ShapeDtypeStruct(diag.code.shape, jnp.float64)
            fn = lambda *a: _raise_if_invalid(nodes, what, *a)  # noqa: E731
            out = jax.pure_callback(fn, struct, diag.code, diag.side, diag.node, diag.value,
                                    jnp.broadcast_to(radius, diag.code.shape), vmap_method="broadcast_all")
            return jnp.sum(out)

        # The callback runs only when some gait is invalid (under `vmap`: in any lane).
        return jax.lax.cond(unvmap_any(jnp.any(diag.bad)), check, lambda: jnp.zeros((), jnp.float64))

    if len(jax.devices()) == 1:
        return checked(diag, radius)
    # With several devices, every device checks the whole (gathered) diagnosis and raises
    # at once. A callback on one device alone (JAX's default placement) stopped that device
    # while the others waited for it in the program's next collective, until XLA aborted
    # the process; and gathering the batch to that one device was the partitioner's
    # "involuntary full rematerialization".
    replicated = PartitionSpec()
    return jax.shard_map(checked, mesh=batch_mesh(), in_specs=replicated, out_specs=replicated,
                         check_vma=False)(diag, radius)


@jax.custom_jvp
def _with_token(x, token):
    """`x + token`, whose derivative is `(1 + token)` times that of `x` (1 exactly when the
    check passes): so a derivative depends on the check too, also where it does not need
    the value of `x` (the gradient of a linear function of the output would otherwise skip
    the check, and come out finite, and zero for an invalid row)."""
    return x + token


@_with_token.defjvp
def _with_token_jvp(primals, tangents):
    x, token = primals
    return x + token, tangents[0] * (1.0 + token)


def guard(out, diag: Diagnosis, mode: str, radius, nodes: int, what: str = ""):
    """`out` (a pytree whose leaves have the batch shape of `diag` in front) with every
    leaf of an invalid gait's row NaN; with `mode="raise"`, also the checked scalar added
    to every leaf (module docstring)."""
    bad = diag.bad

    def mask(x):
        if not jnp.issubdtype(jnp.result_type(x), jnp.inexact):
            return x
        b = bad.reshape(bad.shape + (1,) * (jnp.ndim(x) - bad.ndim))
        return jnp.where(b, jnp.nan, x)

    out = jax.tree_util.tree_map(mask, out)
    if mode == "flag":
        raise ValueError('a kernel runs in `kernel_mode(mode)`: "flag" is a host mode')
    if mode == "raise":
        token = checked_zero(diag, radius, nodes, what)
        out = jax.tree_util.tree_map(
            lambda x: _with_token(x, token.astype(x.dtype)) if jnp.issubdtype(jnp.result_type(x), jnp.inexact) else x,
            out)
    elif mode != "nan":
        raise ValueError(f"unknown guard mode {mode!r}")
    return out


def mode_for(check: bool, *trees) -> str:
    """The guard's mode for a public entry point: `"nan"` with `check=False`; else
    `"raise"` for traced inputs (the error must surface inside the caller's program) and
    `"flag"` for concrete ones (the host raises, naming the side and time)."""
    if not checks.flag("check", check):
        return "nan"
    return "raise" if is_traced(*trees) else "flag"


def kernel_mode(mode: str) -> str:
    """The mode a kernel is compiled for: `"raise"`, or `"nan"` for both `"nan"` and `"flag"`
    (which differ only in whether the host raises afterwards), so that a program with and
    without `check` is compiled once."""
    return "raise" if mode == "raise" else "nan"


def raise_invalid(gait: Gait, robot, diag, nodes: int, offset: int = 0, label=None):
    """On the host, after a `"flag"` kernel: nothing if every gait of `diag` is valid, else
    an `InvalidGaitError` (a `ValueError`) for the first invalid one, with the certified
    validation's message (side and time) where it finds the problem, else the node
    check's. `offset`/`label`: the row's index in a larger batch (a sweep's chunk)."""
    found = first_invalid(diag)
    if found is None:
        return
    index, code, side, node, value = found
    batch = gait.batch_shape
    where = label(offset + index) if label else row_label("gait", index, batch)
    row = jax.tree_util.tree_map(lambda x: np.asarray(x).reshape((-1,) + x.shape[len(batch):])[index], gait)
    try:
        validate_gait(Gait(row.mean, row.cos, row.sin), robot)
    except ValueError as e:
        raise InvalidGaitError(f"{where}: {str(e).split(': ', 1)[1]}") from None
    text = message(code, side, node, value, 0, (), robot.radius, nodes)
    raise InvalidGaitError(f"{where}: {text.split(': ', 1)[1]}")




def _default_nodes(harmonics: int) -> int:
    from ._period import default_nodes  # local: the per-period map imports this module

    return default_nodes(harmonics)


def diagnose_nodes(gait: Gait, robot, result=()) -> Diagnosis:
    """The `Diagnosis` of (batched) gaits at the per-period map's default nodes: sides
    finite, at least `2R`, a triangle; and the `result` arrays (batch axes first) finite."""
    from . import _fourier

    sides, _ = _fourier.at_nodes(gait.mean, gait.cos, gait.sin, _default_nodes(gait.harmonics))
    batch = gait.batch_shape
    return diagnose(gait, sides, robot, result=[jnp.reshape(x, batch + (-1,)) for x in result])


def guard_at_nodes(out, gait: Gait, robot, mode: str, what: str = "", result=()):
    """`guard` for a kernel without nodes of its own (the surrogates): the `Diagnosis` of
    the sides at the per-period map's default nodes and finite `result` arrays (batch axes
    first). Returns the guarded `out`, and with `mode="nan"` also the `Diagnosis`."""
    nodes = _default_nodes(gait.harmonics)
    batch = gait.batch_shape

    def at_nodes():
        return diagnose_nodes(gait, robot, result)

    def certainly_valid():
        ok = jnp.ones(batch, bool)
        for r in result:
            ok = ok & jnp.all(jnp.isfinite(jnp.reshape(r, batch + (-1,))), axis=-1)
        zero = jnp.zeros(batch, jnp.int32)
        return Diagnosis(jnp.where(ok, OK, RESULT).astype(jnp.int32), zero, zero, jnp.zeros(batch, jnp.float64))

    # The surrogates cost a few products per gait, the node check ~100x that. Every side
    # lies within `mean_i +- b_i`, `b_i = sum_n |(c_in, s_in)|`, so a gait whose bounds keep
    # the spheres apart and the triangle inequalities strict passes the node check for
    # certain; the nodes are evaluated only when some gait of the batch is not so certified
    # (the same `Diagnosis` either way).
    # Per side: reductions over the short side axis ran several times slower than the
    # surrogate itself on the CPU (`benchmarks/bench_surrogate.py`).
    mean, cos, sin = gait.mean, gait.cos, gait.sin
    bound = [_fourier.amplitude_bound(cos[..., i, :], sin[..., i, :], jnp) for i in range(3)]
    lower = [mean[..., i] - bound[i] for i in range(3)]
    total_mean, total_bound = mean[..., 0] + mean[..., 1] + mean[..., 2], bound[0] + bound[1] + bound[2]
    certain = jnp.ones(batch, bool)
    for i in range(3):
        certain = certain & (lower[i] >= 2.0 * robot.radius) & jnp.isfinite(lower[i])
        if not robot.collinear:
            certain = certain & (total_mean - 2.0 * mean[..., i] - total_bound > 0.0)
    diag = jax.lax.cond(unvmap_any(jnp.any(~certain)), at_nodes, certainly_valid)
    out = guard(out, diag, mode, robot.radius, nodes, what)
    return out if mode == "raise" else (out, diag)


def guarded(kernel, gait: Gait, robot, check: bool, **kwargs):
    """Run `kernel(gait, robot, mode=..., **kwargs)` (a kernel ending in `guard_at_nodes`)
    in the mode `mode_for(check, ...)` gives; after a `"flag"` kernel, raise on the host
    for an invalid gait."""
    mode = mode_for(check, gait, robot)
    out = kernel(gait, robot, mode=kernel_mode(mode), **kwargs)
    if mode != "raise":
        out, diag = out
    if mode == "flag":
        raise_invalid(gait, robot, diag, _default_nodes(gait.harmonics))
    return out
