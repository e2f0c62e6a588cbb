"""Chunked, resumable sweeps (`tj.sweep`): results, interruption and resumption, refusal."""

import json
import os

import jax
import numpy as np
import pytest

import trijax as tj

from helpers import near_limit_gaits, random_gait

ROBOT = tj.Robot(0.1, "rpy")
COUNT, CHUNK = 23, 8  # three chunks, the last one short (padded internally)


@pytest.fixture(scope="module")
def gaits():
    rng = np.random.default_rng(5)
    return tj.stack_gaits([random_gait(rng, harmonics=2, amplitude=0.15) for _ in range(COUNT)])


def efficiency(summary):
    return {"net": summary.net, "eta": summary.speed_per_power, "omega": summary.mean.omega}


def test_sweep_refines_where_the_estimate_asks(tmp_path):
    """A sweep's default refines chunk by chunk inside its program (`period_summary`'s
    `refine`): two chunks of the near-contact and near-degenerate gaits. The first holds
    none that needs it and keeps the fixed default's numbers; the second is refined, and
    all are within 1e-9 of 2048 nodes, where the fixed default misses by more than 1e-8."""
    g = near_limit_gaits(0.1)
    out = tj.sweep(tj.summary_fields("net"), g, ROBOT, tmp_path / "s", chunk=4, progress=False)["net"]
    ref = np.asarray(tj.net_motion(g, ROBOT, nodes=2048))
    fixed = np.asarray(tj.net_motion(g, ROBOT, refine=False))
    scale = np.abs(ref).max(axis=-1)
    assert np.all(np.abs(out - ref).max(axis=-1) / scale < 1e-9)
    assert np.all(np.abs(fixed - ref)[-2:].max(axis=-1) / scale[-2:] > 1e-8)
    np.testing.assert_allclose(out[:4], fixed[:4], rtol=1e-13, atol=1e-17)
    assert tj.read_sweep_manifest(tmp_path / "s")["refine"] is True


class Stop(Exception):
    pass


def stop_after(k):
    def hook(index, results):
        if index == k - 1:
            raise Stop

    return hook


def test_sweep_equals_direct_evaluation(gaits, tmp_path):
    out = tj.sweep(efficiency, gaits, ROBOT, tmp_path / "s", chunk=CHUNK, progress=False)
    direct = tj.period_summary(gaits, ROBOT)
    np.testing.assert_allclose(out["net"], direct.net, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(out["eta"], direct.speed_per_power, rtol=1e-13)
    np.testing.assert_allclose(out["omega"], direct.mean.omega, rtol=1e-13, atol=1e-16)
    assert out["net"].shape == (COUNT, 3)
    files = sorted(os.listdir(tmp_path / "s"))
    assert files == ["chunk_000000.npz", "chunk_000001.npz", "chunk_000002.npz", "manifest.json"]
    manifest = tj.read_sweep_manifest(tmp_path / "s")
    assert manifest["count"] == COUNT and manifest["chunk"] == CHUNK and manifest["model"] == "rpy"
    # summary_fields and a chunk function give the same numbers.
    def chunk_gaits(i):
        return jax.tree_util.tree_map(lambda x: x[i * CHUNK : (i + 1) * CHUNK], gaits)

    fields = tj.sweep(tj.summary_fields("net", "mean.omega"), chunk_gaits, ROBOT, tmp_path / "f",
                      count=COUNT, chunk=CHUNK, progress=False)
    np.testing.assert_allclose(fields["net"], out["net"], rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(fields["mean.omega"], out["omega"], rtol=1e-13, atol=1e-16)


def test_interrupted_sweep_resumes_to_the_same_result(gaits, tmp_path, capsys):
    path = tmp_path / "s"
    with pytest.raises(Stop):
        tj.sweep(efficiency, gaits, ROBOT, path, chunk=CHUNK, on_chunk=stop_after(2))
    assert sorted(f for f in os.listdir(path) if f.startswith("chunk_")) == [
        "chunk_000000.npz", "chunk_000001.npz"]
    assert not [f for f in os.listdir(path) if f.startswith(".tmp")]
    assert not (path / ".lock").exists()  # the interrupted sweep released its folder
    with pytest.raises(ValueError, match="incomplete: 1 of 3"):
        tj.load_sweep(path)
    seen = []
    resumed = tj.sweep(efficiency, gaits, ROBOT, path, chunk=CHUNK, on_chunk=lambda i, r: seen.append(i))
    assert seen == [2]  # only the missing chunk is computed
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "23/23 gaits" in err and "chunk 3/3" in err
    whole = tj.sweep(efficiency, gaits, ROBOT, tmp_path / "whole", chunk=CHUNK, progress=False)
    for k in whole:
        np.testing.assert_array_equal(resumed[k], whole[k])
    # A finished sweep is only loaded.
    again = tj.sweep(efficiency, gaits, ROBOT, path, chunk=CHUNK, progress=False,
                     on_chunk=lambda i, r: seen.append(i))
    assert seen == [2]
    np.testing.assert_array_equal(again["net"], whole["net"])


def test_mismatching_manifest_is_refused(gaits, tmp_path):
    path = tmp_path / "s"
    tj.sweep(efficiency, gaits, ROBOT, path, chunk=CHUNK, progress=False)
    before = {f: os.path.getmtime(path / f) for f in os.listdir(path)}
    fewer = jax.tree_util.tree_map(lambda x: x[:20], gaits)
    other = jax.tree_util.tree_map(lambda x: x[::-1], gaits)
    cases = [
        (dict(gaits=fewer), "count: 23 there, 20 here"),
        (dict(chunk=4), "chunk: 8 there, 4 here"),
        (dict(fn=tj.summary_fields("net")), "function"),
        (dict(robot=tj.Robot(0.1, "oseen")), "model: 'rpy' there, 'oseen' here"),
        (dict(robot=tj.Robot(0.05, "rpy")), "radius"),
        (dict(gaits=other), "gaits"),
    ]
    for change, message in cases:
        args = dict(fn=efficiency, gaits=gaits, robot=ROBOT, chunk=CHUNK) | change
        with pytest.raises(ValueError, match=message):
            tj.sweep(args["fn"], args["gaits"], args["robot"], path, chunk=args["chunk"], progress=False)
    with pytest.raises(ValueError, match="resume=True"):
        tj.sweep(efficiency, gaits, ROBOT, path, chunk=CHUNK, resume=False, progress=False)
    assert {f: os.path.getmtime(path / f) for f in os.listdir(path)} == before  # untouched
    with pytest.raises(ValueError, match="pass name="):
        tj.sweep(lambda s: {"net": s.net}, gaits, ROBOT, tmp_path / "l", chunk=CHUNK)
    # A corrupt manifest is refused too.
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "manifest.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a trijax sweep manifest"):
        tj.sweep(efficiency, gaits, ROBOT, tmp_path / "bad", chunk=CHUNK, progress=False)


def test_sweep_input_errors(gaits, tmp_path):
    with pytest.raises(ValueError, match="count="):
        tj.sweep(efficiency, lambda i: gaits, ROBOT, tmp_path / "a", chunk=CHUNK, name="x")
    with pytest.raises(ValueError, match="must hold 8 gaits, got 23"):
        tj.sweep(efficiency, lambda i: gaits, ROBOT, tmp_path / "b", count=COUNT, chunk=CHUNK, name="x")
    with pytest.raises(ValueError, match="batched Gait"):
        tj.sweep(efficiency, tj.generic_gait(0.1), ROBOT, tmp_path / "c")


def test_sweep_of_large_chunks_split_over_host_threads(tmp_path, monkeypatch):
    """Chunks of 2048 gaits run as two parts of 1024 on two host threads (`_core/_streams.py`):
    the numbers are the unsplit map's to rounding, and an invalid gait of the second part of
    the second chunk is named by its index in the sweep after the first chunk is written."""
    from trijax._core import _streams

    chunk = 2 * _streams.MIN_ROWS_PER_STREAM
    count = chunk + 1030  # the second chunk padded
    rng = np.random.default_rng(9)
    raw = tj.Gait(np.ones((count, 3)), rng.normal(size=(count, 3, 2)), rng.normal(size=(count, 3, 2)))
    gaits = raw.with_amplitude(0.15)
    monkeypatch.setenv("TRIJAX_STREAMS", "1")
    direct = tj.period_summary(gaits, ROBOT, refine=False)
    monkeypatch.setenv("TRIJAX_STREAMS", "2")
    calls = []
    real = _streams.split_rows
    monkeypatch.setattr("trijax._scale._sweep.split_rows", lambda *a, **k: calls.append(k["parts"]) or real(*a, **k))
    out = tj.sweep(efficiency, gaits, ROBOT, tmp_path / "s", chunk=chunk, nodes=tj.default_nodes(2), progress=False)
    assert calls == [2, 2]
    np.testing.assert_allclose(out["net"], direct.net, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(out["eta"], direct.speed_per_power, rtol=1e-10)
    bad_row = chunk + 1027  # the second part of the second chunk (rows 1024-2047 of it)
    cos = np.array(gaits.cos)
    cos[bad_row, 2, 0] = 0.9  # side m dips below 2R
    bad = tj.Gait(gaits.mean, cos, gaits.sin)
    with pytest.raises(ValueError, match=rf"gait {bad_row} of the sweep"):
        tj.sweep(efficiency, bad, ROBOT, tmp_path / "bad", chunk=chunk, nodes=tj.default_nodes(2), progress=False)
    assert sorted(f for f in os.listdir(tmp_path / "bad") if f.startswith("chunk_")) == ["chunk_000000.npz"]
