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
    """Delete the entries of `folder` that do not decompress, and the temporary files of
    writers killed before renaming them (`write_entries_whole`); returns how many. JAX
    writes an entry in place, so a process killed while writing one (tests/test_reliability.py
    kills some; subprocesses do not use `write_entries_whole`) leaves it truncated, and JAX
    then warns and recompiles at every read but never rewrites it. About 0.5 s for a full
    run's entries."""
    try:
        from jax._src.compilation_cache import decompress_executable
    except ImportError:  # a JAX without the private helper: entries are not checked
        return 0
    dropped = 0
    for entry in os.scandir(folder):
        if entry.is_file() and entry.name.endswith(".tmp"):  # a writer killed before its rename
            os.remove(entry.path)
            dropped += 1
        elif entry.is_file():
            try:
                with open(entry.path, "rb") as f:
                    decompress_executable(f.read())
            except Exception:
                os.remove(entry.path)
                dropped += 1
    return dropped


def write_entries_whole():
    """Make this process's JAX write each cache entry whole: to a temporary file in the
    folder, then renamed onto its name. JAX writes an entry in place, so a worker that
    reads an entry while the other is still writing it reads a truncated stream: a
    warning, and the program compiled again (seen once in a cold run of the suite, for
    `jit_true_divide`). A temporary file left by a killed process is never read, and
    `drop_unreadable` deletes it. Returns whether installed (not for another jax, nor for
    JAX's evicting cache, which locks its folder)."""
    try:
        from jax._src import lru_cache
    except ImportError:
        return False
    cls, suffix = getattr(lru_cache, "LRUCache", None), getattr(lru_cache, "_CACHE_SUFFIX", None)
    if cls is None or suffix is None:
        return False
    original = cls.put
    if getattr(original, "_trijax_whole", False):
        return True

    def put(self, key, value):
        try:
            folder = os.fspath(self.path)  # a local folder (not a remote epath)
        except TypeError:
            folder = None
        if folder is None or getattr(self, "eviction_enabled", True) or not key:
            return original(self, key, value)
        path = os.path.join(folder, f"{key}{suffix}")
        if os.path.exists(path):
            return None
        tmp = os.path.join(folder, f".{key}.{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            f.write(value)
        os.replace(tmp, path)
        return None

    put._trijax_whole = True
    cls.put = put
    return True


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
