"""Sweeps over very many gaits: chunked, bounded in memory, streamed to disk, resumable.

`sweep(fn, gaits, robot, path)` evaluates `fn(period_summary(chunk, robot))` chunk by chunk
and writes each chunk's results to `path/chunk_000123.npz`. The folder is a run folder
(`trijax._io._runfolder`): its manifest records what is being computed (function name, gait
count, chunk size, model, radius, nodes, a fingerprint of the gaits), a lock keeps a second
writer out, and every file is written atomically, so an interrupted sweep leaves only whole
chunks; rerunning the same call skips them. A folder that holds another sweep is refused
with a `ValueError` naming what differs, never overwritten.

Gaits come either as one batched `Gait` (any batch shape, flattened in C order) or as a
function `chunk_index -> Gait` returning the gaits of that chunk, so that `10^6` gaits need
never exist at once. The chunk results are concatenated again by `load_sweep(path)`.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import typing
import warnings
from collections.abc import Callable, Mapping
from operator import attrgetter

import jax
import numpy as np

from .. import _checks as checks
from .._compile import SERIAL_CPU, cpu_jit
from .._core._gait import Gait
from .._core._guard import raise_invalid
from .._core._period import PeriodSummary, _summary, check_nodes
from .._core._robot import Robot
from .._core._sharding import flatten_batch, pad_rows
from .._core._streams import parts_for, split_rows
from .._core._validate import validate as validate_gaits
from .._io import _runfolder
from .._io._progress import Progress

KIND = "sweep"
CHUNK_PREFIX = "chunk_"


def summary_fields(*fields: str) -> Callable[[PeriodSummary], dict]:
    """A sweep function returning the named fields of the `PeriodSummary`: attribute paths
    such as `"net"`, `"mean_power"`, `"speed_per_power"`, `"mean.radius"`,
    `"velocity_mean_axes"`. Its name (for the manifest) lists the fields. The same fields
    give the same function, so sweeps of it share their compiled chunk evaluation."""
    if not fields or not all(isinstance(f, str) and f for f in fields):
        raise ValueError(f"summary_fields needs field names, got {fields!r}")
    for f in fields:  # a typo fails here, not as an AttributeError inside the first chunk's trace
        if not _is_field(PeriodSummary, f.split(".")):
            raise ValueError(f"summary_fields: {f!r} is not a field of PeriodSummary (e.g. net, mean_power, "
                             "speed_per_power, mean.radius, velocity_mean_axes)")
    return _summary_fields(fields)


def _is_field(cls, path) -> bool:
    """Whether the attribute path names a field or property of `cls` (nested modules
    followed: `mean.radius`)."""
    name, rest = path[0], path[1:]
    if name in getattr(cls, "__dataclass_fields__", {}):
        sub = typing.get_type_hints(cls).get(name)
        return not rest or (isinstance(sub, type) and hasattr(sub, "__dataclass_fields__") and _is_field(sub, rest))
    return isinstance(getattr(cls, name, None), property) and not rest


@functools.lru_cache(maxsize=None)
def _summary_fields(fields):
    getters = {f: attrgetter(f) for f in fields}

    def fn(summary: PeriodSummary) -> dict:
        return {f: get(summary) for f, get in getters.items()}

    fn.__qualname__ = fn.__name__ = f"summary_fields({', '.join(fields)})"
    return fn


def _function_name(fn, name):
    if name is not None:
        return str(name)
    qual = getattr(fn, "__qualname__", None)
    if not qual or "<lambda>" in qual or "<locals>" in qual:
        raise ValueError(
            f"sweep cannot name the function {fn!r} for its manifest (a lambda or a local "
            "function has no stable name); pass name='...'"
        )
    return f"{getattr(fn, '__module__', '?')}.{qual}"


def _fingerprint(gait: Gait) -> str:
    h = hashlib.sha256()
    for leaf in (gait.mean, gait.cos, gait.sin):
        arr = np.ascontiguousarray(np.asarray(leaf, dtype=np.float64))
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()[:20]


def _flat(gait: Gait, unbatched: str = "sweep needs a batched Gait (leading batch axes) or a chunk function") -> Gait:
    """`gait`'s batch axes flattened into one; a gait without any is the `ValueError` `unbatched`."""
    b = len(gait.batch_shape)
    if b == 0:
        raise ValueError(unbatched)
    return flatten_batch(gait, b)


def _chunk_file(index):
    return f"{CHUNK_PREFIX}{index:06d}.npz"


def read_manifest(path) -> dict | None:
    """What the sweep folder `path` computes (function, count, chunk, chunks, model, radius,
    harmonics, nodes, check, gaits fingerprint), or `None` if it holds no manifest."""
    manifest = _runfolder.read_manifest(path, KIND)
    return None if manifest is None else manifest["options"]


def _as_dict(out) -> dict:
    if isinstance(out, Mapping):
        return dict(out)
    if isinstance(out, (jax.Array, np.ndarray)):
        return {"value": out}
    raise ValueError(
        f"a sweep function must return a dict of arrays (or one array), got {type(out).__name__}"
    )


@functools.lru_cache(maxsize=32)
def _evaluator(fn, nodes, refine, serial=False):
    """The jitted chunk evaluation, cached so that rerunning a sweep does not recompile:
    `(results, diagnosis)`, NaN in every output of an invalid gait; with `check`, the host
    refuses the chunk before writing it (`sweep`). No host callback, so the program can be
    kept in JAX's persistent cache, and one program serves both settings of `check`.
    `serial`: compiled to run on its calling thread, for a chunk split over host threads
    (`_core/_streams.py`)."""

    def evaluate(g, r):
        summary, diag = _summary(g, r, nodes, "nan", refine)
        return _as_dict(fn(summary)), diag

    return cpu_jit(evaluate, SERIAL_CPU) if serial else jax.jit(evaluate)


def _readable(file, size):
    """Whether the chunk file holds whole arrays of `size` rows (a damaged or truncated
    file, e.g. from a disk that filled up, is recomputed)."""
    try:
        with np.load(file, allow_pickle=False) as data:
            return bool(data.files) and all(data[k].shape[:1] == (size,) for k in data.files)
    except Exception:  # any decoder failure means the file is not a whole chunk
        return False


def sweep(
    fn: Callable[[PeriodSummary], Mapping],
    gaits: Gait | Callable[[int], Gait],
    robot: Robot,
    path: str | os.PathLike,
    *,
    count: int | None = None,
    chunk: int = 32_768,
    nodes: int | None = None,
    name: str | None = None,
    check: bool = True,
    validate: bool = False,
    progress: bool = True,
    resume: bool = True,
    load: bool = True,
    on_chunk: Callable[[int, dict], None] | None = None,
) -> dict[str, np.ndarray] | None:
    """Evaluate `fn(period_summary(g, robot))` over many gaits, `chunk` at a time, into the
    folder `path`; return the concatenated results (`load_sweep(path)`), or `None` with
    `load=False`.

    - `fn`: a pure function of a batched `PeriodSummary` (leading axis: the chunk's gaits)
      returning a dict of arrays with that leading axis (or one array, stored as
      `"value"`); it is jitted together with the per-period map, e.g.
      `summary_fields("net", "mean_power")` or
      `def efficiency(s): return {"eta": s.speed_per_power}`.
    - `gaits`: a batched `Gait`, or a function `chunk_index -> Gait` giving the gaits of a
      chunk (`min(chunk, count - chunk_index * chunk)` of them; then `count` is required).
    - `nodes`: as for `net_motion` (checked before anything is written); without it the
      default node count, refined as `period_summary` refines it under `jit` (chunk by
      chunk inside the program).
    - `check`: a gait invalid at a node stops the sweep with a `ValueError` naming its index
      in the sweep, the side and the time, before its chunk is written (the chunks before
      it stay, and a rerun resumes after them); `check=False` gives NaN in every output of
      such a gait, for masked sweeps. `validate=True` also certifies every chunk with
      `trijax.validate` on the host, while the chunk is evaluated, before it is written
      (slower than the map itself); its refusal names the gait as the check does.
    - `name`: the function's name in the manifest (default `module.qualname`; required for a
      lambda or local function).
    - `resume`: skip the chunks already on disk (an existing folder must hold this same
      sweep; with `resume=False` an existing sweep is refused rather than overwritten). A
      chunk file that is damaged or truncated is named in a warning and computed again. A
      sweep that fails before its first chunk is written (a bad argument, a function that
      fails) removes the manifest it wrote, so the corrected call starts afresh.
    - `progress`: one status line on stderr. `on_chunk(index, results)`: called after each
      chunk is on disk (a hook for monitoring, or for stopping early by raising).

    A chunk of at least `2 * _streams.MIN_ROWS_PER_STREAM` gaits is split over one host
    thread per core (`trijax/_core/_streams.py`; `TRIJAX_STREAMS=1` turns it off).

    **Memory** does not grow with `count`: at most two chunks are in flight (one computed
    while the previous one is written), each `chunk * (8 (3 + 6H) + output bytes)` on the
    host and on the device, plus the per-period map's working set of `CHUNK = 256` gaits
    per device (`256 N` values per intermediate, about 40 of them: 8 MB at `N = 96`). With
    `load=True` the returned result adds `count * output bytes`.
    """
    if not isinstance(robot, Robot):
        raise ValueError(f"expected a trijax.Robot, got {type(robot).__name__}")
    checks.integer("chunk", chunk)
    checks.integer("count", count, optional=True)
    for flag, value in (("check", check), ("validate", validate), ("progress", progress), ("resume", resume),
                        ("load", load)):
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{flag} must be True or False, got {value!r}")
    if on_chunk is not None and not callable(on_chunk):
        raise ValueError(f"on_chunk must be a function (index, results) or None, got {on_chunk!r}")
    if not callable(fn):
        raise ValueError(f"fn must be a function of a PeriodSummary, got {fn!r}")
    chunk = int(chunk)
    fname = _function_name(fn, name)
    if isinstance(gaits, Gait):
        flat = _flat(gaits)
        total = flat.mean.shape[0]
        if count is not None and count != total:
            raise ValueError(f"count={count} but the batch holds {total} gaits")
        count = total

        def get(i):
            return jax.tree_util.tree_map(lambda x: x[i * chunk : (i + 1) * chunk], flat)

        source = _fingerprint(flat)
    elif callable(gaits):
        if not isinstance(count, (int, np.integer)) or count < 1:
            raise ValueError("with a chunk function for the gaits, pass count= (the number of gaits)")
        count = int(count)
        get = gaits
        source = None
    else:
        raise ValueError(f"gaits must be a batched Gait or a function chunk_index -> Gait, got {type(gaits).__name__}")
    chunks = -(-count // chunk)

    def gaits_of(i):
        g = get(i)
        if not isinstance(g, Gait):
            raise ValueError(f"the gait function returned {type(g).__name__} for chunk {i}, not a Gait")
        want = min(chunk, count - i * chunk)
        g = _flat(g, f"the gait function returned one gait for chunk {i}, not a batch (a leading axis of {want} gaits)")
        if g.mean.shape[0] != want:
            raise ValueError(f"chunk {i} must hold {want} gaits, got {g.mean.shape[0]}")
        return g

    first = gaits_of(0)
    harmonics = first.harmonics
    refine = nodes is None  # the default refines, as for `period_summary`
    nodes = check_nodes(nodes, harmonics)  # before anything is written
    options = {
        "function": fname,
        "count": count,
        "chunk": chunk,
        "chunks": chunks,
        "model": robot.model.name,
        "radius": float(np.asarray(robot.radius)),
        **robot.structure_options(),  # spin mode, collinear: only where not the default
        "harmonics": harmonics,
        "nodes": nodes,
        "refine": refine,
        "check": bool(check),
        # A chunk function is fingerprinted by its first chunk only.
        "gaits": source or "chunk0:" + _fingerprint(first),
    }
    folder = _runfolder.RunFolder(path, KIND, options, claims=(CHUNK_PREFIX,))
    with folder.open(resume):  # a start that fails leaves nothing to block the corrected rerun
        _run(folder, fn, fname, gaits_of, first, robot, count, chunk, chunks, nodes, refine, check, validate,
             progress, on_chunk)
    return load_sweep(path) if load else None


def _run(folder, fn, fname, gaits_of, first, robot, count, chunk, chunks, nodes, refine, check, validate, progress,
         on_chunk):
    """The chunks of `sweep` not yet on disk, computed and written."""
    parts = parts_for(chunk)  # a chunk split over host threads (`_core/_streams.py`) where it is large
    evaluate = _evaluator(fn, nodes, refine, serial=parts > 1)
    sizes = [min(chunk, count - i * chunk) for i in range(chunks)]
    todo = []
    for i in range(chunks):
        file = folder.file(_chunk_file(i))
        if not os.path.exists(file):
            todo.append(i)
        elif not _readable(file, sizes[i]):
            warnings.warn(f"sweep chunk {file} is damaged or truncated; computing it again", stacklevel=3)
            todo.append(i)
    done_chunks = chunks - len(todo)
    done_gaits = count - sum(min(chunk, count - i * chunk) for i in todo)
    bar = Progress(fname, count, unit="gaits", enabled=progress, start=done_gaits)

    def write(i, result, size, g):
        nonlocal done_chunks, done_gaits
        out, diag = result()  # waits for the chunk
        if check:  # refuse the chunk, naming the gait, before anything of it is written
            diag = jax.tree_util.tree_map(lambda x: np.asarray(x)[:size], diag)
            raise_invalid(g, robot, diag, nodes, offset=i * chunk, label=lambda j: f"gait {j} of the sweep")
        for k, v in out.items():  # evaluated on `chunk` gaits (the last chunk padded)
            if np.shape(v)[:1] != (chunk,):
                raise ValueError(f"sweep function output {k!r} has shape {np.shape(v)} for a chunk of {chunk} gaits; "
                                 "its leading axis must be the chunk's gaits")
        arrays = {k: np.asarray(v)[:size] for k, v in out.items()}
        folder.write(_chunk_file(i), lambda f: np.savez(f, **arrays))
        done_chunks += 1
        done_gaits += size
        bar.update(done_gaits, f"chunk {done_chunks}/{chunks}")
        if on_chunk is not None:
            on_chunk(i, arrays)

    try:
        pending = None
        for i in todo:
            g = first if i == 0 else gaits_of(i)
            size = g.mean.shape[0]
            # Pad the last chunk: one compiled shape for every chunk. Asynchronous: the
            # chunk is certified (`validate`) and the previous one written while it runs.
            padded = pad_rows(g, chunk) if size < chunk else g
            if parts > 1:
                out = split_rows(evaluate, jax.tree_util.tree_map(np.asarray, padded), robot, parts=parts, wait=False)
            else:
                dispatched = evaluate(padded, robot)
                out = lambda dispatched=dispatched: dispatched  # noqa: E731  (as split_rows: waited for in `write`)
            if validate:
                try:
                    validate_gaits(g, robot)
                except ValueError as e:
                    if pending is not None:  # the chunk before is valid and computed: kept
                        write(*pending)
                    raise _in_sweep(e, i * chunk) from None
            if pending is not None:
                write(*pending)
            pending = (i, out, size, g)
        if pending is not None:
            write(*pending)
    finally:
        if todo:
            bar.close(f"chunk {done_chunks}/{chunks}")


def _in_sweep(error: ValueError, offset: int) -> ValueError:
    """`trijax.validate`'s refusal of a chunk, naming the gait by its index in the sweep
    (as the run-time check does) instead of its row `gait[j]` in the chunk; a refusal that
    names no row (the robot's) as it is."""
    row = re.match(r"gait\[(\d+)\]: (.*)", str(error), re.S)
    return ValueError(f"gait {offset + int(row.group(1))} of the sweep: {row.group(2)}") if row else error


def load_sweep(path) -> dict[str, np.ndarray]:
    """The results of the complete sweep in `path`, concatenated over its chunks."""
    manifest = read_manifest(path)
    path = os.fspath(path)
    if manifest is None:
        raise ValueError(f"{path} holds no sweep manifest")
    files = [os.path.join(path, _chunk_file(i)) for i in range(manifest["chunks"])]
    missing = [f for f in files if not os.path.exists(f)]
    if missing:
        raise ValueError(
            f"sweep {path} is incomplete: {len(missing)} of {len(files)} chunks missing "
            "(rerun the sweep to finish it)"
        )
    parts: dict[str, list] = {}
    for i, f in enumerate(files):
        size = min(manifest["chunk"], manifest["count"] - i * manifest["chunk"])
        if not _readable(f, size):
            raise ValueError(f"sweep chunk {f} is damaged or truncated; rerun the sweep to compute it again")
        with np.load(f, allow_pickle=False) as data:
            for k in data.files:
                parts.setdefault(k, []).append(data[k])
    return {k: np.concatenate(v, axis=0) for k, v in parts.items()}
