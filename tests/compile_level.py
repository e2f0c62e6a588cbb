"""The `optimised` mark's compiler hook (tests/conftest.py installs it and switches it per test).

Tests marked `optimised` spend their time running programs, not compiling them (ensembles of
thermal-noise trajectories, dense landscapes): their programs are compiled with LLVM at
XLA's default level 2, which ran four of the suite's programs 4.1 times faster than the
suite's level 0 (a Brownian ensemble's 7.4 times), for a compilation 1.75 times longer
(measured on 2026-12-22). Done through the per-program option overrides that
`jax.jit(..., compiler_options=...)` also uses (`jax._src.compiler.get_compile_options`'s
`env_options_overrides`), which the persistent cache's key includes. A program compiled in
an unmarked test and called again in a marked one is reused as it is (the levels change the
last bits of rounding only); the other way round, tests/conftest.py drops the compiled
programs JAX holds in memory after the marked tests, so that no program compiled at level 2
runs in an unmarked test. Where this private hook is missing (another jax), the mark does nothing, and
`INSTALLED` is False.
"""

import inspect

OPTIMISED = {"on": False}  # switched on around each marked test, its fixtures included


def _install():
    try:
        from jax._src import compiler
    except ImportError:
        return False
    original = getattr(compiler, "get_compile_options", None)
    if original is None:
        return False
    if getattr(original, "_trijax_suite", False):
        return True
    if "env_options_overrides" not in inspect.signature(original).parameters:
        return False

    def get_compile_options(*args, env_options_overrides=None, **kwargs):
        if OPTIMISED["on"]:
            env_options_overrides = {"xla_backend_optimization_level": 2, **(env_options_overrides or {})}
        return original(*args, env_options_overrides=env_options_overrides, **kwargs)

    get_compile_options._trijax_suite = True
    compiler.get_compile_options = get_compile_options
    return True


INSTALLED = _install()
