"""Command line: `trijax simulate ...` (and, with the optimiser, `trijax optimize ...`)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _positive(kind=float):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        if not (value > 0) or (kind is float and not math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return value

    return parse


def _robot_args(p):
    from ._robot import MODELS

    p.add_argument("--model", choices=MODELS, default="rpy", help="hydrodynamic model (default rpy)")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--radius", type=_positive(), help="sphere radius R in units of L (default 0.1333 = delta 0.1)")
    size.add_argument("--delta", type=_positive(), help="the seed's delta = 3R/(4L) (default 0.1)")


def _make_robot(args):
    from ._robot import Robot

    if args.radius is not None:
        return Robot(args.radius, args.model)
    return Robot.from_delta(0.1 if args.delta is None else args.delta, args.model)


def _simulate_cmd(args):
    import numpy as np

    from . import _plot
    from ._library import SEED_GAITS
    from ._period import mean_motion, net_motion_and_error
    from ._simulate import simulate

    gait = SEED_GAITS[args.gait](args.eps)
    robot = _make_robot(args)
    net, err = net_motion_and_error(gait, robot, nodes=args.nodes)
    mm = mean_motion(gait, robot, nodes=args.nodes)
    traj = simulate(gait, robot, periods=args.periods, compose=True)
    rows = [
        ("gait", f"{args.gait}, eps = {args.eps:g}"),
        ("robot", f"model {robot.model}, R = {float(robot.radius):.5g} L, delta = {float(robot.delta(gait)):.4g}"),
        ("net motion per period", f"dX = {net[0]:+.10e}, dY = {net[1]:+.10e}, dtheta = {net[2]:+.10e}"),
        ("quadrature error bound", f"{float(np.max(err)):.1e}"),
        ("mean velocity (body axes)", f"({mm.velocity[0]:+.6e}, {mm.velocity[1]:+.6e}) L omega"),
        ("mean speed", f"{float(mm.speed):.6e} L omega"),
        ("Omega", f"{float(mm.omega):+.6e} omega"),
        ("circle radius", f"{float(mm.radius):.6g} L" if np.isfinite(mm.radius) else "inf (straight)"),
        ("circle centre", f"({mm.centre[0]:+.6g}, {mm.centre[1]:+.6g}) L"),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    os.makedirs(args.out, exist_ok=True)
    summary = {
        "gait": args.gait,
        "eps": args.eps,
        "model": robot.model,
        "radius": float(robot.radius),
        "delta": float(robot.delta(gait)),
        "net_motion": [float(x) for x in net],
        "quadrature_error_bound": float(np.max(err)),
        "mean_velocity_body": [float(x) for x in mm.velocity],
        "speed": float(mm.speed),
        "omega": float(mm.omega),
        "radius_of_circle": float(mm.radius) if np.isfinite(mm.radius) else None,
        "circle_centre": [float(x) for x in mm.centre] if np.isfinite(mm.radius) else None,
    }
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    if not args.no_plot:
        plt = _plot._plt()
        fig, ax = plt.subplots(figsize=(5.5, 5.0))
        _plot.plot_trajectory(traj, radius=robot.radius, ax=ax, circle=(mm.centre, mm.radius),
                              title=f"{args.gait} gait, {args.periods} periods, {robot.model}")
        paths = _plot.save(fig, os.path.join(args.out, "trajectory"))
        print(f"figure: {paths[0]}")
    print(f"summary: {os.path.join(args.out, 'summary.json')}")
    return 0


def build_parser():
    from ._library import SEED_GAITS

    parser = _Parser(prog="trijax", description="Simulate and optimise the triangular micro-robot.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sim = sub.add_parser("simulate", help="simulate one of the seed's gaits")
    sim.add_argument("--gait", choices=sorted(SEED_GAITS), default="generic")
    sim.add_argument("--eps", type=_positive(), default=0.1, help="side amplitude / L (default 0.1)")
    _robot_args(sim)
    sim.add_argument("--periods", type=_positive(int), default=20)
    sim.add_argument("--nodes", type=_positive(int), default=None, help="quadrature nodes (even)")
    sim.add_argument("--out", default="runs/simulate", help="output folder")
    sim.add_argument("--no-plot", action="store_true")
    sim.set_defaults(func=_simulate_cmd)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except ValueError as e:
        print(f"trijax: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trijax: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
