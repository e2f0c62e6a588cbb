"""Atomic, verified checkpoints of pytrees (optimiser state, parameters, RNG key, history).

A checkpoint is one `.npz` file: the pytree's leaves as arrays plus a JSON header holding
a fingerprint of the run's configuration and the tree structure. It is written to a
temporary file in the same folder and moved into place with `os.replace`, so a crash or a
signal mid-write leaves the previous checkpoint intact. Loading refuses, with a
`ValueError` that says why, a file that is corrupt, from another configuration, or whose
tree does not match.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile

import jax
import numpy as np

FORMAT = "trijax-checkpoint-1"


def fingerprint(config: dict) -> str:
    """A stable hash of a JSON-serialisable configuration."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


def atomic_write(path: str, write, prefix: str = ".tmp-") -> None:
    """`write(file)` into a temporary file next to `path`, synced, then moved into place with
    `os.replace` (atomic on POSIX): readers see the old file or the new one, never a part."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=os.path.basename(path), dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def save(path: str, tree, config: dict, extra: dict | None = None) -> None:
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    header = {
        "format": FORMAT,
        "fingerprint": fingerprint(config),
        "config": config,
        "treedef": str(treedef),
        "shapes": [list(np.shape(x)) for x in leaves],
        "extra": extra or {},
    }
    arrays = {f"leaf_{i}": np.asarray(x) for i, x in enumerate(leaves)}
    arrays["__header__"] = np.array(json.dumps(header, default=str))
    atomic_write(path, lambda f: np.savez(f, **arrays), prefix=".ckpt-")


def read_header(path: str) -> dict:
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["__header__"]))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise ValueError(f"checkpoint {path} is corrupt or unreadable ({type(e).__name__}: {e}); "
                         f"delete it or choose another output folder") from None
    if header.get("format") != FORMAT:
        raise ValueError(f"checkpoint {path} has unknown format {header.get('format')!r}")
    return header


def load(path: str, like, config: dict):
    """Load a checkpoint into the structure of `like`, checking it belongs to `config`.

    Returns `(tree, extra)`.
    """
    header = read_header(path)
    if header["fingerprint"] != fingerprint(config):
        old = header.get("config", {})
        diff = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
        raise ValueError(
            f"checkpoint {path} was written by a different configuration (differs in: "
            f"{', '.join(diff) or 'unknown'}); refusing to resume it. Use the original options or "
            f"another output folder"
        )
    leaves, treedef = jax.tree_util.tree_flatten(like)
    if header["treedef"] != str(treedef) or len(header["shapes"]) != len(leaves):
        raise ValueError(f"checkpoint {path} does not match the state of this run (tree structure differs)")
    try:
        with np.load(path, allow_pickle=False) as data:
            loaded = [np.array(data[f"leaf_{i}"]) for i in range(len(leaves))]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"checkpoint {path} is corrupt ({type(e).__name__}: {e})") from None
    for i, (a, b) in enumerate(zip(loaded, leaves)):
        if a.shape != np.shape(b) or a.dtype != np.asarray(b).dtype:
            raise ValueError(f"checkpoint {path}: leaf {i} has shape {a.shape} {a.dtype}, "
                             f"expected {np.shape(b)} {np.asarray(b).dtype}")
    return jax.tree_util.tree_unflatten(treedef, loaded), header.get("extra", {})
