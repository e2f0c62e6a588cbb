"""Command line: `trijax simulate ...`, `trijax optimize ...` and `trijax navigate ...`
(`python -m trijax`).

**One source of defaults.** The options of `trijax optimize` are the fields of the API's
objects: every `OptimizeConfig` field is a flag (`learning_rate` is `--lr`), checked by the
same rule (`FIELD_RULES`); the problem's and the gait space's flags take their defaults from
the signatures of `Problem` and `GaitSpace`. A value comes from, in this order: the command
line, the `--config` file, the `--init` gait file (its mean, harmonic count and robot), the
API's default. Every run writes the values it used to `config.json` in its folder, which
`--config` reads back (TOML on Python >= 3.11, JSON always).

**Errors.** A user's mistake (a bad value, an unreadable or unwritable file, a request too
big for this machine's memory, estimated before anything is allocated) ends in one line
naming the flag, exit status 2; anything else is a bug and shows its traceback with a
request to report it.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import os
import re
import sys

ISSUES = "the trijax maintainers (the issue tracker of the repository you installed it from)"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


# -- argument types ------------------------------------------------------------------------
def _number(kind, what, ok, unparsable=None):
    """An argparse type: `kind(text)`, finite, and `ok(value)`; else a one-line error."""

    def parse(text):
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {unparsable or what}, got {text!r}") from None
        if not ((kind is int or math.isfinite(value)) and ok(value)):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


def _interval(lo, hi, lo_open=True, hi_open=False, kind=float, note=""):
    lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
    what = f"{'an integer' if kind is int else 'a number'} in {lb}{lo:g}, {hi:g}{rb}{note}"

    def ok(v):
        return (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)

    return _number(kind, what, ok)


def _field(name):
    """The argparse type of `OptimizeConfig.<name>`: its own rule (`FIELD_RULES`)."""
    from .._optim._optimize import FIELD_RULES, OptimizeConfig

    ok, what = FIELD_RULES[name]
    kind = {int: int, float: float}.get(type(getattr(OptimizeConfig(), name)), int)

    def parse(text):
        try:
            value = kind(text)
        except (ValueError, OverflowError):
            value = None
        if value is None or not ok(value):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


def _mean_type(text):
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != 3 or not all(math.isfinite(v) and 0 < v <= 1e6 for v in vals):
        raise argparse.ArgumentTypeError(f"expected three comma-separated positive side lengths, got {text!r}")
    return vals


_LENGTHS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "micron": 1e-6, "nm": 1e-9}
_FREQUENCIES = {"hz": 1.0, "khz": 1e3, "mhz": 1e-3}


def _units_type(text):
    """`--units`: a size and a stroke frequency, e.g. `10um,30Hz` (a bare size is the sphere
    radius R), `R=10um,f=30Hz`, `L=100um,omega=190`, optional `eta=1e-3` (Pa s) and `T=293`
    (K); water at 20 C by default."""
    spec = {}
    for token in [t.strip() for t in text.split(",") if t.strip()]:
        key, _, value = token.rpartition("=")
        match = re.fullmatch(r"([-+0-9.eE]+)\s*([A-Za-zµ/]*)", value)
        if not match:
            raise argparse.ArgumentTypeError(f"cannot read {token!r} (expected e.g. 10um,30Hz or R=10um,f=30Hz)")
        try:
            number = float(match.group(1))
        except ValueError:
            raise argparse.ArgumentTypeError(f"cannot read the number in {token!r}") from None
        unit = match.group(2)
        key = key.strip()
        if not key:
            key = "R" if unit in _LENGTHS else "f" if unit.lower() in _FREQUENCIES else ""
        if key in ("R", "L"):
            if unit not in _LENGTHS:
                raise argparse.ArgumentTypeError(f"{token!r}: a length needs a unit of {', '.join(_LENGTHS)}")
            number *= _LENGTHS[unit]
        elif key == "f":
            if unit.lower() not in _FREQUENCIES:
                raise argparse.ArgumentTypeError(f"{token!r}: a frequency needs a unit (Hz, kHz)")
            number *= _FREQUENCIES[unit.lower()]
        elif key in ("omega", "eta", "T"):
            if unit and not (key == "omega" and unit in ("rad/s", "1/s")):
                raise argparse.ArgumentTypeError(f"{token!r}: omega in rad/s, eta in Pa s, T in K (no unit)")
        else:
            raise argparse.ArgumentTypeError(f"cannot read {token!r}: give a size (R= or L=, e.g. 10um), a frequency "
                                             "(f=30Hz or omega=...), optionally eta= (Pa s) and T= (K)")
        if not (math.isfinite(number) and number > 0) or key in spec:
            raise argparse.ArgumentTypeError(f"{token!r}: expected a positive number, given once")
        spec[key] = number
    if ("R" in spec) == ("L" in spec) or ("f" in spec) == ("omega" in spec):
        raise argparse.ArgumentTypeError(f"expected one size (R or L) and one frequency (f or omega), got {text!r}")
    spec["text"] = text
    return spec


def _make_units(spec, robot, gait=None):
    from .._core._units import ROOM_TEMPERATURE, WATER_20C, Units

    if spec is None:
        return None
    return Units.of(robot, radius=spec.get("R"), length=spec.get("L"), frequency=spec.get("f"),
                    omega=spec.get("omega"), gait=gait, viscosity=spec.get("eta", WATER_20C),
                    temperature=spec.get("T", ROOM_TEMPERATURE))


_positive = _interval(0.0, 1e300)
_amplitude = _interval(0.0, 1.0, hi_open=True)
_radius = _interval(0.0, 1e3, note=" (units of L)")


def _robot_args(p):
    from .._core._models import MODELS
    from .._core._robot import DEFAULT_DELTA, DEFAULT_RADIUS

    p.add_argument("--model", choices=MODELS, default=None, help="hydrodynamic model (default rpy)")
    p.add_argument("--spin", choices=("free", "body", "body-mean", "rod"), default=None,
                   help="how the spheres turn: free (default), glued to the body frame (which follows sphere 1), "
                        "glued to the rods' mean orientation (the same for every labelling), or each to a rod (l, m, k)")
    p.add_argument("--rods", type=_rods_type, default=None, metavar="R1,R2,R3",
                   help="with --spin rod: the rod each of spheres 1, 2, 3 is fixed to (sphere 1: k or l, 2: l or m, "
                        "3: m or k; default l,m,k, the rod leaving each sphere counter-clockwise)")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--radius", type=_radius,
                      help=f"sphere radius R in units of L (default {DEFAULT_RADIUS:.4g} = delta {DEFAULT_DELTA:g})")
    size.add_argument("--delta", type=_interval(0.0, 1e3), help=f"the seed's delta = 3R/(4L) (default {DEFAULT_DELTA:g})")
    p.add_argument("--units", type=_units_type, default=None,
                   help="also print results in SI: sphere radius (or L=side) and stroke frequency, e.g. 10um,30Hz "
                        "(water at 20 C unless eta=, T= are given)")


def _rods_type(text):
    """`--rods k,l,m`: the rods' names, checked by `RodSpin` (one of the two at each sphere)."""
    from .._core._spin import RodSpin

    try:
        return RodSpin(tuple(x.strip() for x in text.split(","))).options()["rods"]
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _make_robot(args, fallback=None):
    from .._core._robot import Robot
    from .._core._spin import BodySpin, RodSpin

    spin, rods = getattr(args, "spin", None), getattr(args, "rods", None)
    if rods is not None:
        if spin not in (None, "rod"):
            raise ValueError(f"--rods: goes with --spin rod, not --spin {spin}")
        spin = RodSpin(rods)
    if args.radius is None and args.delta is None and args.model is None and spin is None and fallback is not None:
        return fallback
    model = "rpy" if args.model is None else args.model
    if spin is None:
        spin = fallback.spin if fallback is not None else "free"
    elif spin == "body-mean":
        spin = BodySpin(frame="mean")
    collinear = fallback.collinear if fallback is not None else False
    try:
        if args.radius is not None:
            return Robot(args.radius, model, spin, collinear)
        if args.delta is None and fallback is not None:
            return Robot(float(fallback.radius), model, spin, collinear)
        delta = {} if args.delta is None else {"delta": args.delta}
        return Robot.from_delta(model=model, spin=spin, collinear=collinear, **delta)
    except ValueError as e:
        raise ValueError(f"--spin/--model: {e}") from None


def _structure_words(robot) -> str:
    """The robot's structure beyond model and radius, for the printed summaries: "" for free
    spheres on a triangle, else ", spin rod (rods l, m, k)", ", collinear" and the like."""
    record = robot.structure_options()
    words = ""
    if "spin" in record:
        words = f", spin {record['spin']}"
        if "rods" in record:
            words += f" (rods {', '.join(record['rods'])})"
        if "frame" in record:
            words += " (rods' mean frame)"
    return words + (", collinear" if robot.collinear else "")


# -- files, memory --------------------------------------------------------------------------
def _check_out(path, flag="--out"):
    """Create the output folder and prove it writable before any work is done."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"{flag}: {path!r} is a file, not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, f".trijax-write-test-{os.getpid()}")
        with open(probe, "w") as f:
            f.write("ok")
        os.remove(probe)
    except OSError as e:
        raise ValueError(f"{flag}: cannot write to {path!r} ({e.strerror or type(e).__name__})") from None


def _load(flag, path):
    from .._io._gaitfile import load_gait

    if os.path.isdir(path):
        raise ValueError(f"{flag}: {path!r} is a folder, not a gait file")
    try:
        return load_gait(path)
    except ValueError as e:
        raise ValueError(f"{flag}: {e}") from None


def memory_bytes() -> int:
    """Physical memory of this machine (0 if unknown)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 0


def _refuse_if_too_big(estimate: float, flag: str, what: str):
    """Refuse a request whose estimated memory exceeds 80% of this machine's, before
    allocating any of it."""
    total = memory_bytes()
    if total and estimate > 0.8 * total:
        raise ValueError(f"{flag}: {what} needs about {estimate / 1e9:.3g} GB of memory (estimate), more than this "
                         f"machine's {total / 1e9:.3g} GB; ask for less")


def _optimize_memory(config, harmonics, n_constraints):
    """Lower estimate of the optimiser's memory in bytes: per start the raw parameters and
    their optimiser state, gradient and constraint rows (`6H` numbers each, about 12 + 4n
    copies), the per-period map's working set (256 gaits at a time, about 400 numbers per
    node), and the history (about 200 bytes a step)."""
    from .._core._period import check_nodes

    nodes = check_nodes(config.nodes, harmonics)
    per_start = 8 * (6 * harmonics * (12 + 4 * n_constraints) + 3 * 32 * harmonics + 64)
    working = 8 * 400 * nodes * min(config.starts, 256)
    return config.starts * per_start + working + 200 * (config.steps + config.refine_steps)


# -- simulate -------------------------------------------------------------------------------
def _simulate_gait(args):
    """`(gait, robot_from_file, label)` for `--gait NAME|FILE` and `--eps`."""
    from .._core._library import SEED_GAITS

    if args.gait in SEED_GAITS:
        eps = 0.1 if args.eps is None else args.eps
        return SEED_GAITS[args.gait](eps), None, f"{args.gait}, eps = {eps:g}"
    if not os.path.exists(args.gait):
        raise ValueError(f"--gait: {args.gait!r} is neither a seed gait ({', '.join(sorted(SEED_GAITS))}) "
                         "nor a gait file (.json, .npz, or a result.json)")
    saved = _load("--gait", args.gait)
    gait = saved.gait
    if gait.batch_shape:
        raise ValueError(f"--gait: {args.gait} holds a batch of {gait.batch_shape} gaits; simulate takes one")
    label = os.path.basename(args.gait)
    if args.eps is not None:
        gait = gait.with_amplitude(args.eps)
        label += f" at eps = {args.eps:g}"
    else:
        label += f", eps = {float(gait.amplitude()):.4g}"
    return gait, saved.robot, label


def _direction(velocity):
    import numpy as np

    v = np.asarray(velocity, float)
    return float(np.arctan2(v[1], v[0])) if np.hypot(*v) > 0 else None


def _si_rows(units, speed, omega, power, radius=None):
    """Rows and JSON of the physical values (`Units`)."""
    rows = [("units", units.describe()),
            ("mean speed (SI)", f"{units.speed_m_per_s(speed) * 1e6:.4g} um/s = {units.speed_body_lengths_per_s(speed):.4g} L/s"),
            ("Omega (SI)", f"{units.rate_rad_per_s(omega):+.4g} rad/s = {math.degrees(units.rate_rad_per_s(omega)):+.4g} deg/s"),
            ("mean power (SI)", f"{units.power_w(power):.4g} W")]
    doc = {"units": {"length_m": units.length, "radius_m": units.radius, "omega_rad_per_s": units.omega,
                     "frequency_hz": units.frequency, "viscosity_pa_s": units.viscosity,
                     "temperature_k": units.temperature},
           "speed_m_per_s": units.speed_m_per_s(speed), "speed_body_lengths_per_s": units.speed_body_lengths_per_s(speed),
           "omega_rad_per_s": units.rate_rad_per_s(omega), "mean_power_w": units.power_w(power),
           "circle_radius_m": None if radius is None else units.length_m(radius)}
    if radius is not None:
        rows.append(("circle radius (SI)", f"{units.length_m(radius) * 1e6:.4g} um"))
    return rows, doc


def _simulate_cmd(args):
    import numpy as np

    from . import _plot
    from .._core._integrate import simulate
    from .._core._period import check_nodes, period_summary
    from .._io._runfolder import atomic_write_json

    gait, file_robot, label = _simulate_gait(args)
    robot = _make_robot(args, fallback=file_robot)
    nodes = check_nodes(args.nodes, gait.harmonics)
    _refuse_if_too_big(8 * 4 * 10 * 128 * args.periods, "--periods", f"a figure of {args.periods} periods")
    _refuse_if_too_big(8 * 300 * nodes, "--nodes", f"{nodes} quadrature nodes")
    units = _make_units(args.units, robot, gait)
    _check_out(args.out)  # before any output: a bad folder must not come after the results
    try:
        summ = period_summary(gait, robot, nodes=args.nodes)
    except ValueError as e:
        raise ValueError(f"--gait {args.gait}" + (f" --eps {args.eps:g}" if args.eps else "")
                         + f" is not a valid stroke of this robot (R = {float(robot.radius):.4g} L; --radius/--delta): "
                         f"{e}") from None
    net, err, mm = np.asarray(summ.net), np.asarray(summ.error), summ.mean
    straight = not np.isfinite(float(mm.radius))
    direction = _direction(mm.velocity)
    rows = [
        ("gait", label),
        ("robot", f"model {robot.model.name}, R = {float(robot.radius):.5g} L, delta = {float(robot.delta(gait)):.4g}"
                  + _structure_words(robot)),
        ("net motion per period", f"dX = {net[0]:+.10e}, dY = {net[1]:+.10e}, dtheta = {net[2]:+.10e}"),
        ("quadrature error bound", f"{float(np.max(err)):.1e}"),
        ("mean velocity (body axes)", f"({mm.velocity[0]:+.6e}, {mm.velocity[1]:+.6e}) L omega"),
        ("mean speed", f"{float(mm.speed):.6e} L omega"),
        ("swimming direction", "none (no translation)" if direction is None else
         f"{math.degrees(direction):+.2f} deg from the body x-axis (centroid to sphere 1) at tau = 0"),
        ("Omega", f"{float(mm.omega):+.6e} omega"),
        ("mean power", f"{float(summ.mean_power):.6e} (6 pi eta R L^2 omega^2)"),
        ("circle radius", "inf (straight)" if straight else f"{float(mm.radius):.6g} L"),
        ("circle centre", "none (straight)" if straight else f"({mm.centre[0]:+.6g}, {mm.centre[1]:+.6g}) L"),
    ]
    si = None
    if units is not None:
        more, si = _si_rows(units, float(mm.speed), float(mm.omega), float(summ.mean_power),
                            None if straight else float(mm.radius))
        rows += more
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    # Write before the figure, so that a failing figure loses nothing.
    summary = {
        "gait_name": args.gait if file_robot is None and not os.path.isfile(args.gait) else os.path.abspath(args.gait),
        "eps": float(gait.amplitude()),
        "gait": {"mean": np.asarray(gait.mean).tolist(), "cos": np.asarray(gait.cos).tolist(),
                 "sin": np.asarray(gait.sin).tolist()},
        "robot": {"model": robot.model.name, "radius": float(robot.radius), "delta": float(robot.delta(gait)),
                  **robot.structure_options()},
        "model": robot.model.name,
        "radius": float(robot.radius),
        "delta": float(robot.delta(gait)),
        "net_motion": [float(x) for x in net],
        "quadrature_error_bound": float(np.max(err)),
        "mean_velocity_body": [float(x) for x in mm.velocity],
        "swimming_direction_body_rad": direction,
        "speed": float(mm.speed),
        "omega": float(mm.omega),
        "mean_power": float(summ.mean_power),
        "radius_of_circle": None if straight else float(mm.radius),
        "circle_centre": None if straight else [float(x) for x in mm.centre],
        "physical": si,
    }
    atomic_write_json(os.path.join(args.out, "summary.json"), summary, indent=2)
    if not args.no_plot:
        traj = simulate(gait, robot, periods=args.periods, compose=True, validate=False)
        centroid = np.asarray(traj.centroid)
        extent = float(np.ptp(centroid, axis=0).max())
        plt = _plot._plt()
        zoom = extent < 0.25  # the centroid's path would be invisible at the robot's scale
        fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(7.0 if zoom else 3.6, 3.4), squeeze=False,
                                 layout="constrained")
        ax = axes[0, 0]
        _plot.plot_trajectory(traj, radius=robot.radius, ax=ax, circle=None if straight else (mm.centre, mm.radius),
                              title=f"{args.periods} periods, {robot.model.name}{_structure_words(robot)}")
        if zoom:
            _plot.plot_centroid_path(traj, ax=axes[0, 1], circle=None if straight else (mm.centre, mm.radius),
                                     title=f"centroid path, zoomed (the path {extent:.2g} L across)")
        paths = _plot.save(fig, os.path.join(args.out, "trajectory"))
        print(f"figure: {paths[0]}")
    print(f"summary: {os.path.join(args.out, 'summary.json')}")
    return 0


# -- optimize: the options are the API's fields -----------------------------------------------
def _api_defaults():
    """Defaults of the optimiser's options, from the API: `OptimizeConfig`'s fields and the
    keyword defaults of `Problem` and `GaitSpace`."""
    from .._optim._objectives import Problem
    from .._optim._optimize import OptimizeConfig
    from .._optim._space import GaitSpace

    out = {f.name: f.default for f in dataclasses.fields(OptimizeConfig)}
    for cls in (Problem, GaitSpace):
        for name, p in inspect.signature(cls.__init__).parameters.items():
            if p.default is not inspect.Parameter.empty and name != "constraints":
                out[name] = p.default
    out["objective"] = inspect.signature(Problem.__init__).parameters["objective"].default
    out["mean"] = list(out["mean"])
    return out


# Problem and GaitSpace keywords, with their flags' types and help.
_PROBLEM_FLAGS = [
    ("direction", _interval(-2 * math.pi, 2 * math.pi, lo_open=False, note=" (radians)"),
     "for speed-along: angle in radians in the body frame, counter-clockwise from the body x-axis (centroid to "
     "sphere 1)"),
    ("zero_rotation", None, "constrain Omega = 0 (a straight swimmer)"),
    ("no_translation", None, "constrain V = 0 (a pure rotor)"),
    ("target_omega", _interval(-1e3, 1e3, lo_open=False), "constrain Omega to this value (units omega)"),
    ("target_radius", _number(float, "a non-zero number of magnitude at most 1e12", lambda v: v != 0 and abs(v) <= 1e12),
     "turn on a circle of this radius (L; > 0 counter-clockwise)"),
    ("min_speed", _interval(0.0, 1e3), "constrain |V| >= this (units L omega)"),
    ("tol", _interval(0.0, 1.0), "constraint tolerance (normalised)"),
]
_SPACE_FLAGS = [
    ("eps_max", _amplitude, "side amplitude bound, fraction of each mean side"),
    ("harmonics", _interval(1, 1000, lo_open=False, kind=int), "harmonics of the gait"),
    ("mean", _mean_type, "mean sides k,l,m"),
    ("free_mean", None, "also optimise the mean shape (perimeter fixed)"),
    ("gap", _interval(0.0, 1e3, lo_open=False), "minimum gap between spheres (L)"),
    ("margin", _interval(0.0, 1.0, lo_open=False, hi_open=True), "triangle margin, fraction of the perimeter"),
]
_CONFIG_HELP = {
    "starts": "number of starts, optimised together", "steps": "step limit of the main phase",
    "learning_rate": "Adam learning rate (decays 1000x over the run)",
    "evaluator": "full model, or a surrogate for fast search (refined on the full model)",
    "refine_steps": "full-model steps after a surrogate search", "refine_top": "starts refined after a surrogate search",
    "nodes": "quadrature nodes of the full model (a multiple of 4, >= 8; default 32 (H + 1), >= 64)",
    "init_scale": "spread of the random starts", "warm_start": "start 0 (or 1) at the closed-form small-amplitude optimum",
    "gtol": "a start is stationary below this gradient norm", "ftol": "... or below this relative loss change",
    "patience": "... for this many steps", "al_every": "steps between multiplier updates",
    "mu0": "initial penalty", "mu_growth": "penalty growth", "mu_max": "largest penalty",
    "checkpoint_every": "steps between checkpoints", "seed": "random seed of the starts",
}
_NOT_CONFIG = ("func", "command", "no_compile_cache", "config", "resume", "quiet", "out")


def _flag(name):
    return "--lr" if name == "learning_rate" else "--" + name.replace("_", "-")


def _optimize_args(opt):
    from .._optim._evaluators import EVALUATORS
    from .._optim._objectives import OBJECTIVES
    from .._optim._optimize import OptimizeConfig
    from .._optim._solvers import OPTIMIZERS

    d = _api_defaults()
    opt.add_argument("--objective", choices=OBJECTIVES, default=None,
                     help=f"what to maximise (efficiency = mean speed / mean power; power is minimised; "
                          f"default {d['objective']})")
    for name, kind, text in _PROBLEM_FLAGS:
        if kind is None:
            opt.add_argument(_flag(name), dest=name, action="store_true", default=None, help=text)
        else:
            default = "" if d.get(name) is None else f" (default {d[name]:g})"
            opt.add_argument(_flag(name), dest=name, type=kind, default=None, help=text + default)
    _robot_args(opt)
    for name, kind, text in _SPACE_FLAGS:
        if kind is None:
            opt.add_argument(_flag(name), dest=name, action="store_true", default=None, help=text)
        else:
            opt.add_argument(_flag(name), dest=name, type=kind, default=None,
                             help=text + (f" (default: --init's, else {','.join(f'{m:g}' for m in d[name])})"
                                          if name == "mean" else f" (default: --init's, else {d[name]})"
                                          if name == "harmonics" else f" (default {d[name]:g})"))
    choices = {"optimizer": OPTIMIZERS, "evaluator": EVALUATORS}
    for f in dataclasses.fields(OptimizeConfig):
        text = _CONFIG_HELP.get(f.name, f.name.replace("_", " "))
        names = [_flag(f.name)] + (["--learning-rate"] if f.name == "learning_rate" else [])
        if f.name in choices:
            opt.add_argument(*names, dest=f.name, choices=choices[f.name], default=None,
                             help=f"{text} (default {f.default})")
        elif f.type in (bool, "bool"):
            opt.add_argument(*names, dest=f.name, action=argparse.BooleanOptionalAction, default=None,
                             help=f"{text} (default {'on' if f.default else 'off'})")
        else:
            opt.add_argument(*names, dest=f.name, type=_field(f.name), default=None,
                             help=f"{text} (default {f.default})")
    opt.add_argument("--init", default=None, help="warm start: a gait file or the result.json of a run; its mean, "
                                                  "harmonics and robot are the defaults")
    opt.add_argument("--config", default=None, help="options from a file (TOML or JSON; e.g. a run's config.json); "
                                                    "flags override it")
    opt.add_argument("--out", default="runs/optimize", help="output folder (a run folder)")
    opt.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    opt.add_argument("--no-plot", action="store_true", default=None)
    opt.add_argument("--quiet", action="store_true", help="no progress or phase lines")


def _read_config(path, parser):
    """The options in a `--config` file, each checked by its flag's own type."""
    if os.path.isdir(path):
        raise ValueError(f"--config: {path!r} is a folder, not a file")
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise ValueError(f"--config: cannot read {path!r} ({e.strerror or type(e).__name__})") from None
    try:
        if path.endswith(".toml"):
            try:
                import tomllib
            except ImportError:
                raise ValueError("--config: TOML needs Python >= 3.11; use a JSON file") from None
            doc = tomllib.loads(raw.decode("utf-8"))
        else:
            doc = json.loads(raw.decode("utf-8"))
    except ValueError as e:
        if str(e).startswith("--config"):
            raise
        raise ValueError(f"--config: {path} is not valid {'TOML' if path.endswith('.toml') else 'JSON'} "
                         f"({type(e).__name__}: {e})".replace("\n", " ")) from None
    if not isinstance(doc, dict):
        raise ValueError(f"--config: {path} holds a {type(doc).__name__}, not a table of options")
    actions = {}
    for a in parser._actions:
        if a.dest in _NOT_CONFIG or not a.option_strings:
            continue
        actions[a.dest] = a
        for o in a.option_strings:
            actions.setdefault(o.lstrip("-").replace("-", "_"), a)
    values = {}
    for key, value in doc.items():
        if key == "format":
            continue
        a = actions.get(str(key).replace("-", "_"))
        if a is None:
            raise ValueError(f"--config: {path}: unknown option {key!r}")
        where = f"--config: {path}: {key} ({a.option_strings[0]})"
        if value is None:
            continue
        if isinstance(a, (argparse._StoreTrueAction, argparse.BooleanOptionalAction)):
            if not isinstance(value, bool):
                raise ValueError(f"{where}: expected true or false, got {value!r}")
        else:
            if isinstance(value, bool):
                raise ValueError(f"{where}: expected a value, got {value!r}")
            text = ",".join(str(v) for v in value) if isinstance(value, list) else str(value)
            if a.choices is not None and text not in a.choices:
                raise ValueError(f"{where}: expected one of {tuple(a.choices)}, got {value!r}")
            if a.type is not None:
                try:
                    value = a.type(text)
                except argparse.ArgumentTypeError as e:
                    raise ValueError(f"{where}: {e}") from None
            else:
                value = text
        values[a.dest] = value
    return values


def _resolve(args, parser):
    """Fill the options not given on the command line: the `--config` file, then the
    `--init` file (mean, harmonics, robot), then the API's defaults. Returns the init gait
    and robot (or None)."""
    given = {k for k, v in vars(args).items() if v is not None}
    if args.config is not None:
        for k, v in _read_config(args.config, parser).items():
            if k not in given:
                setattr(args, k, v)
    init_gait = init_robot = None
    if args.init is not None:
        if not os.path.exists(args.init):
            raise ValueError(f"--init: no gait file at {args.init!r}")
        saved = _load("--init", args.init)
        if saved.gait.batch_shape:
            raise ValueError(f"--init: {args.init} holds a batch of {saved.gait.batch_shape} gaits; give one")
        init_gait, init_robot = saved.gait, saved.robot
        if args.mean is None:
            args.mean = [float(x) for x in saved.gait.mean]
        if args.harmonics is None:
            args.harmonics = int(saved.gait.harmonics)
    for k, v in _api_defaults().items():
        if getattr(args, k, None) is None:
            setattr(args, k, v)
    if args.no_plot is None:
        args.no_plot = False
    return init_gait, init_robot


def _options_record(args):
    """The resolved options as `config.json` holds them (reusable with `--config`)."""
    rec = {"format": "trijax-optimize-config-1"}
    for k, v in sorted(vars(args).items()):
        if k in _NOT_CONFIG or v is None:
            continue
        if k == "units":
            v = v["text"]
        elif k == "init":
            v = os.path.abspath(v)
        rec[k] = v
    return rec


def _build_problem(args):
    from .._optim._objectives import Problem

    names = ("direction", "zero_rotation", "no_translation", "target_omega", "target_radius", "min_speed", "tol")
    kw = {k: getattr(args, k) for k in names}
    try:
        return Problem(args.objective, **kw)
    except ValueError as e:
        flags = ["--objective"] + [_flag(k) for k in names[:-1] if kw[k] not in (None, False)]
        raise ValueError(f"{'/'.join(flags)}: {e}") from None


def _build_space(args, robot):
    import numpy as np

    from .._optim._space import GaitSpace, max_feasible_eps

    mean = np.asarray(args.mean, float)
    feasible = max_feasible_eps(mean, robot, args.gap, args.margin)
    if feasible <= 0:
        contact = 1.0 - (2.0 * float(robot.radius) + args.gap) / mean.min()
        culprit = ("--radius/--delta/--gap (spheres of R = {:.4g} L, gap {:g}, touch at the mean sides {})".format(
            float(robot.radius), args.gap, mean.tolist()) if contact <= 0 else
            f"--margin {args.margin:g} or --mean {','.join(f'{m:g}' for m in mean)} (the mean triangle is too flat)")
        raise ValueError(f"no amplitude is feasible: {culprit}")
    if args.eps_max > feasible:
        raise ValueError(f"--eps-max {args.eps_max:g} allows sides outside the valid triangles for --mean "
                         f"{','.join(f'{m:g}' for m in mean)}, R = {float(robot.radius):.4g} L, --gap {args.gap:g}, "
                         f"--margin {args.margin:g}: the largest feasible eps_max is {feasible:.4g}")
    return GaitSpace(robot, mean=mean, harmonics=args.harmonics, eps_max=args.eps_max, gap=args.gap,
                     margin=args.margin, free_mean=args.free_mean)


def _optimize_cmd(args, parser):
    import dataclasses as dc
    import time

    from .._io import _ahead
    from .._io._progress import Phases
    from .._io._runfolder import atomic_write_json
    from .._optim._evaluators import make_evaluator
    from .._optim._optimize import Interrupted, OptimizeConfig, optimize
    from ._report import warm_up, write_report

    clock = Phases(enabled=not args.quiet, t0=_STARTED)
    init_gait, init_robot = _resolve(args, parser)
    robot = _make_robot(args, fallback=init_robot)
    problem = _build_problem(args)
    space = _build_space(args, robot)
    try:
        config = OptimizeConfig(**{f.name: getattr(args, f.name) for f in dc.fields(OptimizeConfig)})
    except ValueError as e:  # its messages start with the field's name
        raise ValueError(f"{_flag(str(e).split()[0])}: {e}") from None
    if make_evaluator(config.evaluator).needs_equilateral and (args.free_mean or max(args.mean) != min(args.mean)):
        raise ValueError(f"--evaluator {config.evaluator} needs an equilateral fixed --mean (no --free-mean)")
    if init_gait is not None:
        if init_gait.harmonics > args.harmonics:
            raise ValueError(f"--harmonics {args.harmonics} is fewer than the {init_gait.harmonics} harmonics of the "
                             f"--init gait")
        if args.free_mean:
            raise ValueError("--init needs a fixed mean: it cannot be combined with --free-mean")
    n = problem.n_eq + problem.n_ineq
    big = max(("--starts", config.starts), ("--steps", config.steps + config.refine_steps),
              ("--harmonics", args.harmonics), key=lambda t: t[1])
    _refuse_if_too_big(_optimize_memory(config, args.harmonics, n), big[0],
                       f"{config.starts} starts x {config.steps} steps at {args.harmonics} harmonics")
    units = _make_units(args.units, robot)
    _check_out(args.out)
    print(f"trijax optimize: {problem.describe()}; model {robot.model.name}, R = {float(robot.radius):.4g} L"
          f"{_structure_words(robot)}, "
          f"eps_max = {args.eps_max:g}, H = {args.harmonics}, {config.starts} starts"
          + (f", from {args.init}" if args.init else "") + f" -> {args.out}", file=sys.stderr)
    t0 = time.time()
    ahead = []

    def after_step(phase, step, state):
        # Once the first step has run (its compilation done), the report's programs compile
        # on the background thread while the optimiser steps (`_ahead`).
        if not ahead:
            ahead.append(_ahead.submit(warm_up, space, problem, figures=not args.no_plot))

    try:
        result = optimize(space, problem, config, checkpoint_dir=args.out, resume=args.resume,
                          progress=not args.quiet, init=init_gait, units=units, phases=clock, callback=after_step)
    except Interrupted as e:
        print(f"trijax: interrupted at step {e.step}; state saved in {e.checkpoint}; "
              f"rerun the same command with --resume to continue", file=sys.stderr)
        return 130
    finally:  # the report's programs: ready (never compiled twice), or not started and dropped
        _ahead.settle(ahead[0] if ahead else None)
    atomic_write_json(os.path.join(args.out, "config.json"), _options_record(args), indent=2)
    summary = write_report(args.out, result, space, problem, config, _options_record(args), time.time() - t0,
                           plots=not args.no_plot, units=units, phases=clock)
    width = max(len(k) for k, _ in summary)
    for k, v in summary:
        print(f"{k:<{width}}  {v}")
    return 0 if result.feasible else 1


# -- navigate -------------------------------------------------------------------------------
def _pose_type(n_min):
    def parse(text):
        try:
            vals = [float(x) for x in text.split(",")]
        except ValueError:
            vals = []
        if not (n_min <= len(vals) <= 3) or not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(
                f"expected {'X,Y or X,Y,THETA' if n_min == 2 else 'X,Y,THETA'} (finite numbers; lengths in L, the "
                f"angle in radians), got {text!r}")
        return vals + [0.0] * (3 - len(vals))

    return parse


# The animation of `trijax navigate`: 4 frames per period (the shape's phases 0, pi/2, pi,
# 3 pi/2), at most 200 frames (a longer plan shows a subset of its periods, each whole), from
# the motion within each period sampled 16 times (one compiled integration for the figure too).
ANIMATION_PER_PERIOD, ANIMATION_MAX_FRAMES, ANIMATION_SAMPLES, ANIMATION_FPS = 4, 200, 16, 12


def _navigate_args(nav):
    nav.add_argument("--target", type=_pose_type(2), required=True,
                     help="target pose X,Y[,THETA] (L, radians; THETA default 0), in the lab frame")
    nav.add_argument("--start", type=_pose_type(3), default=[0.0, 0.0, 0.0], help="start pose X,Y,THETA (default 0,0,0)")
    nav.add_argument("--periods", type=_interval(1, 10**5, lo_open=False, kind=int), default=None,
                     help="periods of the plan (default: those of the turn-swim-turn baseline)")
    nav.add_argument("--objective", choices=("energy", "time"), default="energy",
                     help="energy: least energy in --periods periods; time: fewest periods (tries a quarter, half, "
                          "three quarters and all of --periods), then least energy")
    nav.add_argument("--base", type=_mean_type, default=[1.0, 1.0, 1.0],
                     help="base shape k,l,m: every period starts and ends there (default 1,1,1)")
    nav.add_argument("--eps", type=_interval(0.0, 0.5, hi_open=True), default=0.15,
                     help="amplitude bound: sum over harmonics of each side's amplitude below eps times its base side "
                          "(default 0.15)")
    nav.add_argument("--turn-radius", type=_positive, default=0.05, help="radius of the library's turns (L, default 0.05)")
    _robot_args(nav)
    for a in nav._actions:  # here the physical units set the temperature of the noise
        if "--units" in a.option_strings:
            a.help = ("thermal noise for --feedback and the open-loop plan: the robot's size and stroke frequency, e.g. "
                      "L=200um,f=30Hz (a bare size is the sphere radius R; water at 20 C unless eta=, T= are given)")
    nav.add_argument("--starts", type=_interval(1, 4096, lo_open=False, kind=int), default=4,
                     help="starts of the planner, optimised together (default 4: the arc, the baseline, random)")
    nav.add_argument("--steps", type=_interval(1, 10**6, lo_open=False, kind=int), default=150,
                     help="Adam steps per start (default 150)")
    nav.add_argument("--lr", "--learning-rate", dest="learning_rate", type=_positive, default=0.05,
                     help="Adam learning rate (default 0.05)")
    nav.add_argument("--seed", type=_interval(0, 2**31 - 1, lo_open=False, kind=int), default=0,
                     help="random seed of the starts and of the noise")
    nav.add_argument("--tol-position", type=_positive, default=1e-5, help="position tolerance (L, default 1e-5)")
    nav.add_argument("--tol-angle", type=_positive, default=1e-4, help="angle tolerance (radians, default 1e-4)")
    nav.add_argument("--feedback", type=_interval(0, 10**5, lo_open=False, kind=int), default=0,
                     help="also steer this many robots by feedback (theory-planned, executed on the full model)")
    nav.add_argument("--out", default="runs/navigate", help="output folder")
    nav.add_argument("--no-plot", action="store_true", help="no figure and no animation")
    nav.add_argument("--no-animation", action="store_true", help="no animation (path.gif)")
    nav.add_argument("--quiet", action="store_true", help="no phase lines")


def _navigate_cmd(args):
    import numpy as np

    from .._io._progress import Phases
    from .._io._runfolder import atomic_write_json
    from .._nav._family import Family
    from .._nav._feedback import feedback, open_loop
    from .._nav._library import baseline, build_library
    from .._nav._plan import plan
    from .._nav._stroke import StrokeModel

    clock = Phases(enabled=not args.quiet, t0=_STARTED)

    robot = _make_robot(args)
    try:
        family = Family(robot, base=args.base, eps=args.eps)
    except ValueError as e:
        raise ValueError(f"--eps/--base/--radius: {e}") from None
    if args.units is not None and not args.feedback:
        raise ValueError("--units sets the thermal noise of --feedback ROBOTS; give --feedback too")
    kT = 0.0 if args.units is None else float(_make_units(args.units, robot, family.gait(np.zeros((3, 1)), np.zeros((3, 1)))).kT_dimensionless)
    _refuse_if_too_big(8 * 64 * 400 * max(args.starts, 1) * (args.periods or 1), "--periods/--starts",
                       f"{args.starts} starts of {args.periods} periods")
    _check_out(args.out)
    start, target = np.asarray(args.start), np.asarray(args.target)
    clock.start("library", f"primitives (R = {float(robot.radius):.4g} L, {robot.model.name}, base {args.base}, eps {args.eps:g})")
    model = StrokeModel(family)
    lib = build_library(family, turn_radius=args.turn_radius, model=model)
    lib.save(os.path.join(args.out, "library"))
    base = baseline(lib, start, target)
    clock.stop(f"baseline {', '.join(f'{n} x {k}' for n, k in base.legs)} = {base.periods} periods, energy "
               f"{float(base.energy):.4g}")
    n = args.periods or base.periods
    options = dict(starts=args.starts, steps=args.steps, learning_rate=args.learning_rate, tol_position=args.tol_position,
                   tol_angle=args.tol_angle, key=args.seed, stroke_model=model)

    def starts_for(k):  # the baseline fitted into k periods, where the bound allows
        try:
            return (baseline(lib, start, target, periods=k),)
        except ValueError:
            return ()

    if args.objective == "time":
        counts = sorted({max(1, round(n * f)) for f in (0.25, 0.5, 0.75, 1.0)})
        tried = {}
        result = None
        for k in counts:
            clock.start("plan", f"{k} periods")
            result = plan(family, start, target, k, init=starts_for(k), **options)
            tried[k] = result.reached
            if result.reached:
                break
    else:
        clock.start("plan", f"{n} periods ({args.starts} starts x {args.steps} steps)")
        result = plan(family, start, target, n, init=starts_for(n), **options)
        tried = {n: result.reached}
    seq = result.sequence
    clock.stop(f"reached {result.reached}, miss {float(result.miss[0]):.2e} L, {float(result.miss[1]):.2e} rad, energy "
               f"{float(seq.energy):.4g} ({float(seq.energy) / float(base.energy):.3f} of the baseline's)")
    fb = None
    if args.feedback:
        clock.start("feedback", f"{args.feedback} robots" + (f", kT = {kT:.3g}" if kT else ", no noise"))
        tol = dict(tol_position=max(args.tol_position, 1e-12), tol_angle=args.tol_angle)
        run = feedback(model, start, target, periods=max(4 * n, 20), robots=args.feedback, kT=kT, key=args.seed, **tol)
        ol = open_loop(family, seq, start, target, robots=args.feedback, kT=kT, key=args.seed, **tol)
        fb = {"robots": args.feedback, "kT": kT, "success_rate": run.success_rate,
              "mean_arrival_periods": run.mean_arrival(),
              "mean_energy_of_arrived": float(np.mean(np.asarray(run.energy)[np.asarray(run.reached)]))
              if run.success_rate else None,
              "open_loop_success_rate": ol.success_rate}
        clock.stop(f"{run.success_rate:.0%} arrived (open loop {ol.success_rate:.0%})")
    per = []
    g = family.gait(seq.cos, seq.sin)
    for k in range(seq.periods):
        per.append({"mean": np.asarray(g.mean[k]).tolist(), "cos": np.asarray(g.cos[k]).tolist(),
                    "sin": np.asarray(g.sin[k]).tolist(), "energy": float(seq.chain.energy[k])})
    files = ["result.json", "library/"]
    shown = None
    if not args.no_plot:
        from .._core._se2 import compose
        from .._nav._frames import frames, within_periods

        clock.start("within", "motion within the periods (diffrax, each distinct gait once)")
        # Within each period from the identity, composed onto the chain's exact period starts.
        within = {name: (s, within_periods(family, s.cos, s.sin, samples=ANIMATION_SAMPLES))
                  for name, s in (("plan", seq), ("baseline", base))}
        files += ["path.png", "path.pdf"]
        if not args.no_animation:
            shown = frames(family, seq.cos, seq.sin, seq.chain.poses, within["plan"][1],
                           per_period=ANIMATION_PER_PERIOD, max_frames=ANIMATION_MAX_FRAMES)
            files.append("path.gif")
    doc = {
        "format": "trijax-navigate-1",
        "start": start.tolist(), "target": target.tolist(),
        "reached": bool(result.reached), "reached_pose": np.asarray(seq.chain.end).tolist(),
        "miss_position": float(result.miss[0]), "miss_angle": float(result.miss[1]),
        "periods": seq.periods, "duration": float(seq.duration), "energy": float(seq.energy),
        "objective": args.objective, "periods_tried": {str(k): bool(v) for k, v in tried.items()},
        "robot": {"model": robot.model.name, "radius": float(robot.radius), **robot.structure_options()},
        "family": {"base": list(args.base), "eps": args.eps, "harmonics": family.harmonics},
        "baseline": {"legs": [list(x) for x in base.legs], "periods": base.periods, "energy": float(base.energy),
                     "duration": float(base.duration)},
        "energy_over_baseline": float(seq.energy) / float(base.energy),
        "time_over_baseline": float(seq.duration) / float(base.duration),
        "poses": np.asarray(seq.chain.poses).tolist(),
        "gaits": per,
        "library": lib.describe(),
        "feedback": fb,
        "files": files,
        "animation": None if shown is None else {
            "file": "path.gif", "frames": shown.count, "frames_per_period": ANIMATION_PER_PERIOD,
            "periods_shown": sorted({int(k) for k in np.asarray(shown.period)[:-1]}), "fps": ANIMATION_FPS},
    }
    atomic_write_json(os.path.join(args.out, "result.json"), doc, indent=1)
    rows = [("reached", f"{result.reached} (miss {float(result.miss[0]):.2e} L, {float(result.miss[1]):.2e} rad)"),
            ("plan", f"{seq.periods} periods, energy {float(seq.energy):.5g}"),
            ("baseline", f"{base.periods} periods, energy {float(base.energy):.5g}"),
            ("energy / baseline", f"{doc['energy_over_baseline']:.4f}"), ("time / baseline", f"{doc['time_over_baseline']:.4f}")]
    if fb:
        rows.append(("feedback arrived", f"{fb['success_rate']:.0%} of {fb['robots']} (open loop {fb['open_loop_success_rate']:.0%})"))
    clock.stop()  # the motion within the periods, if computed
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    if not args.no_plot:
        from . import _plot

        clock.start("figure", "path.png, path.pdf")

        def centroid(name):  # the centroid within the periods
            s, h = within[name]
            return np.asarray(compose(s.chain.poses[:-1, None], h))[..., :2].reshape(-1, 2)

        plt = _plot._plt()
        fig, ax = plt.subplots(figsize=(4.2, 3.8), layout="constrained")
        _plot.plot_navigation([("plan", seq.chain.poses, centroid("plan"), {"color": "tab:blue"}),
                               ("baseline", base.chain.poses, centroid("baseline"), {"color": "tab:orange"})],
                              ax=ax, base=args.base, target=target,
                              title=f"energy {doc['energy_over_baseline']:.3f} x, time {doc['time_over_baseline']:.3f} x "
                                    "the baseline's")
        paths = _plot.save(fig, os.path.join(args.out, "path"), tight=False)
        clock.stop()
        print(f"figure: {paths[0]}")
        if shown is not None:
            clock.start("animation", f"path.gif, {shown.count} frames")
            gif = os.path.join(args.out, "path.gif")
            _plot.animate_navigation(gif, shown, float(robot.radius), target=target, base=args.base, fps=ANIMATION_FPS,
                                     title=f"plan: {seq.periods} periods to ({', '.join(f'{v:g}' for v in target)})")
            clock.stop()
            print(f"animation: {gif}")
    print(f"result: {os.path.join(args.out, 'result.json')}")
    return 0 if result.reached else 1


# -- the parser and main ----------------------------------------------------------------------
def build_parser():
    from .._core._library import SEED_GAITS

    parser = _Parser(prog="trijax", description="Simulate and optimise the triangular micro-robot.")
    parser.add_argument("--no-compile-cache", action="store_true",
                        help="do not use JAX's persistent compilation cache, nor keep traced programs (default: "
                             "on, in $TRIJAX_CACHE_DIR or ~/.cache/trijax/xla, programs in its programs/ folder)")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sim = sub.add_parser("simulate", help="simulate a seed gait or a gait file (e.g. an optimiser's result.json)")
    sim.add_argument("--gait", default="generic",
                     help=f"a seed gait ({', '.join(sorted(SEED_GAITS))}; default generic) or a gait file: "
                          ".json/.npz from tj.save_gait, or the result.json of trijax optimize")
    sim.add_argument("--eps", type=_amplitude, default=None,
                     help="peak relative side amplitude (default 0.1 for a seed gait; a file's gait is rescaled)")
    _robot_args(sim)
    sim.add_argument("--periods", type=_interval(1, 10**7, lo_open=False, kind=int), default=20,
                     help="periods in the figure (default 20)")
    sim.add_argument("--nodes", type=_field("nodes"), default=None,
                     help="quadrature nodes (a multiple of 4, 8 to 65536)")
    sim.add_argument("--out", default="runs/simulate", help="output folder")
    sim.add_argument("--no-plot", action="store_true")
    sim.set_defaults(func=_simulate_cmd)

    opt = sub.add_parser("optimize", help="find an optimal gait (the main job)",
                         description="Multi-start gait optimisation; writes result.json, config.json, history.csv "
                                     "and figures to --out, checkpoints as it goes (--resume continues). "
                                     "Defaults are the API's (OptimizeConfig, Problem, GaitSpace).")
    _optimize_args(opt)
    opt.set_defaults(func=lambda args: _optimize_cmd(args, opt))

    nav = sub.add_parser("navigate", help="steer the robot to a target pose (planned, optionally with feedback)",
                         description="Plans a sequence of per-period gaits through one base shape from --start to "
                                     "--target with the least energy (or the fewest periods), compares it with the "
                                     "turn-swim-turn baseline of the primitives library, optionally steers robots by "
                                     "feedback under thermal noise; writes result.json, the library's gait files, "
                                     "a figure of the path and an animation of the robot along it to --out.")
    _navigate_args(nav)
    nav.set_defaults(func=_navigate_cmd)
    return parser


_STARTED = None


def main(argv=None) -> int:
    import time

    global _STARTED
    _STARTED = time.perf_counter()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if not args.no_compile_cache:
        from .._compile import enable_compile_cache

        enable_compile_cache()
    try:
        return args.func(args)
    except ValueError as e:
        print(f"trijax: error: {e}".replace("\n", " "), file=sys.stderr)
        return 2
    except OSError as e:  # the file system's answer (full disk, permissions), not a bug
        if isinstance(e, BrokenPipeError):  # output piped into a reader that closed (e.g. `| head`)
            sys.stderr.close()
            return 141
        print(f"trijax: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 2
    except MemoryError:
        print("trijax: error: out of memory; ask for fewer --starts, --periods or --harmonics", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trijax: interrupted", file=sys.stderr)
        return 130
    except Exception:
        import traceback

        traceback.print_exc()
        print(f"trijax: internal error: this is a bug in trijax, not in your command; please report it with the "
              f"command line and the traceback above at {ISSUES}", file=sys.stderr)
        return 70


def run() -> None:
    """The `trijax` console script and `python -m trijax`: `main`, then the process ends at
    once with its exit status.

    The interpreter's own teardown (freeing the compiled programs, the modules, the XLA
    client) is a noticeable part of a short run (README, "Where the main job's time goes"),
    and nothing of the job needs it: its files are written and closed, its run folder's
    lock released and its ahead-of-time compilations settled by then (the background
    thread is waited for here once more), and the output streams are flushed first. `main`
    itself returns normally, for callers in a Python process."""
    code = main()
    from .._io import _ahead

    _ahead.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or a stream `main` closed
            pass
    os._exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    run()
