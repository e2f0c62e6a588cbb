"""Per-program compiler options.

XLA's CPU backend has two ways to emit an elementwise fusion: its newer fusion emitters (the
default) and its classic loop emitters. For the per-period map the default runs faster. For
very large elementwise programs with little work per call, such as the forward-mode
derivatives of the constrained-spin solve in the small-amplitude theory's connection, the
classic emitters compile several times faster and also run faster (`README`, "Sphere spin").
`classic_jit` is `jax.jit` with the classic emitters on the CPU and the backend's defaults
elsewhere. Under an outer `jit` the function is inlined and the outer program's options
apply.

`user_cache_dir` is where trijax keeps what it may always recompute: JAX's persistent
compilation caches of the command line and of the test suite.
"""

from __future__ import annotations

import functools
import os

import jax

CLASSIC_CPU_EMITTERS = {"xla_cpu_use_fusion_emitters": False}


def classic_jit(fn, **jit_kwargs):
    """`jax.jit(fn, **jit_kwargs)`, compiled with `CLASSIC_CPU_EMITTERS` when JAX's default
    backend is the CPU (decided at the first call, when the backend is known)."""
    per_backend = {}

    plain = jax.jit(fn, **jit_kwargs)

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if not _at_top_level((args, kwargs)):  # JAX refuses compiler options on a nested jit
            return plain(*args, **kwargs)
        backend = jax.default_backend()
        if backend not in per_backend:
            options = CLASSIC_CPU_EMITTERS if backend == "cpu" else None
            per_backend[backend] = jax.jit(fn, compiler_options=options, **jit_kwargs)
        return per_backend[backend](*args, **kwargs)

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
