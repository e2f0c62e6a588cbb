"""Per-program compiler options.

XLA's CPU backend has two ways to emit an elementwise fusion: its newer fusion emitters (the
default) and its classic loop emitters. For the per-period map the default runs faster. For
very large elementwise programs with little work per call, such as the forward-mode
derivatives of the constrained-spin solve in the small-amplitude theory's connection, the
classic emitters compile several times faster and also run faster (`README`, "Sphere spin").
A program that a job runs once (a closed-form warm start, the random starts, a report's
drag) costs its compile time and little else, so it is compiled for compiling quickly
(`RUN_ONCE_CPU`: the classic emitters and LLVM at level 0; XLA's HLO passes still run). The
per-period map of one gait or of a small batch, and one trajectory, are also mostly their
compile time, but a user may call them in a loop: `QUICK_CPU_COMPILE` (the classic
emitters and LLVM at level 1) compiles them about as quickly and runs them about as fast
as the defaults (at level 0 a small batch's map ran several times slower). A batched
integration or a gradient runs slower with the classic emitters, so those keep the
defaults. `cpu_jit` is `jax.jit` with such options on the CPU and the backend's defaults
elsewhere; an option that the process's `XLA_FLAGS` sets is left to it (the test suite
compiles everything with its own choice). Under an outer `jit` the function is inlined and
the outer program's options apply.

`user_cache_dir` is where trijax keeps what it may always recompute: JAX's persistent
compilation caches of the command line and of the test suite.

`stored_jit` is `jax.jit` whose traced and lowered program also outlives the process, once
`keep_programs(folder)` has named a folder (the command line does; nothing else is kept by
default). JAX's persistent cache keeps compiled code, but a new process still traces and
lowers every function to find its cache key, and for the optimiser's step that costs more
than loading its code. A stored program is a `jax.export` of the function for one
structure and one set of shapes, keyed on everything that decides what tracing produces:
the arguments' tree (static fields included) and abstract values, the static arguments,
the source of the trijax package, the versions of JAX and the libraries trijax traces
through, JAX's configuration, the backend and `XLA_FLAGS`. An argument of a type from
outside those libraries (a user's class, whose code the key cannot see), an argument on
another device than the default one, a call under a transformation, or a program that
cannot be exported (a host callback) are never stored: the call is the plain `jax.jit`.
A stored file that does not load is deleted and replaced. A stored program's outputs are
committed to the device (`placed_like_outputs`).
"""

from __future__ import annotations

import copyreg
import functools
import hashlib
import importlib.metadata
import inspect
import os
import pickle
import re
import sys
import tempfile
import threading

import jax

from . import _checks as checks

CLASSIC_CPU_EMITTERS = {"xla_cpu_use_fusion_emitters": False}
# Rounding then differs from the default options' in the last bits, as between two shapes.
QUICK_CPU_COMPILE = {**CLASSIC_CPU_EMITTERS, "xla_backend_optimization_level": 1}
RUN_ONCE_CPU = {**CLASSIC_CPU_EMITTERS, "xla_backend_optimization_level": 0}
# Without XLA's CPU pass that splits large kernels over its threads (xla/service/cpu/
# parallel_task_assignment.cc) a program runs wholly on its calling thread: for the parts of
# a batch that host threads run side by side (`_core/_streams.py`).
SERIAL_CPU = {"xla_disable_hlo_passes": "cpu-parallel-task-assigner"}


def _unless_flagged(options: dict | None) -> dict | None:
    """`options` without those that `XLA_FLAGS` sets (`--name=value`): the caller's choice."""
    if not options:
        return options
    flags = os.environ.get("XLA_FLAGS", "")
    kept = {k: v for k, v in options.items() if not re.search(rf"--{k}(=|\s|$)", flags)}
    return kept or None


def cpu_jit(fn, cpu_options=CLASSIC_CPU_EMITTERS, **jit_kwargs):
    """`jax.jit(fn, **jit_kwargs)`, compiled with the compiler options `cpu_options` when
    JAX's default backend is the CPU (decided at the first call, when the backend is known)."""
    per_backend = {}

    plain = jax.jit(fn, **jit_kwargs)

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if not _at_top_level((args, kwargs)):  # JAX refuses compiler options on a nested jit
            return plain(*args, **kwargs)
        backend = jax.default_backend()
        if backend not in per_backend:
            options = _unless_flagged(cpu_options) if backend == "cpu" else None
            per_backend[backend] = jax.jit(fn, compiler_options=options, **jit_kwargs)
        return per_backend[backend](*args, **kwargs)

    # Compiled programs in memory, as `jax.jit`'s (tests count compilations with it), and
    # `trace` for shapes (`jax.eval_shape` would take static arguments for arrays here).
    call._cache_size = lambda: plain._cache_size() + sum(f._cache_size() for f in per_backend.values())
    call.trace = plain.trace
    return call


def _at_top_level(args) -> bool:
    """Whether no transformation is tracing (JAX's own test where it has one, else: no
    argument is a tracer)."""
    try:
        from jax._src.core import trace_state_clean
    except ImportError:  # pragma: no cover - a JAX without the private helper
        return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(args))
    return trace_state_clean()


def user_cache_dir(name: str) -> str:
    """`$XDG_CACHE_HOME/trijax/<name>`, else `~/.cache/trijax/<name>` (not created here)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "trijax", name)


def compile_cache_dir() -> str:
    """The folder of `enable_compile_cache`: `$TRIJAX_CACHE_DIR`, else
    `$XDG_CACHE_HOME/trijax/xla`, else `~/.cache/trijax/xla` (not created here)."""
    return os.environ.get("TRIJAX_CACHE_DIR") or user_cache_dir("xla")


def enable_compile_cache(folder: str | os.PathLike | None = None) -> str | None:
    """Keep this process's compiled programs for later ones: JAX's persistent compilation
    cache in `folder` (default `compile_cache_dir()`), every program however quick to
    compile, and the traced programs of trijax's costliest functions (`stored_jit`) in its
    `programs` folder, so that a script run again skips compiling, and for those functions
    tracing, what an earlier run did. The results are the same bit for bit. The command line
    does this unless `--no-compile-cache`; the experiments likewise.

    It changes JAX's configuration for the whole process, so call it first: what was
    compiled before the call is not kept. Returns the folder, or `None` where nothing
    changed: a cache folder already set for JAX (`JAX_COMPILATION_CACHE_DIR`, or
    `jax_compilation_cache_dir`) is left as it is, and a folder that cannot be created or
    written to costs only the cache."""
    if folder is not None:
        folder = checks.path("enable_compile_cache: folder", folder)
    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return None
    folder = compile_cache_dir() if folder is None else folder
    try:
        os.makedirs(folder, exist_ok=True)
        # Written to, not only there: JAX would warn at every program it fails to keep.
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", folder)
    # Every program: a small one takes longer to compile than to load.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    keep_programs(os.path.join(folder, "programs"))
    return folder


# ----------------------------------------------------------------------------------------
# Programs kept across processes: `stored_jit`
# ----------------------------------------------------------------------------------------

_FORMAT = 1  # of a stored file; a change makes every earlier file a miss (another name)
_SUFFIX = ".jaxprog"
_KEEP = {"folder": None}
# Modules whose types may appear in a stored program's arguments: their code is in the key.
_TRUSTED = ("trijax", "jax", "jaxlib", "equinox", "optax", "diffrax", "lineax", "numpy", "builtins",
            "collections")
_TRACED_LIBRARIES = ("jax", "jaxlib", "equinox", "optax", "diffrax", "lineax", "jaxtyping", "numpy")


def keep_programs(folder: str | None) -> None:
    """Keep the programs of `stored_jit` functions in `folder` from now on (`None`: stop).
    The folder is created when a program is first written."""
    _KEEP["folder"] = None if folder is None else os.fspath(folder)
    _pickle_equinox_sentinel()


def placed_like_outputs(tree):
    """`tree` with its arrays placed as the outputs of this process's programs are:
    committed to the default device while programs are kept (a stored program's outputs
    always are), else unchanged. For work done ahead that must compile the very programs
    later calls run (JAX compiles committed and uncommitted arguments apart)."""
    if _KEEP["folder"] is None:
        return tree
    return jax.device_put(tree, jax.devices()[0])


def _equinox_missing():
    from equinox._module._flatten import MISSING

    return MISSING


@functools.cache
def _pickle_equinox_sentinel() -> None:
    # An equinox module's tree carries equinox's "missing field" sentinel, which pickle
    # copies into a second object that unflattening does not recognise; pickled as the one
    # sentinel, the tree round-trips. Where this does not apply (another equinox), output
    # trees fail `_survives_pickle` and are kept for the process only.
    try:
        from equinox._module._flatten import MISSING
    except ImportError:  # pragma: no cover - an equinox without the private module
        return
    copyreg.pickle(type(MISSING), lambda _: (_equinox_missing, ()))


@functools.cache
def _source_digest() -> str:
    """A digest of every Python file of the trijax package, and the libraries' versions."""
    h = hashlib.sha256()
    root = os.path.dirname(os.path.abspath(__file__))
    for folder, dirs, files in sorted(os.walk(root)):
        dirs.sort()
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                h.update(os.path.relpath(path, root).encode())
                with open(path, "rb") as f:
                    h.update(f.read())
    for lib in _TRACED_LIBRARIES:
        try:
            h.update(f"{lib}={importlib.metadata.version(lib)};".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{lib}=none;".encode())
    h.update(sys.version.encode())
    return h.hexdigest()


def _environment() -> str:
    """What else decides a traced program: JAX's configuration, the backend, XLA's flags."""
    config = sorted((k, repr(v)) for k, v in jax.config.values.items() if "cache" not in k and "log" not in k)
    device = jax.devices()[0]
    return repr((config, jax.default_backend(), device.device_kind, jax.device_count(), jax.process_count(),
                 os.environ.get("XLA_FLAGS", ""), _source_digest()))


def _trusted_tree(treedef) -> bool:
    """Whether every node type of `treedef` comes from a library whose code is in the key
    and no static data prints as an address (such an object's behaviour is not in its
    text)."""
    stack = [treedef]
    while stack:
        t = stack.pop()
        data = t.node_data()
        if data is not None:
            kind, aux = data
            if not _trusted_module(kind.__module__) or not _trusted_text(repr(aux)):
                return False
        stack.extend(t.children())
    return True


def _trusted_module(name) -> bool:
    return (name or "").split(".")[0] in _TRUSTED


def _trusted_text(text: str) -> bool:
    """No address (an object known by identity) and no class from another module."""
    return " at 0x" not in text and all(_trusted_module(m) for m in re.findall(r"<class '([\w.]+)'>", text))


def _static_text(value) -> str | None:
    """A static argument as text that determines it: a module-level function or a class of a
    trusted library by its name, anything else by its `repr` unless that shows an address
    or another module's class (`None`: not storable)."""
    if callable(value) and hasattr(value, "__qualname__"):
        module = getattr(value, "__module__", "")
        if _trusted_module(module) and "<" not in value.__qualname__ and not getattr(value, "__closure__", None):
            return f"{module}.{value.__qualname__}"
        return None
    text = repr(value)
    return text if _trusted_text(text) else None


def _abstract(leaf):
    """`(shape, dtype, weak_type)`; read off a JAX array directly (an optimiser's step looks up
    its program at every call, with dozens of leaves)."""
    if isinstance(leaf, jax.Array):
        return (leaf.shape, leaf.dtype, leaf.weak_type)
    aval = jax.api_util.shaped_abstractify(leaf)
    return (tuple(aval.shape), aval.dtype, bool(getattr(aval, "weak_type", False)))


def on_default_device(leaf) -> bool:
    """Whether `leaf` is a host value or an array placed on JAX's default device alone."""
    sharding = getattr(leaf, "sharding", None)
    return sharding is None or sharding.device_set == {jax.devices()[0]}


class _Program:
    """One stored program: the exported function, called through one `jax.jit`."""

    def __init__(self, exported, out_tree, compiler_options, name):
        self.exported = exported
        self.out_tree = out_tree

        def call(*leaves):
            return exported.call(*leaves)

        call.__name__ = call.__qualname__ = f"{name}__stored"  # as profiles and XLA dumps name it
        # Explicit shardings: a program lowered ahead from shapes is then the one a call with
        # committed arrays runs (JAX lowers those apart from uncommitted ones otherwise).
        device = jax.sharding.SingleDeviceSharding(jax.devices()[0])
        self.jitted = jax.jit(call, in_shardings=device, out_shardings=device, compiler_options=compiler_options)

    def __call__(self, leaves):
        return jax.tree_util.tree_unflatten(self.out_tree, self.jitted(*leaves))


class _Lowered:
    """A stored program lowered for some arguments: `compile()` as JAX's, `out_info` in
    the function's own output tree."""

    def __init__(self, lowered, out_tree):
        self._lowered = lowered
        self._out_tree = out_tree

    def compile(self):
        return self._lowered.compile()

    @property
    def out_info(self):
        return jax.tree_util.tree_unflatten(self._out_tree, self._lowered.out_info)


class StoredJit:
    """`jax.jit(fn, static_argnames=...)` whose programs `keep_programs` keeps across
    processes (module docstring); `cpu_options`: compiler options on the CPU backend (as
    `cpu_jit`). `.lower(...)` lowers the program a call with those arguments would run."""

    def __init__(self, fn, static_argnames=(), cpu_options=None):
        functools.update_wrapper(self, fn)
        self._fn = fn
        self._static = tuple(static_argnames)
        self._cpu_options = cpu_options
        self._plain = (cpu_jit(fn, cpu_options, static_argnames=self._static) if cpu_options
                       else jax.jit(fn, static_argnames=self._static))
        sig = inspect.signature(fn)
        self._signature = sig
        kinds = {inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY}
        # Only a module-level function is known by its name: a closure or a lambda of the
        # same name may compute something else.
        self._storable = (all(p.kind in kinds for p in sig.parameters.values()) and "<" not in fn.__qualname__
                          and not getattr(fn, "__closure__", None))
        self._dynamic = tuple(n for n in sig.parameters if n not in self._static)
        self._programs = {}
        self._lock = threading.Lock()

    def __call__(self, *args, **kwargs):
        found = self._program(args, kwargs)
        if found is None:
            return self._plain(*args, **kwargs)
        program, leaves = found
        return program(leaves)

    def _cache_size(self) -> int:
        """Compiled programs in memory (as `jax.jit`'s): the plain ones and the stored ones."""
        plain = getattr(self._plain, "_cache_size", lambda: 0)()
        return plain + sum(p.jitted._cache_size() for p in self._programs.values() if p)

    def lower(self, *args, **kwargs):
        found = self._program(args, kwargs)
        if found is None:
            return self._plain.lower(*args, **kwargs)
        program, leaves = found
        return _Lowered(program.jitted.lower(*leaves), program.out_tree)

    def _program(self, args, kwargs):
        folder = _KEEP["folder"]
        if folder is None or not self._storable or not _at_top_level((args, kwargs)):
            return None
        try:
            bound = self._signature.bind(*args, **kwargs)
        except TypeError:
            return None  # the plain call raises its own error
        bound.apply_defaults()
        statics = tuple((n, bound.arguments[n]) for n in self._static)
        leaves, in_tree = jax.tree_util.tree_flatten(tuple(bound.arguments[n] for n in self._dynamic))
        if not all(on_default_device(x) for x in leaves):
            return None
        try:
            avals = tuple(_abstract(x) for x in leaves)
            key = (in_tree, avals, statics)
            hash(key)
        except TypeError:
            return None
        program = self._programs.get(key)
        if program is None:
            with self._lock:  # one thread exports or loads; another waits for it
                program = self._programs.get(key)
                if program is None:
                    try:
                        program = self._load_or_export(folder, in_tree, avals, statics)
                    except Exception:  # noqa: BLE001 -- the store is only an optimisation
                        program = None
                    # `False`: this structure runs the plain jit (not storable, or not
                    # exportable), decided once.
                    program = self._programs[key] = program or False
        return (program, leaves) if program else None

    def _load_or_export(self, folder, in_tree, avals, statics):
        texts = tuple((n, _static_text(v)) for n, v in statics)
        if not _trusted_tree(in_tree) or any(t is None for _, t in texts):
            return None
        backend = jax.default_backend()
        options = _unless_flagged(self._cpu_options) if backend == "cpu" else None
        shapes = tuple((shape, str(dtype), weak) for shape, dtype, weak in avals)
        text = repr((_FORMAT, self._fn.__module__, self._fn.__qualname__, str(in_tree), shapes, texts,
                     options, _environment()))
        digest = hashlib.sha256(text.encode()).hexdigest()[:40]
        path = os.path.join(folder, f"{self._fn.__qualname__}-{digest}{_SUFFIX}")
        try:
            with open(path, "rb") as f:
                stored = pickle.load(f)
            os.utime(path)  # recently used: the last to be pruned
            if stored.get("format") == _FORMAT and stored.get("exported") is None:
                return None  # known not to be exportable: the plain jit, without trying again
            exported = jax.export.deserialize(bytearray(stored["exported"]))
            out_tree = stored["out_tree"]
            if (stored.get("format") != _FORMAT or len(exported.in_avals) != len(avals)
                    or out_tree.num_leaves != len(exported.out_avals)):
                raise ValueError("a stored program of another structure")
            return _Program(exported, out_tree, options, self._fn.__name__)
        except FileNotFoundError:
            pass
        except Exception:  # noqa: BLE001 -- a damaged or foreign file: replace it
            try:
                os.remove(path)
            except OSError:
                pass
        return self._export(path, in_tree, avals, statics, options)

    def _export(self, path, in_tree, avals, statics, options):
        fn, names, out = self._fn, self._dynamic, []

        raised = []

        def flat(*leaves):
            values = jax.tree_util.tree_unflatten(in_tree, leaves)
            try:
                result = fn(**dict(zip(names, values)), **dict(statics))
            except Exception:
                raised.append(True)
                raise
            result_leaves, tree = jax.tree_util.tree_flatten(result)
            out.append(tree)
            return result_leaves

        flat.__name__ = flat.__qualname__ = fn.__name__

        specs = [jax.ShapeDtypeStruct(shape, dtype, weak_type=weak) for shape, dtype, weak in avals]
        try:
            exported = jax.export.export(jax.jit(flat))(*specs)
            blob = exported.serialize()
        except Exception:  # noqa: BLE001 -- the plain jit raises the function's own error
            if not raised:  # the function traced, but its program cannot be exported (a
                _write(path, {"format": _FORMAT, "exported": None})  # host callback): remember
            return None
        out_tree = out[-1]
        program = _Program(exported, out_tree, options, self._fn.__name__)
        try:
            if _survives_pickle(out_tree, exported.out_avals):
                _write(path, {"format": _FORMAT, "exported": bytes(blob), "out_tree": out_tree})
        except Exception:  # noqa: BLE001 -- an output tree that does not pickle: this process only
            pass
        return program


def _survives_pickle(tree, avals) -> bool:
    """Whether `tree`, pickled and loaded, rebuilds outputs of the same structure. Equinox
    0.13.0 unflattens a loaded module with a fresh sentinel in its wrapper fields (the
    result prints the same but is another tree): such outputs are kept for the process
    only."""
    loaded = pickle.loads(pickle.dumps(tree))
    specs = [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in avals]
    return jax.tree_util.tree_structure(jax.tree_util.tree_unflatten(loaded, specs)) == tree


def _write(path: str, record: dict) -> None:
    """Write `record` to `path` whole or not at all (another process may read it meanwhile);
    an unwritable folder only costs the store."""
    from ._io._runfolder import atomic_write  # only when a program is first kept

    try:
        atomic_write(path, lambda f: f.write(pickle.dumps(record)))
        _prune(os.path.dirname(path))
    except OSError:
        pass


def _prune(folder: str, most: int = 256, keep: int = 192) -> None:
    """Above `most` stored programs, delete the least recently used down to `keep` (every
    edit of trijax's source, every version, makes new ones)."""
    names = [n for n in os.listdir(folder) if n.endswith(_SUFFIX) and not n.startswith(".")]  # not a write in flight
    if len(names) <= most:
        return
    paths = sorted((os.path.join(folder, n) for n in names), key=lambda p: os.stat(p).st_mtime)
    for path in paths[: len(paths) - keep]:
        try:
            os.remove(path)
        except OSError:
            pass


def stored_jit(fn=None, *, static_argnames=(), cpu_options=None):
    """`StoredJit(fn, ...)`; usable as a decorator with or without arguments."""
    if fn is None:
        return functools.partial(stored_jit, static_argnames=static_argnames, cpu_options=cpu_options)
    return StoredJit(fn, static_argnames=static_argnames, cpu_options=cpu_options)
