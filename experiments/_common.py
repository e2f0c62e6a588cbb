"""Shared helpers for the experiments: command line, figures, tables, gaits.

Every experiment is a script `experiments/<name>.py` with a `main(argv=None)` that parses
`[--quick] [--out DIR]` (plus its own options), writes figures (PNG and PDF) and tables
(CSV, plus `summary.json` with the headline numbers) into the output folder (default
`experiments/out/<name>/`, ignored by git) and returns the summary dict, so that tests can
run it in-process.

Only the public API of trijax is used (`import trijax as tj`).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

import jax
import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

try:  # installed (pip install .) or on PYTHONPATH
    import trijax as tj  # noqa: F401
except ImportError:  # run from a checkout: `python experiments/<name>.py`
    sys.path.insert(0, str(REPO))
    import trijax as tj  # noqa: F401

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLUMN = 3.4  # single-column figure width, inches
SPHERE_COLOURS = ("tab:red", "tab:green", "tab:blue")
MODEL_STYLE = {"oseen-linear": "-", "oseen": "-.", "rpy": "--", "stokes": ":"}

plt.rcParams.update(
    {
        "font.size": 8,
        "axes.titlesize": 8,
        "axes.labelsize": 8,
        "legend.fontsize": 6.5,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "lines.linewidth": 1.0,
        "figure.dpi": 100,
        "savefig.dpi": 200,
        "pdf.fonttype": 42,  # TrueType in the PDFs (editable text, as journals ask); quick runs: `parse`
    }
)


# ----------------------------------------------------------------------------- command line


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        """One line naming the option (argparse prints the whole usage first); `--help` has it."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def parser(name: str, doc: str | None) -> argparse.ArgumentParser:
    """The common options; an experiment adds its own before calling `parse`."""
    p = _Parser(
        prog=f"python experiments/{name}.py",
        description=(doc or "").strip().splitlines()[0] if doc else None,
    )
    p.add_argument("--quick", action="store_true", help="small grids, for tests (seconds)")
    p.add_argument("--out", type=Path, default=None, help=f"output folder (default experiments/out/{name}/)")
    p.add_argument("--no-compile-cache", action="store_true",
                   help="compile everything afresh and keep nothing for the next run (tj.enable_compile_cache)")
    return p


def number(kind, what: str, ok=lambda v: True):
    """An argparse `type`: text read as `kind` (`int` or `float`), finite and `ok`, else the
    one-line usage error "argument --x: expected <what>, got '<text>'" (exit status 2)."""

    def read(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or (kind is float and not math.isfinite(value)) or not ok(value):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return read


COUNT = number(int, "a positive integer", lambda v: v >= 1)
SEED = number(int, "a non-negative integer", lambda v: v >= 0)
POSITIVE = number(float, "a positive number", lambda v: v > 0)
AMPLITUDE = number(float, "a peak relative amplitude in (0, 1)", lambda v: 0 < v < 1)
# delta = 3R/(4L): spheres of radius R at unit sides touch at delta = 3/8
DELTA = number(float, "delta = 3R/(4L) in (0, 0.375)", lambda v: 0 < v < 0.375)


def run(main, name: str):
    """`main()` as a command: input that the library refuses (its `ValueError` names what is
    wrong) or a file it cannot read (`OSError`) ends in that one line on stderr, exit status
    2, not a traceback (`TRIJAX_TRACEBACK=1` shows the traceback). Returns `main`'s summary."""
    try:
        return main()
    except (ValueError, OSError) as e:
        if os.environ.get("TRIJAX_TRACEBACK"):
            raise
        text = str(e).strip()
        print(f"python experiments/{name}.py: error: {text.splitlines()[0] if text else type(e).__name__}",
              file=sys.stderr)
        sys.exit(2)


def parse(p: argparse.ArgumentParser, name: str, argv=None) -> argparse.Namespace:
    args = p.parse_args(argv)
    if not args.no_compile_cache:
        # Before anything is compiled; a cache folder already set for JAX (the tests') stays.
        tj.enable_compile_cache()
    args.out = Path(args.out) if args.out is not None else HERE / "out" / name
    args.out.mkdir(parents=True, exist_ok=True)
    # Quick runs use small grids, not small figures: legible at column width (150 dpi).
    plt.rcParams["savefig.dpi"] = 150 if args.quick else 200
    # Their PDFs embed the fonts as Type 3 (matplotlib's default, the CLI's too), which
    # looks the same: subsetting the TrueType fonts for each PDF took half the quick runs'
    # time spent saving figures (PNG 9.0 s, PDF 19.4 s with TrueType, 9.9 s with Type 3).
    plt.rcParams["pdf.fonttype"] = 3 if args.quick else 42
    args.name = name
    args.started = time.perf_counter()
    return args


# ----------------------------------------------------------------------------- output


def figure(height: float = 2.6, width: float = COLUMN, **kw):
    """A single-column figure (`width` inches)."""
    return plt.subplots(figsize=(width, height), constrained_layout=True, **kw)


def save_figure(fig, out: Path, stem: str, tight: bool = False) -> list[str]:
    """Save `fig` as `<stem>.png` and `<stem>.pdf` in `out`; returns the file names.
    Figures from `figure()` use constrained layout; `tight=True` also crops to the drawn
    extent (for legends placed outside the axes)."""
    names = []
    for ext in ("png", "pdf"):
        path = Path(out) / f"{stem}.{ext}"
        fig.savefig(path, bbox_inches="tight" if tight else None)
        # The PDF keeps the layout solved for the PNG (the same to about a point), not a
        # second solve: that was 40% of the time of saving both.
        fig.set_layout_engine("none")
        names.append(path.name)
    plt.close(fig)
    return names


def _plain(x):
    """JSON-able plain Python value; non-finite floats become None."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)) or hasattr(x, "__float__"):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


def write_table(out: Path, stem: str, rows: list[dict]) -> str:
    """Write `rows` (dicts with the same keys) as `<stem>.csv`; floats at full precision,
    non-finite values as `inf`, `-inf`, `nan`. Returns the file name."""
    path = Path(out) / f"{stem}.csv"
    keys = list(rows[0].keys())
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v) for k, v in r.items()})
    return path.name


def read_table(path) -> list[dict]:
    """Read a table written by `write_table`; numeric fields come back as floats."""

    def conv(v):
        try:
            return float(v)
        except ValueError:
            return v

    with open(path, newline="") as fh:
        return [{k: conv(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def write_summary(args, summary: dict) -> dict:
    """Write `summary.json` (headline numbers, the run's settings and wall time)."""
    summary = dict(summary)
    summary.setdefault("experiment", args.name)
    summary["quick"] = bool(args.quick)
    summary["wall_time_s"] = round(time.perf_counter() - args.started, 2)
    summary["trijax_version"] = tj.__version__
    summary["out"] = str(args.out)
    summary = _plain(summary)
    with open(Path(args.out) / "summary.json", "w") as fh:
        json.dump(summary, fh, indent=2)
    return summary


# ----------------------------------------------------------------------------- gaits


def seed_gait(name: str, eps: float):
    """The seed's gait `name` (`tj.SEED_GAITS`) at peak relative amplitude exactly `eps`.

    Every library gait already peaks at `eps` (`Gait.amplitude`); rescaling keeps that true
    for any gait added to the library."""
    return tj.SEED_GAITS[name](1.0).with_amplitude(eps)


def read_gait(path):
    """`(name, gait)` from any file `tj.load_gait` reads (a `tj.save_gait` file, a
    `trijax optimize` `result.json`, a `trijax simulate` `summary.json`); the name is the
    provenance's, else the file's stem."""
    saved = tj.load_gait(path)
    name = saved.provenance.get("name") or saved.provenance.get("gait_name") or Path(path).stem
    return str(name), saved.gait


def write_gait(out: Path, stem: str, gait, name: str, robot=None, **meta) -> str:
    """`<stem>.json` in `out` (`tj.save_gait`, so `read_gait`, the command line's
    `--gait`/`--init` and scripts read it back): the gait, the robot it was found for, and
    its name and `meta` (how it was found) as provenance. Returns the file name."""
    path = Path(out) / f"{stem}.json"
    tj.save_gait(path, gait, robot, provenance=_plain({"name": name, **meta}))
    return path.name


_connection = jax.jit(tj.connection)
_small_amplitude = jax.jit(tj.small_amplitude)


def small_amplitude(gait, robot):
    """`tj.small_amplitude`, jitted, with the connection computed once for a batch that
    shares one mean triangle (eagerly each call costs seconds of op-by-op dispatch)."""
    mean = np.asarray(gait.mean).reshape(-1, 3)
    shared = bool(np.all(mean == mean[0]))
    conn = _connection(mean[0] if shared else gait.mean, robot)
    return _small_amplitude(gait, robot, conn)


def robot(delta: float, model: str, gait=None):
    """The robot with the seed's `delta = 3R/(4L)` for the gait's `L` (default `L = 1`)."""
    length = 1.0 if gait is None else float(np.asarray(gait.length_scale).ravel()[0])
    return tj.Robot.from_delta(delta, model, length)


def rel(pred, ref):
    """Relative difference `|pred - ref| / |ref|` of vectors (last axis) or scalars."""
    pred, ref = np.asarray(pred, float), np.asarray(ref, float)
    if pred.ndim and pred.shape[-1] == 2:
        return np.linalg.norm(pred - ref, axis=-1) / np.linalg.norm(ref, axis=-1)
    return np.abs(pred - ref) / np.abs(ref)


def body_span(radius: float, mean=(1.0, 1.0, 1.0)) -> float:
    """Overall size of the robot at its mean shape: the largest distance across it,
    longest mean side plus a sphere diameter."""
    return float(np.max(mean)) + 2.0 * float(radius)


# ----------------------------------------------------------------------------- optimisation

# The optimisation problems of the experiments: key -> (objective, constraints, the
# closed-form counterpart of `tj.optimal_stroke`, label).
PROBLEMS = {
    "fastest-zr": ("speed", dict(zero_rotation=True), "speed-zero-rotation", "fastest, zero rotation"),
    "efficient": ("efficiency", {}, "speed", "most efficient"),
    "efficient-zr": ("efficiency", dict(zero_rotation=True), "speed-zero-rotation", "most efficient, zero rotation"),
    "rotor": ("rotation-efficiency", dict(no_translation=True), "pure-rotation", r"pure rotor, max $\Omega/\langle P\rangle$"),
}

# Quick modes (tests) optimise with these settings and eps_max = QUICK_EPS_MAX, delta 0.1,
# RPY. The optimiser compiles once per structure (problem, harmonics, number of starts,
# model); numbers (eps_max, means, sphere radii, tolerances) are array leaves, so the quick
# runs of all experiments share one compiled step per problem in the test process.
QUICK_OPTIMISE = dict(harmonics=1, starts=4, steps=19)
QUICK_EPS_MAX = 0.1


def problem(key: str):
    objective, constraints, _, _ = PROBLEMS[key]
    return tj.Problem(objective, **constraints)


def optimise(key: str, robot, eps_max: float, harmonics: int, starts: int, steps: int, seed: int = 0,
             mean=(1.0, 1.0, 1.0)):
    """`tj.optimize` of problem `key` (`PROBLEMS`) over gaits with `harmonics` harmonics whose
    sides stay within `mean_i (1 +- eps_max)`, full model; returns `(result, wall seconds)`."""
    t = time.perf_counter()
    space = tj.GaitSpace(robot, mean=tuple(float(m) for m in mean), harmonics=harmonics, eps_max=eps_max)
    res = tj.optimize(space, problem(key), tj.OptimizeConfig(starts=starts, steps=steps, seed=seed))
    return res, time.perf_counter() - t


def measures(gait, robot) -> dict:
    """The full model's per-period numbers of one gait: mean velocity (body axes at
    `tau = 0` and the seed's mean axes), `Omega`, speed, mean power, the efficiencies
    (`|V|/<P>`, `|Omega|/<P>`, Lighthill's `c |V|^2/<P>` with `c` the towing drag of the
    rigid mean triangle along the mean-axes velocity) and the peak relative amplitude."""
    s = tj.period_summary(gait, robot)
    speed, power, omega = float(s.mean.speed), float(s.mean_power), float(s.mean.omega)
    v_mean = np.asarray(s.velocity_mean_axes)
    drag = float(tj.towing_drag(gait.mean, robot, v_mean)) if speed > 0 else float("nan")
    return dict(
        speed=speed, omega=omega, abs_omega=abs(omega), power=power, efficiency=speed / power,
        rotation_efficiency=abs(omega) / power, towing_drag=drag, lighthill=drag * speed**2 / power,
        vx=float(s.mean.velocity[0]), vy=float(s.mean.velocity[1]), vx_mean_axes=float(v_mean[0]),
        vy_mean_axes=float(v_mean[1]), radius_circle=float(s.mean.radius), amplitude=float(gait.amplitude(4096)),
        net_dx=float(s.net[0]), net_dy=float(s.net[1]), net_dtheta=float(s.net[2]),
    )


def at_power(gait, robot, target: float, iterations: int = 30, rtol: float = 1e-12):
    """`gait` rescaled about its mean so that its mean power is `target` (fixed point of
    `s <- s sqrt(target / P(s))`, exact for `P ~ s^2`). Raises `ValueError` when the rescaled
    gait is invalid (contact or degenerate triangle)."""
    factor = 1.0
    for _ in range(iterations):
        g = gait * factor
        p = float(tj.period_summary(g, robot).mean_power)
        if abs(p / target - 1) < rtol:
            break
        factor *= math.sqrt(target / p)
    return g, factor


def harmonic_shares(gait, metric) -> tuple[np.ndarray, np.ndarray]:
    """Per harmonic `n`: share of the leading-order mean power,
    `n^2 (c_n^T G c_n + s_n^T G s_n) / 2` with `G` the dissipation metric at the mean shape,
    and share of the squared amplitude `sum_i c_in^2 + s_in^2`."""
    c, s, g = np.asarray(gait.cos), np.asarray(gait.sin), np.asarray(metric)
    n = np.arange(1, c.shape[-1] + 1)
    power = 0.5 * n**2 * (np.einsum("in,ij,jn->n", c, g, c) + np.einsum("in,ij,jn->n", s, g, s))
    amp = np.sum(c**2 + s**2, axis=0)
    return power / power.sum(), amp / amp.sum()


def first_harmonic(gait):
    """The gait with every harmonic above the first dropped."""
    return tj.Gait(gait.mean, gait.cos[..., :1], gait.sin[..., :1])


def resistance_route(gait, robot, nodes: int = 1024):
    """The net motion over one period and the mean power by a route independent of trijax's
    solver and quadrature: at `2 nodes` equispaced times the body-frame sphere centres and
    their shape velocities (`tj.body_positions`, forward-mode derivative), the dense 6x6
    resistance `F = -R v` (`tj.resistance_matrix`), the force- and torque-free rigid-body
    velocity from the 3x3 system `K^T R (K xi + u) = 0` (`K` the rigid-body modes), the
    pose integrated by classical RK4 with `nodes` steps, and `<P> = <v^T R v>`.
    Returns `(net (3,), mean power)`."""
    h = 2 * np.pi / nodes
    tau = np.arange(2 * nodes) * (h / 2)
    rho, drho = jax.vmap(lambda s, r: jax.jvp(tj.body_positions, (s,), (r,)))(gait.sides(tau), gait.rates(tau))
    res = np.asarray(tj.resistance_matrix(rho, robot))
    rho, u = np.asarray(rho), np.asarray(drho).reshape(-1, 6)
    k = np.zeros((tau.size, 6, 3))
    for nu in range(3):
        k[:, 2 * nu, 0] = k[:, 2 * nu + 1, 1] = 1.0
        k[:, 2 * nu, 2], k[:, 2 * nu + 1, 2] = -rho[:, nu, 1], rho[:, nu, 0]
    kr = np.einsum("tai,tab->tib", k, res)
    xi = -np.linalg.solve(kr @ k, np.einsum("tib,tb->ti", kr, u)[..., None])[..., 0]
    v = np.einsum("tai,ti->ta", k, xi) + u
    power = float(np.einsum("ta,tab,tb->t", v, res, v).mean())

    def rate(j, th):
        c, s = math.cos(th), math.sin(th)
        return np.array([c * xi[j, 0] - s * xi[j, 1], s * xi[j, 0] + c * xi[j, 1], xi[j, 2]])

    y = np.zeros(3)
    for n in range(nodes):
        j, jm, jn = 2 * n, 2 * n + 1, (2 * n + 2) % (2 * nodes)
        k1 = rate(j, y[2])
        k2 = rate(jm, y[2] + 0.5 * h * k1[2])
        k3 = rate(jm, y[2] + 0.5 * h * k2[2])
        k4 = rate(jn, y[2] + h * k3[2])
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y, power

