"""The lasting folder of the test suite's compilation cache (tests/conftest.py).

`trijax._compile.user_cache_dir("tests-xla")`. The key of an entry is the program, the
compiler's options and XLA flags and the versions of jax and jaxlib, so an entry is only
ever read by the program it was compiled from; entries of code that has since changed are
never read again. Past `CACHE_LIMIT` bytes the folder is emptied before a session, and
entries that do not decompress are deleted (`drop_unreadable`).
"""

import os
import shutil

CACHE_LIMIT = 2 << 30


def folder_bytes(folder):
    return sum(e.stat().st_size for e in os.scandir(folder) if e.is_file()) if os.path.isdir(folder) else 0


def drop_unreadable(folder):
    """Delete the entries of `folder` that do not decompress; returns how many. JAX writes an
    entry in place, so a process killed while writing one (tests/test_reliability.py kills
    some) leaves it truncated, and JAX then warns and recompiles at every read but never
    rewrites it. About 0.5 s for a full run's entries."""
    try:
        from jax._src.compilation_cache import decompress_executable
    except ImportError:  # a JAX without the private helper: entries are not checked
        return 0
    dropped = 0
    for entry in os.scandir(folder):
        if entry.is_file():
            try:
                with open(entry.path, "rb") as f:
                    decompress_executable(f.read())
            except Exception:
                os.remove(entry.path)
                dropped += 1
    return dropped


def kept_folder():
    """The lasting folder, emptied past `CACHE_LIMIT`, without unreadable entries; None
    where it cannot be written."""
    from trijax._compile import user_cache_dir

    folder = user_cache_dir("tests-xla")
    try:
        if folder_bytes(folder) > CACHE_LIMIT:
            shutil.rmtree(folder, ignore_errors=True)
        os.makedirs(folder, exist_ok=True)
        drop_unreadable(folder)
    except OSError:
        return None
    return folder if os.access(folder, os.W_OK) else None
