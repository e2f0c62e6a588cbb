"""Command line: `trijax simulate ...` and `trijax optimize ...` (`python -m trijax`)."""

from __future__ import annotations

import argparse
import math
import os
import sys


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _number(kind, what, ok, unparsable=None):
    """An argparse type: `kind(text)`, finite, and `ok(value)`; else a one-line error."""

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {unparsable or what}, got {text!r}") from None
        if not ((kind is int or math.isfinite(value)) and ok(value)):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


def _positive(kind=float):
    return _number(kind, f"a positive {kind.__name__}", lambda v: v > 0)


_nonnegative = _number(float, "a non-negative number", lambda v: v >= 0)
_nonnegative_int = _number(int, "a non-negative integer", lambda v: v >= 0)
_finite = _number(float, "a finite number", lambda v: True, unparsable="a number")


def _robot_args(p):
    from .._core._models import MODELS
    from .._core._robot import DEFAULT_DELTA, DEFAULT_RADIUS

    p.add_argument("--model", choices=MODELS, default=None, help="hydrodynamic model (default rpy)")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--radius", type=_positive(),
                      help=f"sphere radius R in units of L (default {DEFAULT_RADIUS:.4g} = delta {DEFAULT_DELTA:g})")
    size.add_argument("--delta", type=_positive(), help=f"the seed's delta = 3R/(4L) (default {DEFAULT_DELTA:g})")


def _make_robot(args):
    from .._core._robot import Robot

    model = "rpy" if args.model is None else args.model
    if args.radius is not None:
        return Robot(args.radius, model)
    return Robot.from_delta(model=model) if args.delta is None else Robot.from_delta(args.delta, model)


def _simulate_gait(args):
    """`(gait, robot_from_file, label)` for `--gait NAME|FILE` and `--eps`."""
    from .._core._library import SEED_GAITS
    from .._io._gaitfile import load_gait

    if args.gait in SEED_GAITS:
        eps = 0.1 if args.eps is None else args.eps
        return SEED_GAITS[args.gait](eps), None, f"{args.gait}, eps = {eps:g}"
    if not os.path.isfile(args.gait):
        raise ValueError(f"--gait: {args.gait!r} is neither a seed gait ({', '.join(sorted(SEED_GAITS))}) "
                         "nor a gait file (.json, .npz, or a result.json)")
    saved = load_gait(args.gait)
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


def _simulate_cmd(args):
    import numpy as np

    from . import _plot
    from .._core._integrate import simulate
    from .._core._period import period_summary
    from .._io._runfolder import atomic_write_json

    gait, file_robot, label = _simulate_gait(args)
    given = args.model is not None or args.radius is not None or args.delta is not None
    robot = _make_robot(args) if (given or file_robot is None) else file_robot
    summ = period_summary(gait, robot, nodes=args.nodes)
    net, err, mm = np.asarray(summ.net), np.asarray(summ.error), summ.mean
    straight = not np.isfinite(float(mm.radius))
    rows = [
        ("gait", label),
        ("robot", f"model {robot.model.name}, R = {float(robot.radius):.5g} L, delta = {float(robot.delta(gait)):.4g}"),
        ("net motion per period", f"dX = {net[0]:+.10e}, dY = {net[1]:+.10e}, dtheta = {net[2]:+.10e}"),
        ("quadrature error bound", f"{float(np.max(err)):.1e}"),
        ("mean velocity (body axes)", f"({mm.velocity[0]:+.6e}, {mm.velocity[1]:+.6e}) L omega"),
        ("mean speed", f"{float(mm.speed):.6e} L omega"),
        ("swimming direction", f"{np.degrees(np.arctan2(float(mm.velocity[1]), float(mm.velocity[0]))):+.2f} deg "
                               "from the body x-axis (centroid to sphere 1) at tau = 0"),
        ("Omega", f"{float(mm.omega):+.6e} omega"),
        ("mean power", f"{float(summ.mean_power):.6e} (6 pi eta R L^2 omega^2)"),
        ("circle radius", "inf (straight)" if straight else f"{float(mm.radius):.6g} L"),
        ("circle centre", "none (straight)" if straight else f"({mm.centre[0]:+.6g}, {mm.centre[1]:+.6g}) L"),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    # Write before the figure, so that a failing figure loses nothing.
    os.makedirs(args.out, exist_ok=True)
    summary = {
        "gait_name": args.gait if file_robot is None and not os.path.isfile(args.gait) else os.path.abspath(args.gait),
        "eps": float(gait.amplitude()),
        "gait": {"mean": np.asarray(gait.mean).tolist(), "cos": np.asarray(gait.cos).tolist(),
                 "sin": np.asarray(gait.sin).tolist()},
        "robot": {"model": robot.model.name, "radius": float(robot.radius), "delta": float(robot.delta(gait))},
        "model": robot.model.name,
        "radius": float(robot.radius),
        "delta": float(robot.delta(gait)),
        "net_motion": [float(x) for x in net],
        "quadrature_error_bound": float(np.max(err)),
        "mean_velocity_body": [float(x) for x in mm.velocity],
        "speed": float(mm.speed),
        "omega": float(mm.omega),
        "mean_power": float(summ.mean_power),
        "radius_of_circle": None if straight else float(mm.radius),
        "circle_centre": None if straight else [float(x) for x in mm.centre],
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
                              title=f"{args.periods} periods, {robot.model.name}")
        if zoom:
            _plot.plot_centroid_path(traj, ax=axes[0, 1], circle=None if straight else (mm.centre, mm.radius),
                                     title=f"centroid path (zoom: {extent:.2g} L across)")
        paths = _plot.save(fig, os.path.join(args.out, "trajectory"))
        print(f"figure: {paths[0]}")
    print(f"summary: {os.path.join(args.out, 'summary.json')}")
    return 0


def _optimize_cmd(args):
    import time

    from .._optim._objectives import Problem
    from .._optim._optimize import Interrupted, OptimizeConfig, optimize
    from .._optim._space import GaitSpace
    from ._report import write_report

    robot = _make_robot(args)
    problem = Problem(
        args.objective,
        direction=args.direction,
        zero_rotation=args.zero_rotation,
        no_translation=args.no_translation,
        target_omega=args.target_omega,
        target_radius=args.target_radius,
        min_speed=args.min_speed,
        tol=args.tol,
    )
    space = GaitSpace(robot, mean=_parse_mean(args.mean), harmonics=args.harmonics, eps_max=args.eps_max,
                      gap=args.gap, margin=args.margin, free_mean=args.free_mean)
    config = OptimizeConfig(
        starts=args.starts, steps=args.steps, optimizer=args.optimizer, learning_rate=args.lr,
        evaluator=args.evaluator, refine_steps=args.refine_steps, refine_top=args.refine_top, seed=args.seed,
        checkpoint_every=args.checkpoint_every, nodes=args.nodes,
    )
    print(f"trijax optimize: {problem.describe()}; model {robot.model.name}, R = {float(robot.radius):.4g} L, "
          f"eps_max = {args.eps_max:g}, H = {args.harmonics}, {args.starts} starts -> {args.out}", file=sys.stderr)
    t0 = time.time()
    try:
        result = optimize(space, problem, config, checkpoint_dir=args.out, resume=args.resume,
                          progress=not args.quiet)
    except Interrupted as e:
        print(f"trijax: interrupted at step {e.step}; state saved in {e.checkpoint}; "
              f"rerun the same command with --resume to continue", file=sys.stderr)
        return 130
    wall = time.time() - t0
    summary = write_report(args.out, result, space, problem, config, vars(args), wall, plots=not args.no_plot)
    width = max(len(k) for k, _ in summary)
    for k, v in summary:
        print(f"{k:<{width}}  {v}")
    return 0 if result.feasible else 1


def _parse_mean(text):
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"--mean must be three comma-separated side lengths, got {text!r}") from None
    if len(vals) != 3:
        raise ValueError(f"--mean must be three comma-separated side lengths, got {text!r}")
    return vals


def build_parser():
    from .._core._library import SEED_GAITS

    parser = _Parser(prog="trijax", description="Simulate and optimise the triangular micro-robot.")
    parser.add_argument("--no-compile-cache", action="store_true",
                        help="do not use JAX's persistent compilation cache (default: on, in $TRIJAX_CACHE_DIR or "
                             "~/.cache/trijax/xla)")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sim = sub.add_parser("simulate", help="simulate a seed gait or a gait file (e.g. an optimiser's result.json)")
    sim.add_argument("--gait", default="generic",
                     help=f"a seed gait ({', '.join(sorted(SEED_GAITS))}; default generic) or a gait file: "
                          ".json/.npz from tj.save_gait, or the result.json of trijax optimize")
    sim.add_argument("--eps", type=_positive(), default=None,
                     help="peak relative side amplitude (default 0.1 for a seed gait; a file's gait is rescaled)")
    _robot_args(sim)
    sim.add_argument("--periods", type=_positive(int), default=20)
    sim.add_argument("--nodes", type=_positive(int), default=None, help="quadrature nodes (a multiple of 4, >= 8)")
    sim.add_argument("--out", default="runs/simulate", help="output folder")
    sim.add_argument("--no-plot", action="store_true")
    sim.set_defaults(func=_simulate_cmd)

    from .._optim._evaluators import EVALUATORS
    from .._optim._objectives import OBJECTIVES
    from .._optim._solvers import OPTIMIZERS

    opt = sub.add_parser("optimize", help="find an optimal gait (the main job)",
                         description="Multi-start gait optimisation; writes result.json, history.csv and "
                                     "figures to --out, checkpoints as it goes (--resume continues).")
    opt.add_argument("--objective", choices=OBJECTIVES, default="efficiency",
                     help="what to maximise (efficiency = mean speed / mean power; power is minimised)")
    opt.add_argument("--direction", type=_finite, default=None,
                     help="for speed-along: angle in radians in the body frame, counter-clockwise from the "
                          "body x-axis (centroid to sphere 1)")
    opt.add_argument("--zero-rotation", action="store_true", help="constrain Omega = 0 (a straight swimmer)")
    opt.add_argument("--no-translation", action="store_true", help="constrain V = 0 (a pure rotor)")
    opt.add_argument("--target-omega", type=_finite, default=None, help="constrain Omega to this value (units omega)")
    opt.add_argument("--target-radius", type=_finite, default=None, help="turn on a circle of this radius (L; >0 CCW)")
    opt.add_argument("--min-speed", type=_positive(), default=None, help="constrain |V| >= this (units L omega)")
    opt.add_argument("--tol", type=_positive(), default=1e-6, help="constraint tolerance (normalised, default 1e-6)")
    _robot_args(opt)
    opt.add_argument("--eps-max", type=_positive(), default=0.2, help="side amplitude bound, fraction of each mean side")
    opt.add_argument("--harmonics", type=_positive(int), default=2)
    opt.add_argument("--mean", default="1,1,1", help="mean sides k,l,m (default 1,1,1)")
    opt.add_argument("--free-mean", action="store_true", help="also optimise the mean shape (perimeter fixed)")
    opt.add_argument("--gap", type=_nonnegative, default=0.0, help="minimum gap between spheres (L)")
    opt.add_argument("--margin", type=_nonnegative, default=0.01, help="triangle margin, fraction of the perimeter")
    opt.add_argument("--starts", type=_positive(int), default=256)
    opt.add_argument("--steps", type=_positive(int), default=300)
    opt.add_argument("--optimizer", choices=OPTIMIZERS, default="adam")
    opt.add_argument("--lr", type=_positive(), default=0.05, help="Adam learning rate (decays 1000x)")
    opt.add_argument("--evaluator", choices=EVALUATORS, default="full",
                     help="full model, or a surrogate for fast search (refined on the full model)")
    opt.add_argument("--refine-steps", type=_positive(int), default=150)
    opt.add_argument("--refine-top", type=_positive(int), default=8)
    opt.add_argument("--nodes", type=_positive(int), default=None, help="quadrature nodes (even)")
    opt.add_argument("--seed", type=_nonnegative_int, default=0)
    opt.add_argument("--checkpoint-every", type=_positive(int), default=50)
    opt.add_argument("--out", default="runs/optimize", help="output folder")
    opt.add_argument("--resume", action="store_true", help="continue the run checkpointed in --out")
    opt.add_argument("--no-plot", action="store_true")
    opt.add_argument("--quiet", action="store_true", help="no progress bar")
    opt.set_defaults(func=_optimize_cmd)
    return parser


def compile_cache_dir() -> str:
    """The persistent compilation cache of the command line: `$TRIJAX_CACHE_DIR`, else
    `$XDG_CACHE_HOME/trijax/xla`, else `~/.cache/trijax/xla`."""
    if os.environ.get("TRIJAX_CACHE_DIR"):
        return os.environ["TRIJAX_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "trijax", "xla")


def _enable_compile_cache() -> None:
    """JAX's persistent compilation cache, so that a second run skips compiling what a
    first one compiled. A cache directory set for JAX already (`JAX_COMPILATION_CACHE_DIR`)
    is respected; an unwritable one only costs the cache."""
    import jax

    if os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return
    folder = compile_cache_dir()
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if not args.no_compile_cache:
        _enable_compile_cache()
    try:
        return args.func(args)
    except ValueError as e:
        print(f"trijax: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trijax: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a reader that closed (e.g. `| head`)
        sys.stderr.close()
        return 141


if __name__ == "__main__":
    sys.exit(main())
