"""Run folders: one folder per run, refused to any other run, resumed by the same one.

A long run (an optimisation, a sweep) writes into one folder and must survive being
interrupted, rerun, or started twice by mistake. A `RunFolder` gives every such run the
same rules:

- **Manifest.** `manifest.json` records the kind of run, the format version, the run's
  options (a JSON-serialisable dict), their fingerprint (SHA-256 of the canonical JSON)
  and the software versions. A folder without a manifest is taken only if it holds none of
  the run's files; a folder whose manifest names another kind, format version or options
  is refused with a `ValueError` naming each differing option (`key: old there, new
  here`); the same run is resumed with `resume=True` and refused otherwise. A refused
  folder is never written to.
- **Atomic writes.** Every file goes to a temporary file in the same folder, is synced and
  moved into place with `os.replace` (atomic on POSIX), so a crash or a signal mid-write
  leaves the previous version or the new one, never a part (`atomic_write`).
- **Lock.** While a run has its folder open, `.lock` holds its pid, host and start time,
  created with `O_EXCL` so that exactly one writer gets it. A second writer is refused with
  a `RunFolderBusy` (a `ValueError`) naming the holder. A lock left by a process that no
  longer exists on this host is taken over; one from another host is never judged stale
  (its pid means nothing here): delete it by hand once that run is gone.
- **Checkpoints.** `save_tree`/`load_tree` store a pytree as one file: a first line
  `{"format", "sha256"}` (the digest of everything after it), a JSON header line (version,
  the folder's fingerprint, software versions, caller's extras), then the leaves in
  equinox's serialisation (`eqx.tree_serialise_leaves`), read back into the structure of a
  `like` tree. Any damage (a flipped byte, a truncated file) fails the digest and is
  refused with a `ValueError` naming the file, never a decoder's error; another format
  version or another run's options are refused; other software versions than the ones
  that wrote it give a `VersionMismatchWarning` (the run resumes, but bit-for-bit equality
  with an uninterrupted run is then not promised). Equinox checks each leaf's type, shape
  and dtype against `like`.
- **Logs.** `append_lines` appends JSON lines to a log (a run's history) and returns its
  new length in bytes; a checkpoint records that length, and `read_lines(name, size)`
  cuts the log back to it on resume, so lines of steps after the checkpoint (recomputed
  on resume) are not kept twice, and a history is never rewritten whole.
"""

from __future__ import annotations

import datetime
import hashlib
import io
import json
import os
import platform
import socket
import tempfile
import warnings
from collections.abc import Callable, Iterable

import jax
import equinox as eqx
import numpy as np

from .. import _checks as checks
from .._precision import to_device

MANIFEST = "manifest.json"
LOCK = ".lock"
FORMAT = "trijax-run"
CHECKPOINT_FORMAT = "trijax-checkpoint"
VERSION = 1  # of the manifest and checkpoint layout; bump when either changes


class RunFolderBusy(ValueError):
    """The run folder is held by another writer (see `RunFolder`)."""


class VersionMismatchWarning(UserWarning):
    """A checkpoint written by other software versions than the running ones."""


def software_versions() -> dict:
    """Versions of trijax, its numerical dependencies and Python (recorded with every run)."""
    import importlib.metadata

    import equinox
    import jax
    import jaxlib
    import optax

    from .. import __version__

    return {"trijax": __version__, "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "diffrax": importlib.metadata.version("diffrax"),  # without importing it (trijax/__init__.py)
            "equinox": equinox.__version__, "optax": optax.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


def canonical(options) -> str:
    """The canonical JSON text of `options` (sorted keys; numbers as JSON writes them)."""
    return json.dumps(options, sort_keys=True, separators=(",", ":"), default=_plain)


def fingerprint(options) -> str:
    """SHA-256 (first 16 hex digits) of the canonical JSON of `options`."""
    return hashlib.sha256(canonical(options).encode()).hexdigest()[:16]


def _plain(x):
    if isinstance(x, np.generic) or (hasattr(x, "shape") and hasattr(x, "tolist")):
        return np.asarray(x).tolist()
    raise TypeError(f"run options must be JSON values, got {type(x).__name__}")


def _umask() -> int:
    """The process's umask (read without changing it where `/proc` tells it)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write: Callable, prefix: str = ".tmp-") -> None:
    """`write(file)` into a temporary binary file next to `path`, synced, then moved into
    place with `os.replace`: readers see the old file or the new one, never a part. The
    file's mode follows the umask, as for any file the user creates (`tempfile` would make
    it 0600)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=os.path.basename(path), dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def atomic_write_json(path, obj, indent: int | None = 1) -> None:
    text = json.dumps(obj, indent=indent, default=_plain)
    atomic_write(path, lambda f: f.write(text.encode()))


def _flat(d, prefix=""):
    """Nested dicts as `{"a.b": value}`, for naming what differs."""
    if not isinstance(d, dict):
        return {prefix: d}
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) and v else {f"{prefix}{k}": v})
    return out


def differences(old: dict, new: dict) -> list[str]:
    """`"key: old there, new here"` for every (dotted) key whose value differs."""
    a, b = _flat(json.loads(canonical(old))), _flat(json.loads(canonical(new)))
    keys = list(b) + [k for k in a if k not in b]
    show = lambda d, k: repr(d[k]) if k in d else "absent"  # noqa: E731
    return [f"{k}: {show(a, k)} there, {show(b, k)} here" for k in keys
            if k not in a or k not in b or a[k] != b[k]]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class RunFolder:
    """The folder `path` of one run of `kind` with `options` (module docstring).

    `claims` are filename prefixes of the run's own files (`"chunk_"`, `"checkpoint-"`):
    a folder without a manifest that holds such files is refused rather than mixed with.
    Use as `with RunFolder(...).open(resume) as folder: ...`; the lock is released on exit,
    and a block that raises before writing anything of its own leaves no manifest behind
    (`discard_if_empty`), so that the corrected rerun is not refused.
    """

    def __init__(self, path: str | os.PathLike, kind: str, options: dict, claims: Iterable[str] = ()):
        self.path = checks.path("a run folder", path)
        self.kind = kind
        self.options = json.loads(canonical(options))
        self.fingerprint = fingerprint(self.options)
        self.claims = tuple(claims)
        self.resumed = False
        self._locked = False
        self._created_manifest = False
        self._created_folder = False

    # -- files ---------------------------------------------------------------------------
    def file(self, name: str) -> str:
        return os.path.join(self.path, name)

    def exists(self, name: str) -> bool:
        return os.path.exists(self.file(name))

    def write(self, name: str, write: Callable) -> None:
        """Atomically write `name` with `write(binary_file)`."""
        atomic_write(self.file(name), write)

    def write_json(self, name: str, obj) -> None:
        atomic_write_json(self.file(name), obj)

    # -- manifest ------------------------------------------------------------------------
    def manifest(self) -> dict | None:
        """The folder's manifest, or `None` if it has none (a `ValueError` if unreadable)."""
        return read_manifest(self.path, self.kind)

    def _check(self, resume: bool) -> None:
        old = self.manifest()
        if old is None:
            ours = [f for f in os.listdir(self.path) if f.startswith(self.claims)] if self.claims else []
            if ours:
                raise ValueError(f"{self.kind} folder {self.path} holds {ours[0]} but no {MANIFEST}; refusing to "
                                 f"mix results: use an empty folder")
            self.write_json(MANIFEST, {"format": FORMAT, "version": VERSION, "kind": self.kind,
                                       "fingerprint": self.fingerprint, "options": self.options,
                                       "created": _now(), "versions": software_versions()})
            self._created_manifest = True
            return
        if old.get("fingerprint") != self.fingerprint or old.get("options") != self.options:
            differ = differences(old.get("options", {}), self.options) or ["fingerprint"]
            raise ValueError(f"{self.kind} folder {self.path} holds a run of a different configuration "
                             f"({'; '.join(differ)}); refusing to resume it: use the original options, another "
                             f"folder, or delete this one")
        if not resume:
            raise ValueError(f"{self.kind} folder {self.path} already holds this run and is never overwritten: "
                             f"pass resume=True (--resume) to continue it, or choose another folder")
        self.resumed = True

    # -- lock ----------------------------------------------------------------------------
    def _acquire(self) -> None:
        lock = self.file(LOCK)
        me = {"pid": os.getpid(), "host": socket.gethostname(), "since": _now()}
        for _ in range(2):  # a second try only after removing a stale lock
            try:
                fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _read_lock(lock)
                stale = (holder is not None and holder.get("host") == me["host"]
                         and isinstance(holder.get("pid"), int) and not _pid_alive(holder["pid"]))
                if not stale:
                    who = (f"pid {holder.get('pid')} on host {holder.get('host')} since {holder.get('since')}"
                           if holder else "an unknown writer (unreadable lock file)")
                    if holder and holder.get("pid") == me["pid"] and holder.get("host") == me["host"]:
                        who += " (this process)"
                    raise RunFolderBusy(f"{self.kind} folder {self.path} is in use by {who}; wait for that run to "
                                        f"end, or delete {lock} if it is gone") from None
                try:
                    os.remove(lock)  # left by a process that no longer exists on this host
                except FileNotFoundError:
                    pass
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self._locked = True
            return
        raise RunFolderBusy(f"{self.kind} folder {self.path}: another writer took the lock {lock} first")

    def _release(self) -> None:
        if self._locked:
            self._locked = False
            try:
                os.remove(self.file(LOCK))
            except FileNotFoundError:
                pass

    def open(self, resume: bool) -> "RunFolder":
        """Create the folder if needed, take the lock, then check (or write) the manifest."""
        if os.path.exists(self.path) and not os.path.isdir(self.path):
            raise ValueError(f"{self.kind} folder {self.path} is a file, not a folder")
        self._created_folder = not os.path.exists(self.path)
        try:
            os.makedirs(self.path, exist_ok=True)
        except OSError as e:
            raise ValueError(f"cannot create the {self.kind} folder {self.path} ({e.strerror or e})") from None
        if not os.access(self.path, os.W_OK | os.X_OK):
            raise ValueError(f"{self.kind} folder {self.path} is not writable")
        self._acquire()
        try:
            self._check(resume)
        except BaseException:
            self._release()
            raise
        return self

    def close(self) -> None:
        self._release()

    def __enter__(self):
        if not self._locked:
            raise RuntimeError("use `with folder.open(resume):`")
        return self

    def __exit__(self, kind, value, traceback):
        if kind is not None:
            self.discard_if_empty()
        self.close()
        return False

    # -- checkpoints ---------------------------------------------------------------------
    def save_tree(self, name: str, tree, extra: dict | None = None) -> None:
        """Atomically write `tree`'s leaves (equinox serialisation) under a JSON header and
        the digest of both (module docstring)."""
        header = {"version": VERSION, "kind": self.kind, "fingerprint": self.fingerprint,
                  "versions": software_versions(), "extra": extra or {}}
        buffer = io.BytesIO()
        buffer.write((json.dumps(header, separators=(",", ":"), default=_plain) + "\n").encode())
        eqx.tree_serialise_leaves(buffer, tree)
        body = buffer.getvalue()
        first = json.dumps({"format": CHECKPOINT_FORMAT, "sha256": hashlib.sha256(body).hexdigest()}) + "\n"
        self.write(name, lambda f: (f.write(first.encode()), f.write(body)))

    def load_tree(self, name: str, like):
        """`(tree, extra)` from checkpoint `name`, in the structure of `like`. A `ValueError`
        names the file and says why it is refused: damaged (digest), another format version,
        another run's options, or leaves that do not match `like`. Other software versions
        than the running ones: a `VersionMismatchWarning`."""
        path = self.file(name)
        damaged = (f"checkpoint {path} is corrupt: damaged or truncated (%s); delete it to restart this phase, or "
                   f"choose another output folder")
        try:
            with open(path, "rb") as f:
                raw = f.read()
        except OSError as e:
            raise ValueError(f"checkpoint {path} cannot be read ({type(e).__name__}: {e})") from None
        end = raw.find(b"\n")
        try:
            first = json.loads(raw[:end]) if end >= 0 else None
        except (ValueError, UnicodeDecodeError):
            first = None
        if not isinstance(first, dict) or first.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(damaged % "no trijax checkpoint header")
        body = raw[end + 1:]
        if first.get("sha256") != hashlib.sha256(body).hexdigest():
            raise ValueError(damaged % "its contents do not match the digest in its header")
        split = body.find(b"\n")
        try:
            header = json.loads(body[:split])
        except (ValueError, UnicodeDecodeError):  # only a trijax that wrote it wrongly gets here
            raise ValueError(damaged % "unreadable header") from None
        if header.get("version") != VERSION:
            raise ValueError(f"checkpoint {path} has format version {header.get('version')!r}, this trijax reads "
                             f"version {VERSION}; finish that run with the trijax that wrote it, or start over in "
                             f"another folder")
        if header.get("fingerprint") != self.fingerprint:
            raise ValueError(f"checkpoint {path} was written by a different configuration than this folder's "
                             f"manifest; refusing to resume it")
        differ = version_differences(header.get("versions", {}))
        if differ:
            warnings.warn(f"checkpoint {path} was written by other software versions ({'; '.join(differ)}): the "
                          f"run resumes, but its result need not be bit-for-bit that of an uninterrupted run",
                          VersionMismatchWarning, stacklevel=3)
        try:
            tree = eqx.tree_deserialise_leaves(io.BytesIO(body[split + 1:]), like, filter_spec=_load_leaf)
        except Exception as e:  # the digest matched: the file is as written, the run differs
            root = e
            while root.__cause__ is not None:
                root = root.__cause__
            raise ValueError(f"checkpoint {path} does not match the state of this run ({type(root).__name__}: "
                             f"{root}); one written by another version of trijax, whose state has other fields, is "
                             f"finished with that version, or the run is started over in another folder") from None
        return tree, header.get("extra", {})

    # -- logs ----------------------------------------------------------------------------
    def append_lines(self, name: str, entries) -> int:
        """Append `entries` as JSON lines to the log `name` (synced); its size in bytes."""
        text = "".join(json.dumps(e, separators=(",", ":"), default=_plain) + "\n" for e in entries)
        path = self.file(name)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
        try:
            os.write(fd, text.encode())
            os.fsync(fd)
            return os.fstat(fd).st_size
        finally:
            os.close(fd)

    def read_lines(self, name: str, size: int) -> list:
        """The entries of log `name` in its first `size` bytes, the file cut back to them
        (lines after a checkpoint are written again when the run resumes). A log shorter
        than `size` or damaged is a `ValueError` naming it."""
        path = self.file(name)
        have = os.path.getsize(path) if os.path.exists(path) else 0
        if have == size == 0:
            return []
        if have < size:
            raise ValueError(f"log {path} holds {have} bytes but its checkpoint recorded {size}: it was truncated or "
                             f"replaced; restore it, or delete the checkpoint to restart this phase")
        with open(path, "rb+") as f:
            data = f.read(size)
            if have > size:
                f.truncate(size)
        entries = []
        for i, line in enumerate(data.splitlines()):
            try:
                entries.append(json.loads(line))
            except (ValueError, UnicodeDecodeError):
                raise ValueError(f"log {path} is damaged at line {i + 1}; restore it, or delete the checkpoint to "
                                 f"restart this phase") from None
        return entries

    # -- a failed start ------------------------------------------------------------------
    def discard_if_empty(self) -> None:
        """Remove the manifest this run wrote (and the folder, if this run created it and
        nothing else is in it) when the run wrote nothing else: a start that failed on a bad
        argument then leaves nothing that would refuse the corrected rerun."""
        if not self._created_manifest:
            return
        rest = [f for f in os.listdir(self.path) if f not in (MANIFEST, LOCK)]
        if rest:
            return
        try:
            os.remove(self.file(MANIFEST))
            self._created_manifest = False
            if self._created_folder:
                self._release()
                os.rmdir(self.path)
        except OSError:
            pass


def version_differences(recorded: dict) -> list[str]:
    """`"package: recorded there, running here"` for every package whose version differs."""
    now = software_versions()
    return [f"{k}: {recorded.get(k)!r} there, {now[k]!r} here" for k in now if recorded.get(k) != now[k]]


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _read_lock(lock: str) -> dict | None:
    try:
        with open(lock) as f:
            holder = json.load(f)
    except (OSError, json.JSONDecodeError):
        return None
    return holder if isinstance(holder, dict) else None


def read_manifest(path, kind: str | None = None) -> dict | None:
    """The manifest of the run folder `path` (`None` if there is none); a `ValueError` if it
    is unreadable, not a trijax manifest, or (with `kind`) the manifest of another kind of
    run."""
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"a run folder is a path, got {type(path).__name__}")
    file = os.path.join(os.fspath(path), MANIFEST)
    if not os.path.exists(file):
        return None
    try:
        with open(file) as f:
            manifest = json.load(f)
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{file} is not a trijax run manifest ({type(e).__name__}: {e})") from None
    what = f"trijax {kind} manifest" if kind else "trijax run manifest"
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ValueError(f"{file} is not a {what}")
    if kind is not None and manifest.get("kind") != kind:
        raise ValueError(f"{file} is not a {what}: it describes a {manifest.get('kind')!r} run")
    if manifest.get("version") != VERSION:
        raise ValueError(f"{file} has format version {manifest.get('version')!r}; this trijax reads version {VERSION}")
    return manifest


def _load_leaf(f, x):
    """equinox's default, with JAX arrays read by numpy and placed with `to_device`:
    `jnp.load` compiles a small program for each shape."""
    if isinstance(x, (jax.Array, jax.ShapeDtypeStruct)):
        return to_device(np.load(f), fresh=True)
    return eqx.default_deserialise_filter_spec(f, x)
