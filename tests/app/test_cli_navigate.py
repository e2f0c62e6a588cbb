"""`trijax navigate`, in-process: one run (result.json, gait files, figure) and one-line errors."""

import json

import numpy as np
import pytest

import trijax as tj
from trijax._app._cli import main


def test_navigate_end_to_end(tmp_path, capsys):
    out = tmp_path / "nav"
    # The target, starts and steps of tests/nav/test_plan.py and experiments/navigation.py
    # (the baseline's periods): the plan program they compile is this one.
    rc = main(["--no-compile-cache", "navigate", "--target", "0.002,0.001,0.3", "--starts", "3", "--steps", "60",
               "--quiet", "--out", str(out)])
    assert rc == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["reached"] and doc["periods"] == doc["baseline"]["periods"] == len(doc["gaits"])
    assert doc["miss_position"] <= 1e-5 and doc["miss_angle"] <= 1e-4
    # The stored gaits reproduce the reached pose (an independent product of their maps).
    robot = tj.Robot(doc["robot"]["radius"], doc["robot"]["model"])
    pose = np.zeros(3)
    for g in doc["gaits"]:
        pose = np.asarray(tj.compose_motions(pose, tj.net_motion(tj.Gait(g["mean"], g["cos"], g["sin"]), robot)))
    np.testing.assert_allclose(pose, doc["target"], atol=1e-5)
    assert doc["baseline"]["energy"] > 0 and (out / "path.png").stat().st_size > 0
    # The animation: a GIF of the stated frames (4 per period and the end), the robot moving.
    from PIL import Image, ImageChops

    assert "path.gif" in doc["files"] and doc["animation"]["file"] == "path.gif"
    with Image.open(out / "path.gif") as gif:
        assert gif.n_frames == doc["animation"]["frames"] == 1 + 4 * len(doc["animation"]["periods_shown"])
        assert gif.n_frames <= 200
        gif.seek(0)
        first = gif.convert("RGB")
        gif.seek(gif.n_frames - 1)
        last = gif.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None
    assert tj.load_gait(out / "library" / "fastest.json").provenance["primitive"] == "fastest"


def test_navigate_errors_are_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:  # argparse: before any work
        main(["navigate", "--target", "1,2,3,4"])
    assert e.value.code == 2
    for argv, flag in ((["--target", "0.001,0", "--eps", "0.4"], "--eps"),
                       (["--target", "0.001,0", "--units", "L=100um,f=30Hz"], "--units")):
        assert main(["navigate", *argv, "--out", str(tmp_path / "x")]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 3 and "--target" in errs[0] and "--eps" in errs[1] and "--units" in errs[2]
    assert all(line.startswith(("trijax", "usage")) for line in errs)
