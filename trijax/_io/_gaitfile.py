"""Gaits in and out of files: `save_gait`, `load_gait`.

Two formats, chosen by the file's suffix:

- **JSON** (`.json`, one gait): `{"format": "trijax-gait-1", "mean": [3], "cos": [3][H],
  "sin": [3][H], "robot": {"radius", "model"} or null, "provenance": {...}, "versions":
  {...}}`, readable by people and other tools;
- **npz** (`.npz`, any batch): arrays `mean`, `cos`, `sin` with the batch axes, and the same
  header as a JSON string in `header`.

`load_gait` also reads the `result.json` of a `trijax optimize` run and the `summary.json`
of `trijax simulate` (their `"gait"` and `"robot"` entries), so a result feeds straight back
into the simulator or a warm start. Files are written atomically (`_runfolder.atomic_write`).
"""

from __future__ import annotations

import io
import json
import os
from typing import NamedTuple

import numpy as np

from .. import _checks as checks
from .._core._gait import Gait
from .._core._robot import Robot
from ._runfolder import atomic_write, software_versions

FORMAT = "trijax-gait-1"


class SavedGait(NamedTuple):
    """What a gait file holds: the gait, the robot it was made for (or `None`), and its
    provenance (free-form metadata: who made it, how)."""

    gait: Gait
    robot: Robot | None
    provenance: dict


def _robot_entry(robot: Robot | None):
    if robot is None:
        return None
    return {"radius": float(np.asarray(robot.radius)), "model": robot.model.name, **robot.structure_options()}


def save_gait(path, gait: Gait, robot: Robot | None = None, *, provenance: dict | None = None) -> str:
    """Write `gait` (and the `robot` it is meant for) to `path`: JSON for one gait
    (`.json`), npz for one or a batch (`.npz`). Returns the path."""
    if not isinstance(gait, Gait):
        raise ValueError(f"save_gait needs a trijax.Gait, got {type(gait).__name__}")
    if robot is not None and not isinstance(robot, Robot):
        raise ValueError(f"robot must be a trijax.Robot or None, got {type(robot).__name__}")
    path = checks.path("save_gait: path", path)
    if not (provenance is None or isinstance(provenance, dict)):
        raise ValueError(f"provenance must be a dict (JSON values) or None, got {type(provenance).__name__}")
    header = {"format": FORMAT, "robot": _robot_entry(robot), "provenance": dict(provenance or {}),
              "versions": software_versions()}
    mean, cos, sin = (np.asarray(x, dtype=np.float64) for x in (gait.mean, gait.cos, gait.sin))
    for name, x in (("mean", mean), ("cos", cos), ("sin", sin)):
        if not np.isfinite(x).all():  # `load_gait` refuses such a file: it would be lost work
            raise ValueError(f"save_gait: non-finite value in gait.{name}; nothing written")
    if path.endswith(".npz"):
        def write(f):
            np.savez(f, mean=mean, cos=cos, sin=sin, header=np.array(json.dumps(header, default=str)))
    elif path.endswith(".json"):
        if gait.batch_shape:
            raise ValueError(f"a JSON gait file holds one gait; this is a batch {gait.batch_shape}: save it as .npz")
        doc = dict(header, mean=mean.tolist(), cos=cos.tolist(), sin=sin.tolist())

        def write(f):
            f.write(json.dumps(doc, indent=1, default=str).encode())
    else:
        raise ValueError(f"a gait file ends in .json (one gait) or .npz (any batch), got {path!r}")
    atomic_write(path, write)
    return path


def _gait_from(entry, where: str) -> Gait:
    try:
        raw = {name: entry[name] for name in ("mean", "cos", "sin")}
    except (KeyError, TypeError) as e:
        raise ValueError(f"{where}: no gait coefficients (mean, cos, sin) found ({type(e).__name__}: {e})") from None
    fields = {}
    for name, x in raw.items():
        try:  # numpy reads `null` as NaN, and names neither the file nor the field for text
            if x is None:
                raise TypeError
            fields[name] = np.asarray(x, float)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: the gait's {name!r} is not an array of numbers (a damaged file?)") from None
        if not np.isfinite(fields[name]).all():
            raise ValueError(f"{where}: non-finite gait coefficients in {name!r} (a damaged file?)")
    try:
        return Gait(fields["mean"], fields["cos"], fields["sin"])
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _provenance_from(entry, where: str) -> dict:
    if entry is None:
        return {}
    if not isinstance(entry, dict):  # `save_gait` writes a dict only
        raise ValueError(f"{where}: the provenance entry is a {type(entry).__name__}, not an object (a damaged file?)")
    return entry


def _robot_from(entry, where: str) -> Robot | None:
    if not entry:
        return None
    try:
        return Robot(float(entry["radius"]), entry["model"], **Robot.structure_from(entry))
    except (KeyError, TypeError) as e:
        raise ValueError(f"{where}: the robot entry is incomplete ({type(e).__name__}: {e})") from None


def load_gait(path) -> SavedGait:
    """Read a gait file written by `save_gait`, a `trijax optimize` `result.json` or a
    `trijax simulate` `summary.json`: `(gait, robot, provenance)`. A file that is none of
    these is refused with a `ValueError` that says why."""
    path = checks.path("load_gait: path", path)
    if not os.path.isfile(path):
        raise ValueError(f"no gait file at {path!r}")
    if path.endswith(".npz"):
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data["header"]))
                arrays = {k: np.array(data[k]) for k in ("mean", "cos", "sin")}
        except Exception as e:  # any decoder failure is the file's, not a bug
            raise ValueError(f"{path}: not a readable trijax gait file ({type(e).__name__}: {e})") from None
        if header.get("format") != FORMAT:
            raise ValueError(f"{path}: unknown gait file format {header.get('format')!r}")
        return SavedGait(_gait_from(arrays, path), _robot_from(header.get("robot"), path),
                         _provenance_from(header.get("provenance"), path))
    try:
        with open(path, "rb") as f:
            doc = json.load(io.TextIOWrapper(f, encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable JSON gait file ({type(e).__name__}: {e})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: not a gait file (a JSON {type(doc).__name__}, not an object)")
    if doc.get("format") == FORMAT:
        return SavedGait(_gait_from(doc, path), _robot_from(doc.get("robot"), path),
                         _provenance_from(doc.get("provenance"), path))
    if isinstance(doc.get("gait"), dict):  # result.json of optimize, summary.json of simulate
        provenance = {k: doc[k] for k in ("objective", "status", "seed", "gait_name", "eps") if k in doc}
        provenance["source"] = os.path.basename(path)
        return SavedGait(_gait_from(doc["gait"], path), _robot_from(doc.get("robot"), path), provenance)
    raise ValueError(f"{path}: not a trijax gait file, result.json or summary.json (no gait entry)")
