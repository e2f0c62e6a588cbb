"""Gait files (`_io/_gaitfile.py`): exact round trips, results read back, damaged files named."""

import json

import numpy as np
import pytest

import trijax as tj


def test_round_trips_are_exact(tmp_path):
    gait, robot = tj.generic_gait(0.13), tj.Robot(0.07, "oseen")
    saved = tj.save_gait(tmp_path / "g.json", gait, robot, provenance={"made_by": "test"})
    back = tj.load_gait(saved)
    for a, b in zip((gait.mean, gait.cos, gait.sin), (back.gait.mean, back.gait.cos, back.gait.sin)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # JSON floats round-trip exactly
    assert back.robot.model.name == "oseen" and float(back.robot.radius) == 0.07
    assert back.provenance == {"made_by": "test"}
    batch = tj.random_gaits(__import__("jax").random.PRNGKey(0), 7, eps=0.2)
    back = tj.load_gait(tj.save_gait(tmp_path / "b.npz", batch))
    assert back.robot is None and back.gait.batch_shape == (7,)
    np.testing.assert_array_equal(np.asarray(back.gait.sin), np.asarray(batch.sin))
    with pytest.raises(ValueError, match="save it as .npz"):
        tj.save_gait(tmp_path / "b.json", batch)
    with pytest.raises(ValueError, match=r"ends in .json \(one gait\) or .npz"):
        tj.save_gait(tmp_path / "g.txt", gait)


def test_a_result_file_feeds_back(tmp_path):
    gait = tj.isosceles_gait(0.1)
    result = {"status": "converged", "objective": "efficiency", "gait": {
        "mean": np.asarray(gait.mean).tolist(), "cos": np.asarray(gait.cos).tolist(),
        "sin": np.asarray(gait.sin).tolist()}, "robot": {"model": "rpy", "radius": 0.1, "delta": 0.075}}
    (tmp_path / "result.json").write_text(json.dumps(result))
    back = tj.load_gait(tmp_path / "result.json")
    np.testing.assert_array_equal(np.asarray(tj.net_motion(back.gait, back.robot)),
                                  np.asarray(tj.net_motion(gait, tj.Robot(0.1, "rpy"))))
    assert back.provenance["objective"] == "efficiency"


def test_damaged_or_foreign_files_are_named(tmp_path):
    good = tj.save_gait(tmp_path / "g.npz", tj.generic_gait(0.1))
    raw = open(good, "rb").read()
    open(tmp_path / "cut.npz", "wb").write(raw[: len(raw) // 2])
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "other.json").write_text(json.dumps({"hello": 1}))
    (tmp_path / "list.json").write_text("[1, 2]")
    doc = json.loads(open(tj.save_gait(tmp_path / "g.json", tj.generic_gait(0.1))).read())
    doc["sin"][1][0] = float("nan")  # json writes and reads NaN
    (tmp_path / "nan.json").write_text(json.dumps(doc))
    # Before 2026-12-25: numpy's message without the file for text, NaN for null, a ragged
    # list a bare numpy error, and a provenance that is not an object was returned as it was.
    damaged = {"text.json": ("mean", "abc"), "null.json": ("cos", None),
               "ragged.json": ("cos", [[0.1], [0.1, 0.2], [0.0]]), "prov.json": ("provenance", [1])}
    for name, (field, value) in damaged.items():
        broken = json.loads(json.dumps(doc))
        broken["sin"][1][0] = 0.0
        broken[field] = value
        (tmp_path / name).write_text(json.dumps(broken))
    for name, match in (("cut.npz", "not a readable trijax gait file"), ("bad.json", "not a readable JSON"),
                        ("other.json", "no gait entry"), ("list.json", "not an object"), ("missing.json", "no gait file"),
                        ("nan.json", "non-finite gait coefficients in 'sin'"),
                        ("text.json", "the gait's 'mean' is not an array of numbers"),
                        ("null.json", "the gait's 'cos' is not an array of numbers"),
                        ("ragged.json", "the gait's 'cos' is not an array of numbers"),
                        ("prov.json", "the provenance entry is a list, not an object")):
        with pytest.raises(ValueError, match=match) as err:
            tj.load_gait(tmp_path / name)
        assert name in str(err.value)


def test_a_gait_that_could_not_be_loaded_back_is_not_written(tmp_path):
    # `load_gait` refuses non-finite coefficients; before 2026-12-24 `save_gait` wrote them.
    g = tj.generic_gait(0.1)
    bad = tj.Gait(g.mean, g.cos.at[0, 1].set(float("nan")), g.sin)
    for name in ("g.json", "g.npz"):
        with pytest.raises(ValueError, match=r"^save_gait: non-finite value in gait\.cos; nothing written$"):
            tj.save_gait(tmp_path / name, bad)
        assert not (tmp_path / name).exists()
