"""Splitting a gait batch over all visible devices (`jax.sharding`).

The per-period map is embarrassingly parallel over gaits. When more than one device is
visible (several GPUs; several hosts after `jax.distributed.initialize()`; or CPU devices
made with `XLA_FLAGS=--xla_force_host_platform_device_count=K`, set before JAX starts), the
batched entry points (`net_motion`, `net_motion_and_error`, `period_summary`, and through
them `sweep`) run on a 1-D `Mesh` of all of `jax.devices()` with the axis `"gaits"`: the
flattened batch is split into `D` equal slices (`NamedSharding(mesh, P("gaits"))`), and
`shard_map` runs the same chunked program on every device's slice, with no communication
between devices. The batch is padded to a multiple of `D` with copies of its last gait
(valid, so the run-time checks pass) and the padding is dropped from the result.

With a single device none of this is traced: the program is exactly the unsharded one.
"""

from __future__ import annotations

import functools

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._precision import on_host, xp_of
from ._gait import Gait

AXIS = "gaits"


@functools.lru_cache(maxsize=None)
def _mesh(devices: tuple) -> Mesh:
    return Mesh(np.asarray(devices, dtype=object), (AXIS,))


def batch_mesh() -> Mesh:
    """The 1-D mesh over all visible devices (`jax.devices()`, every host's), axis `"gaits"`."""
    return _mesh(tuple(jax.devices()))


def batch_sharding() -> NamedSharding:
    """`NamedSharding` that splits the leading (batch) axis over `batch_mesh()`."""
    return NamedSharding(batch_mesh(), PartitionSpec(AXIS))


def batch_size(tree) -> int:
    """The length of the leading axis shared by the leaves of `tree`."""
    return jax.tree_util.tree_leaves(tree)[0].shape[0]


def flatten_batch(tree, batch_ndim: int):
    """The leaves of `tree` with their leading `batch_ndim` axes merged into one."""
    return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[batch_ndim:]), tree)


def equal_chunks(size: int, most: int) -> tuple[int, int]:
    """`(chunks, per)`: the fewest chunks of at most `most` rows, all of the same size `per`,
    that cover `size` rows (padding fewer rows than there are chunks)."""
    chunks = -(-size // most)
    return chunks, -(-size // chunks)


def in_chunks(fn, flat, most: int, remat: bool = False, rows=None):
    """`jax.vmap(fn)` over the leading axis of `flat`, at most `most` rows at a time.

    The rows are split into equal chunks (`equal_chunks`; the batch padded with its last
    row, the padding dropped from the result), vmapped and looped over (`lax.map`), so that
    one chunk's intermediates stay in cache and one loop body is compiled. `remat`: each
    chunk is rematerialised under reverse-mode differentiation (`jax.checkpoint`), so that
    the gradient's memory is one chunk's too. One chunk is vmapped alone. `rows`, if given,
    replaces `jax.vmap(fn)`: a function of a whole chunk (leading axis) that returns one
    result per row, for work that is shared between the rows of a chunk."""
    size = batch_size(flat)
    chunks, per = equal_chunks(size, most)
    if chunks == 1:
        return (jax.vmap(fn) if rows is None else rows)(flat)
    if rows is None:
        out = jax.lax.map(jax.checkpoint(fn) if remat else fn, pad_rows(flat, per), batch_size=per)
    else:
        stacked = jax.tree_util.tree_map(lambda x: x.reshape((chunks, per) + x.shape[1:]), pad_rows(flat, per))
        out = jax.lax.map(jax.checkpoint(rows) if remat else rows, stacked)
        out = jax.tree_util.tree_map(lambda x: x.reshape((chunks * per,) + x.shape[2:]), out)
    return jax.tree_util.tree_map(lambda x: x[:size], out)


def over_batch(fn, tree, batch: tuple, most: int, *, remat: bool = False, split: bool = False, rows=None):
    """`fn` (of one entry) over the leading `batch` axes of `tree`: flattened to one axis,
    split over the devices where `split` (`over_devices`), `most` rows at a time
    (`in_chunks`, `remat` and `rows` as there), and every output reshaped to `batch`
    again. An empty `batch` is `fn(tree)`."""
    if not batch:
        return fn(tree)
    run = functools.partial(in_chunks, fn, most=most, remat=remat, rows=rows)
    out = (over_devices(run) if split else run)(flatten_batch(tree, len(batch)))
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), out)


def pad_rows(tree, multiple: int):
    """Pad the leading axis of every leaf to a multiple of `multiple` with its last row
    (on the host where the leaf is concrete, so that nothing is compiled for it)."""
    size = batch_size(tree)
    extra = -size % multiple
    if not extra:
        return tree

    def pad(a):
        xp = xp_of(a)
        return xp.concatenate([a, xp.repeat(a[-1:], extra, axis=0)], axis=0)

    return jax.tree_util.tree_map(lambda x: pad(x) if isinstance(x, np.ndarray) else on_host(pad, x), tree)


def shard_gaits(gait):
    """Place a batched `Gait` on all devices: `(placed, count)`.

    The batch axes are flattened to one and padded to a multiple of the device count with
    copies of the last gait; `placed` lives on `batch_sharding()` (one slice per device) and
    `count` is the number of real gaits, so that `net_motion(placed, robot)[:count]` are the
    results of the original gaits in order. Passing an already placed batch to the entry
    points avoids the transfer and the padding inside them. With one device this is only
    the flattening.
    """
    if not isinstance(gait, Gait):
        raise ValueError(f"shard_gaits needs a trijax.Gait, got {type(gait).__name__}")
    batch = gait.batch_shape
    if not batch:
        raise ValueError("shard_gaits needs a batched Gait (leading batch axes)")
    flat = flatten_batch(gait, len(batch))
    count = batch_size(flat)
    devices = len(jax.devices())
    if devices == 1:
        return flat, count
    return jax.device_put(pad_rows(flat, devices), batch_sharding()), count


def over_devices(fn):
    """`fn` maps a pytree whose leaves share one leading batch axis to a pytree with that same
    leading axis, independently per batch entry. Returns the same function run with its
    batch split over all devices (`shard_map` over `batch_mesh()`); with one device, `fn`
    itself. For use under `jit`: the device count is read when tracing."""

    @functools.wraps(fn)
    def split(batch):
        devices = len(jax.devices())
        if devices == 1:
            return fn(batch)
        size = batch_size(batch)
        spec = PartitionSpec(AXIS)
        # check_vma=False: the run-time checks (equinox's error_if) branch on per-device
        # values, which the replication type checker of shard_map cannot follow.
        sharded = jax.shard_map(fn, mesh=batch_mesh(), in_specs=spec, out_specs=spec, check_vma=False)
        out = sharded(pad_rows(batch, devices))
        if batch_size(out) == size:
            return out
        return jax.tree_util.tree_map(lambda x: x[:size], out)

    return split


def local_part(tree):
    """The part of a pytree of arrays that this process holds (for eager checks on the host).

    Under `jax.distributed` a global array is not fully addressable from one process; each
    process then checks the rows it holds (its addressable shards, in order of their
    offset). A fully addressable tree is returned unchanged."""

    def local(x):
        if not isinstance(x, jax.Array) or x.is_fully_addressable:
            return x
        shards = sorted(x.addressable_shards, key=lambda s: s.index[0].start or 0)
        seen, rows = set(), []
        for s in shards:  # replicated copies of a slice are checked once
            key = s.index[0].start
            if key not in seen:
                seen.add(key)
                rows.append(np.asarray(s.data))
        return np.concatenate(rows, axis=0)

    return jax.tree_util.tree_map(local, tree)
