"""`trijax._compile`: `classic_jit`, the same function at the top level and under every
transformation (JAX refuses compiler options on a nested jit); `user_cache_dir`, the folder
of the lasting compilation caches (the command line's and the test suite's)."""

import os

import jax
import jax.numpy as jnp
import numpy as np

from trijax._app._cli import compile_cache_dir
from trijax._compile import classic_jit, user_cache_dir


def test_classic_jit_at_top_level_and_nested():
    def f(x, k):
        return jnp.sin(x) * k + x**3

    g = classic_jit(f)
    x = jnp.linspace(0.1, 1.0, 7)
    np.testing.assert_allclose(g(x, 2.0), f(x, 2.0), rtol=1e-15)
    np.testing.assert_allclose(jax.jit(lambda y: g(y, 2.0))(x), f(x, 2.0), rtol=1e-15)
    np.testing.assert_allclose(jax.vmap(lambda y: g(y, 2.0))(x), f(x, 2.0), rtol=1e-15)
    dg = jax.grad(lambda y: jnp.sum(g(y, 2.0)))(x)
    np.testing.assert_allclose(dg, 2.0 * jnp.cos(x) + 3 * x**2, rtol=1e-14)
    closure = jax.jit(lambda: g(x, 3.0))  # traced with concrete arguments: still nested
    np.testing.assert_allclose(closure(), f(x, 3.0), rtol=1e-15)


def test_cache_folders(monkeypatch, tmp_path):
    monkeypatch.delenv("TRIJAX_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert user_cache_dir("tests-xla") == str(tmp_path / "xdg" / "trijax" / "tests-xla")
    assert compile_cache_dir() == str(tmp_path / "xdg" / "trijax" / "xla")
    monkeypatch.setenv("XDG_CACHE_HOME", "")  # set but empty: the XDG default, ~/.cache
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert compile_cache_dir() == os.path.join(str(tmp_path / "home"), ".cache", "trijax", "xla")
    monkeypatch.setenv("TRIJAX_CACHE_DIR", str(tmp_path / "mine"))  # the command line's own choice
    assert compile_cache_dir() == str(tmp_path / "mine")
    assert not (tmp_path / "xdg").exists() and not (tmp_path / "home").exists()  # nothing created
