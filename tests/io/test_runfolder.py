"""Run folders: manifest (refuse or resume), lock, atomic writes, checkpoints."""

import hashlib
import json
import os
import socket
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from trijax._io import _runfolder
from trijax._io._runfolder import RunFolder, RunFolderBusy, atomic_write

OPTIONS = {"space": {"eps_max": 0.1, "harmonics": 2}, "seed": 3, "name": "a"}


def folder(path, options=OPTIONS, kind="optimize"):
    return RunFolder(path, kind, options, claims=("checkpoint-",))


def snapshot(path):
    return {f: (path / f).read_bytes() for f in sorted(os.listdir(path))}


def test_fingerprint_is_canonical():
    assert _runfolder.fingerprint({"a": 1, "b": [1.5, 2]}) == _runfolder.fingerprint({"b": [1.5, 2], "a": 1})
    assert _runfolder.fingerprint({"a": 1}) != _runfolder.fingerprint({"a": 1.5})
    assert _runfolder.fingerprint({"a": np.float64(0.25)}) == _runfolder.fingerprint({"a": 0.25})


def test_new_folder_gets_a_manifest_then_resumes_or_refuses(tmp_path):
    with folder(tmp_path / "r").open(resume=False) as f:
        assert not f.resumed and (tmp_path / "r" / ".lock").exists()
    assert not (tmp_path / "r" / ".lock").exists()
    manifest = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert manifest["kind"] == "optimize" and manifest["options"] == OPTIONS
    assert manifest["version"] == _runfolder.VERSION and manifest["fingerprint"] == _runfolder.fingerprint(OPTIONS)
    assert {"trijax", "jax", "equinox", "optax", "python"} <= set(manifest["versions"])
    before = snapshot(tmp_path / "r")
    with pytest.raises(ValueError, match="already holds this run and is never overwritten: pass resume=True"):
        folder(tmp_path / "r").open(resume=False)
    with folder(tmp_path / "r").open(resume=True) as f:
        assert f.resumed
    other = dict(OPTIONS, seed=4, space={"eps_max": 0.12, "harmonics": 2})
    with pytest.raises(ValueError, match=r"different configuration \(seed: 3 there, 4 here; "
                                         r"space.eps_max: 0.1 there, 0.12 here\)"):
        folder(tmp_path / "r", other).open(resume=True)
    with pytest.raises(ValueError, match="not a trijax sweep manifest: it describes a 'optimize' run"):
        folder(tmp_path / "r", kind="sweep").open(resume=True)
    assert snapshot(tmp_path / "r") == before  # refused folders are not written to


def test_foreign_files_and_bad_manifests_are_refused(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "checkpoint-main.eqx").write_bytes(b"old")
    with pytest.raises(ValueError, match="holds checkpoint-main.eqx but no manifest.json"):
        folder(tmp_path / "a").open(resume=True)
    assert os.listdir(tmp_path / "a") == ["checkpoint-main.eqx"]
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "manifest.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a trijax run manifest"):
        folder(tmp_path / "b").open(resume=True)
    (tmp_path / "b" / "manifest.json").write_text(json.dumps({"format": "trijax-run", "version": 99, "kind": "optimize"}))
    with pytest.raises(ValueError, match="format version 99"):
        folder(tmp_path / "b").open(resume=True)


def write_lock(path, pid, host):
    path.mkdir(exist_ok=True)
    (path / ".lock").write_text(json.dumps({"pid": pid, "host": host, "since": "then"}))


def dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    host = socket.gethostname()
    with folder(tmp_path / "r").open(resume=False):
        with pytest.raises(RunFolderBusy, match=f"in use by pid {os.getpid()} on host {host} .*(this process)"):
            folder(tmp_path / "r").open(resume=True)
    # Another live process holds the lock: refused, and its lock is left alone.
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        write_lock(tmp_path / "r", sleeper.pid, host)
        with pytest.raises(RunFolderBusy, match=f"in use by pid {sleeper.pid} on host {host}"):
            folder(tmp_path / "r").open(resume=True)
        assert json.loads((tmp_path / "r" / ".lock").read_text())["pid"] == sleeper.pid
    finally:
        sleeper.kill()
        sleeper.wait()
    # A lock from a process that is gone, on this host, is taken over ...
    write_lock(tmp_path / "r", dead_pid(), host)
    with folder(tmp_path / "r").open(resume=True) as f:
        assert json.loads((tmp_path / "r" / ".lock").read_text())["pid"] == os.getpid() and f.resumed
    # ... one from another host is not judged (its pid means nothing here).
    write_lock(tmp_path / "r", dead_pid(), host + "-elsewhere")
    with pytest.raises(RunFolderBusy, match=f"on host {host}-elsewhere"):
        folder(tmp_path / "r").open(resume=True)


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    target = tmp_path / "x.bin"
    atomic_write(target, lambda f: f.write(b"first"))

    def broken(f):
        f.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, broken)
    assert target.read_bytes() == b"first" and os.listdir(tmp_path) == ["x.bin"]


def state_tree():
    params = {"coef": jnp.arange(12.0).reshape(2, 3, 2) / 7}
    opt = optax.inject_hyperparams(optax.adam)(learning_rate=0.05)
    return {"params": params, "opt": opt.init(params), "done": jnp.array([True, False]),
            "step": jnp.asarray(7, jnp.int32), "key": jax.random.PRNGKey(3)}


def test_checkpoints_round_trip_and_refuse_what_does_not_match(tmp_path):
    tree = state_tree()
    with folder(tmp_path / "r").open(resume=False) as f:
        f.save_tree("checkpoint-main.eqx", tree, {"history": [{"step": 1}]})
    like = jax.tree_util.tree_map(jnp.zeros_like, tree)
    with folder(tmp_path / "r").open(resume=True) as f:
        back, extra = f.load_tree("checkpoint-main.eqx", like)
    assert extra == {"history": [{"step": 1}]}
    assert jax.tree_util.tree_structure(back) == jax.tree_util.tree_structure(tree)
    for a, b in zip(jax.tree_util.tree_leaves(back), jax.tree_util.tree_leaves(tree)):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    with open(tmp_path / "r" / "checkpoint-main.eqx", "rb") as fh:
        first, header = json.loads(fh.readline()), json.loads(fh.readline())
    assert first["format"] == "trijax-checkpoint" and "treedef" not in header and "jax" in header["versions"]
    with folder(tmp_path / "r").open(resume=True) as f:
        wrong = dict(like, done=jnp.zeros(3, bool))
        with pytest.raises(ValueError, match="does not match the state of this run"):
            f.load_tree("checkpoint-main.eqx", wrong)
    # A checkpoint copied in from another run's folder is refused on the fingerprint.
    with folder(tmp_path / "s", dict(OPTIONS, seed=9)).open(resume=False) as f:
        f.save_tree("checkpoint-main.eqx", tree)
    os.replace(tmp_path / "s" / "checkpoint-main.eqx", tmp_path / "r" / "checkpoint-main.eqx")
    with folder(tmp_path / "r").open(resume=True) as f:
        with pytest.raises(ValueError, match="different configuration"):
            f.load_tree("checkpoint-main.eqx", like)
    # Another format version, and a truncated file.
    data = (tmp_path / "r" / "checkpoint-main.eqx").read_bytes()
    first, line, rest = data.split(b"\n", 2)
    body = json.dumps(dict(json.loads(line), version=0)).encode() + b"\n" + rest  # as another trijax wrote it
    first = json.dumps(dict(json.loads(first), sha256=hashlib.sha256(body).hexdigest())).encode()
    (tmp_path / "r" / "checkpoint-main.eqx").write_bytes(first + b"\n" + body)
    with folder(tmp_path / "r").open(resume=True) as f:
        with pytest.raises(ValueError, match="format version 0"):
            f.load_tree("checkpoint-main.eqx", like)
    with folder(tmp_path / "r").open(resume=True) as f:
        f.save_tree("checkpoint-main.eqx", tree)
        data = (tmp_path / "r" / "checkpoint-main.eqx").read_bytes()
        (tmp_path / "r" / "checkpoint-main.eqx").write_bytes(data[: len(data) - 40])
        with pytest.raises(ValueError, match="corrupt"):
            f.load_tree("checkpoint-main.eqx", like)


def test_a_block_that_fails_before_writing_leaves_no_manifest(tmp_path):
    # A failed start must not refuse the corrected rerun; a run that wrote something keeps
    # its manifest (its files are its own).
    with pytest.raises(RuntimeError):
        with folder(tmp_path / "new").open(resume=False):
            raise RuntimeError("bad start")
    assert not (tmp_path / "new").exists()  # created by the block, removed again
    with pytest.raises(RuntimeError):
        with folder(tmp_path / "kept").open(resume=False) as f:
            f.write_json("checkpoint-main.json", {"step": 1})
            raise RuntimeError("interrupted")
    assert sorted(os.listdir(tmp_path / "kept")) == ["checkpoint-main.json", "manifest.json"]
    with pytest.raises(ValueError, match="never overwritten"):
        folder(tmp_path / "kept").open(resume=False)
