"""Figures: trajectories with the sphere paths, gaits over a period, shape-space loops."""

from __future__ import annotations

import numpy as np

from .. import _checks as checks


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


SPHERE_COLOURS = ("tab:red", "tab:green", "tab:blue")


def plot_trajectory(traj, radius=None, ax=None, circle=None, snapshots: int = 6, title=None):
    """Centroid and sphere paths of a `Trajectory`; robot drawn (to scale) at `snapshots` times.

    `circle`: optional `(centre, radius)` of the exact per-period circle, drawn dashed.
    """
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(5.5, 5.0))
    spheres = np.asarray(traj.spheres)
    centroid = np.asarray(traj.centroid)
    for i in range(3):
        ax.plot(spheres[:, i, 0], spheres[:, i, 1], lw=0.6, color=SPHERE_COLOURS[i],
                label=f"sphere {i + 1}")
    ax.plot(centroid[:, 0], centroid[:, 1], "k-", lw=1.2, label="centroid")
    per = (len(centroid) - 1)
    for j in np.linspace(0, per, snapshots).astype(int):
        if radius is not None:
            draw_robot(ax, spheres[j], radius, alpha=0.35, rod_colour="0.5", rod_width=0.8, zorder=1)
        else:
            tri = np.vstack([spheres[j], spheres[j][:1]])
            ax.plot(tri[:, 0], tri[:, 1], color="0.5", lw=0.8)
    if circle is not None and np.isfinite(circle[1]):
        t = np.linspace(0, 2 * np.pi, 400)
        c, r = np.asarray(circle[0]), float(circle[1])
        ax.plot(c[0] + r * np.cos(t), c[1] + r * np.sin(t), "k--", lw=0.8, label="exact circle")
    ax.set_aspect("equal")
    ax.set_xlabel("X / L")
    ax.set_ylabel("Y / L")
    ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_centroid_path(traj, ax=None, circle=None, title=None):
    """The centroid's path alone, at its own scale (for robots that barely move): the path
    within the strokes (grey), its positions at the period ends (black, stroboscopic), the
    start and the end, and the exact per-period circle (`circle = (centre, radius)`), on
    which the period ends lie."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(3.4, 3.4))
    c = np.asarray(traj.centroid)
    t = np.asarray(traj.times)
    ends = np.isclose(np.mod(t + 1e-9, 2 * np.pi), 1e-9, atol=1e-7)
    ax.plot(c[:, 0], c[:, 1], "-", color="0.65", lw=0.6, label="centroid")
    ax.plot(c[ends, 0], c[ends, 1], ".", color="k", ms=2.5, label="period ends")
    ax.plot(c[0, 0], c[0, 1], "o", color="tab:green", ms=4, label="start")
    ax.plot(c[-1, 0], c[-1, 1], "s", color="tab:red", ms=4, label="end")
    if circle is not None and np.isfinite(circle[1]):
        phi = np.linspace(0, 2 * np.pi, 400)
        centre, r = np.asarray(circle[0]), float(circle[1])
        ax.plot(centre[0] + r * np.cos(phi), centre[1] + r * np.sin(phi), "k--", lw=0.7, label="exact circle")
    span = np.ptp(c, axis=0)
    if span.min() > 0.1 * span.max():  # a loop: keep the geometry
        ax.set_aspect("equal", adjustable="datalim")
    else:  # a line: rounding-level wobble must not fill the axis
        axis = int(np.argmin(span))
        mid = float(np.mean(c[:, axis]))
        half = 0.25 * float(span.max())
        (ax.set_ylim if axis == 1 else ax.set_xlim)(mid - half, mid + half)
    ax.set_xlabel("X / L")
    ax.set_ylabel("Y / L")
    ax.ticklabel_format(style="sci", scilimits=(-2, 3))
    ax.legend(fontsize=6.5, loc="best")
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_sides(gait, ax=None, samples: int = 400, sides=None):
    """The three sides over one period (`sides`: `gait.sides` at `samples` equispaced times
    over `[0, 2 pi]`, if already computed)."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 3.2))
    sides = np.asarray(gait.sides(np.linspace(0, 2 * np.pi, samples)) if sides is None else sides)
    tau = np.linspace(0, 2 * np.pi, len(sides))
    # Mirror-symmetric gaits (straight swimmers, zero rotation) have l = m: l is drawn wide
    # and pale under a dashed m, so that two equal sides stay visible as two.
    styles = ({}, {"lw": 3.2, "alpha": 0.55}, {"ls": "--"})
    for i, (name, style) in enumerate(zip("klm", styles)):
        ax.plot(tau, sides[:, i], label=name, **{"lw": 1.5, **style})
    ax.set_xlabel(r"fast time $\tau = \omega t$ (rad; one period $2\pi$)")
    ax.set_ylabel("side length / L")
    ax.set_xlim(0, 2 * np.pi)
    ax.legend(fontsize=8)
    return ax


def plot_shape_loop(gait, ax=None, samples: int = 400, sides=None):
    """The gait's loop in shape space (k, l, m) - mean, projected on three planes (`sides`
    as for `plot_sides`)."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(5.0, 4.0))
    sides = gait.sides(np.linspace(0, 2 * np.pi, samples)) if sides is None else sides
    dev = np.asarray(sides) - np.asarray(gait.mean)
    for (i, j), style in zip(((0, 1), (1, 2), (2, 0)), ("-", "--", ":")):
        ax.plot(dev[:, i], dev[:, j], style, label=f"({'klm'[i]}, {'klm'[j]})")
        ax.plot(dev[0, i], dev[0, j], "ko", ms=3)
    ax.set_aspect("equal")
    ax.set_xlabel("first side's deviation / L")
    ax.set_ylabel("second side's deviation / L")
    # Outside the axes: a closed loop has no empty corner to be sure of.
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="(first, second)", title_fontsize=7)
    return ax


def save(fig, path_stem, tight: bool = True):
    """Save a figure as PNG (150 dpi) and PDF; returns the paths. `tight=False` for figures
    with constrained layout, which fits them already (cropping again lays the text out a
    second time, the costly part of saving). The figure is closed."""
    paths = [f"{path_stem}.png", f"{path_stem}.pdf"]
    for p in paths:
        fig.savefig(p, dpi=150, bbox_inches="tight" if tight else None)
        # The PDF keeps the layout solved for the PNG (the same to about a point), not a
        # second solve: that was 40% of the time of saving both.
        fig.set_layout_engine("none")
    _plt().close(fig)
    return paths


def _path_extent(points, target):
    """`(points and target, their extent)`: what a navigation view is framed on."""
    allp = np.concatenate([np.asarray(points)[:, :2]] + ([np.asarray(target)[None, :2]] if target is not None else []))
    return allp, float(max(np.ptp(allp, axis=0).max(), 1e-12))


def _frame_path(ax, allp, extent, target):
    """The target pose (a cross and a heading arrow) and the frame of a navigation view:
    equal axes around `allp` with a margin of 0.3 `extent`, lengths in `L`."""
    if target is not None:
        t = np.asarray(target, float)
        ax.plot(t[0], t[1], "kx", ms=6, label="target")
        ax.annotate("", xy=(t[0] + 0.08 * extent * np.cos(t[2]), t[1] + 0.08 * extent * np.sin(t[2])),
                    xytext=(t[0], t[1]), arrowprops=dict(arrowstyle="->", lw=0.8))
    lo, hi = allp.min(axis=0) - 0.3 * extent, allp.max(axis=0) + 0.3 * extent
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("X / L")
    ax.ticklabel_format(style="sci", scilimits=(-2, 2))


def plot_navigation(paths, ax=None, base=(1.0, 1.0, 1.0), target=None, glyphs: int = 8, title=None,
                    shrink: float = 0.25, legend=None):
    """Paths of navigation runs and the robot drawn along them.

    `paths`: `[(label, poses (T + 1, 3) at the period starts, centroid (S, 2) or None
    within the periods, style)]`; `style`: `color`, and optionally `marker` (at the period
    starts, default `"."`; `""` for none), `lw`, `alpha`, and `glyphs` (this path's robot
    count, default `glyphs`; 0 for none). The robot (its base shape: every period starts
    there) is drawn at evenly spaced period starts, shrunk so that it spans `shrink` of the
    paths' extent (the paths are thousandths of a body length: at its own size the robot
    would cover them); the shrink factor is in the legend. `target`: the target pose, drawn
    as a cross and an arrow. `legend`: keyword arguments of the legend (default: best
    place, inside)."""
    from .._core._geometry import lab_positions

    if (isinstance(paths, (str, bytes)) or not hasattr(paths, "__len__") or not len(paths)
            or not all(hasattr(p, "__len__") and len(p) == 4 for p in paths)):
        raise ValueError("plot_navigation: paths must be a non-empty list of (label, poses, centroid or None, "
                         f"style) tuples, got {type(paths).__name__}")
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(4.0, 3.6))
    allp, extent = _path_extent(np.concatenate([np.asarray(p)[:, :2] for _, p, _, _ in paths]), target)
    sides = np.asarray(base, float)
    body = np.asarray(lab_positions(sides, np.zeros(3)))
    size = float(np.ptp(body, axis=0).max())
    factor = shrink * extent / size
    for label, poses, centroid, style in paths:
        poses = np.asarray(poses)
        colour = style.get("color", "k")
        if centroid is not None:
            c = np.asarray(centroid)
            ax.plot(c[:, 0], c[:, 1], lw=0.3, color=colour, alpha=0.3)
        marker = style.get("marker", ".")
        ax.plot(poses[:, 0], poses[:, 1], marker + "-", ms=2.0, lw=style.get("lw", 0.9), color=colour,
                alpha=style.get("alpha", 1.0), label=f"{label}: {len(poses) - 1} periods")
        n_glyphs = style.get("glyphs", glyphs)
        for j in np.unique(np.linspace(0, len(poses) - 1, n_glyphs).astype(int)) if n_glyphs else ():
            g = poses[j]
            body = np.asarray(lab_positions(sides, np.array([0.0, 0.0, g[2]])))
            pts = g[:2] + factor * (body - body.mean(axis=0))
            ax.fill(pts[:, 0], pts[:, 1], color=colour, alpha=0.3, lw=0)
            tri = np.vstack([pts, pts[:1]])
            ax.plot(tri[:, 0], tri[:, 1], color=colour, lw=0.6)
            for i in range(3):
                ax.plot(*pts[i], "o", ms=1.5, color=SPHERE_COLOURS[i])
    # Framed on the period starts: within a period the centroid swings further than it
    # advances (the faint lines run off the frame).
    _frame_path(ax, allp, extent, target)
    ax.set_ylabel("Y / L")
    ax.plot([], [], " ", label=f"robot drawn {factor:.2g} x size")
    within = any(c is not None for _, _, c, _ in paths)
    dots = any(st.get("marker", ".") for _, _, _, st in paths)
    heading = "; ".join(([] if not dots else ["dots: period starts"]) + (["faint: within"] if within else []))
    ax.legend(**dict(dict(fontsize=6.5, loc="best", title=heading or None, title_fontsize=6), **(legend or {})))
    if title:
        ax.set_title(title, fontsize=8)
    return ax


class RobotArtist:
    """The robot drawn to scale on `ax` (`draw_robot`): three spheres (filled circles of
    the spheres' radius) and the three rods between their centres. `move(spheres)` puts
    them at new centres `(3, 2)` (an animation's update); `artists` lists what it drew."""

    def __init__(self, ax, spheres, radius, colours=SPHERE_COLOURS, alpha=0.75, rod_colour="0.3", rod_width=1.2,
                 fill=True, zorder=3):
        plt = _plt()
        if not hasattr(ax, "add_patch"):
            raise ValueError(f"draw_robot: ax must be matplotlib axes, got {type(ax).__name__}")
        spheres = _centres(spheres, "draw_robot")
        radius = checks.number("draw_robot: radius", radius, "> 0")
        self.rods, = ax.plot([], [], color=rod_colour, lw=rod_width, zorder=zorder)
        kw = dict(color=colours[0], alpha=alpha, lw=0) if fill else dict(fill=False, lw=0.7, ls="--", alpha=alpha)
        self.balls = []
        for i in range(3):
            kw["color" if fill else "edgecolor"] = colours[i]
            self.balls.append(ax.add_patch(plt.Circle(tuple(spheres[i]), float(radius), zorder=zorder, **kw)))
        self.move(spheres)

    @property
    def artists(self):
        return [self.rods, *self.balls]

    def move(self, spheres):
        spheres = _centres(spheres, "RobotArtist.move")
        tri = np.vstack([spheres, spheres[:1]])
        self.rods.set_data(tri[:, 0], tri[:, 1])
        for ball, c in zip(self.balls, spheres):
            ball.center = (float(c[0]), float(c[1]))
        return self.artists


def _centres(spheres, what: str) -> np.ndarray:
    """Sphere centres as a finite `(3, 2)` float array, or a `ValueError` naming `what`."""
    try:
        c = np.asarray(spheres, float)
    except (TypeError, ValueError):
        c = None
    if c is None or c.shape != (3, 2) or not np.isfinite(c).all():
        shape = "not numbers" if c is None else f"shape {c.shape}" if c.shape != (3, 2) else "non-finite values"
        raise ValueError(f"{what}: spheres must be three finite centres (3, 2), got {shape}")
    return c


def draw_robot(ax, spheres, radius, **style) -> RobotArtist:
    """Draw the robot with sphere centres `spheres` `(3, 2)` and sphere radius `radius` (the
    axes' units) on `ax`; `style`: `colours`, `alpha`, `rod_colour`, `rod_width`, `fill`
    (False: dashed outlines, e.g. a target pose), `zorder`. Returns the `RobotArtist`."""
    return RobotArtist(ax, spheres, radius, **style)


def animate_navigation(path, frames, radius, target=None, base=(1.0, 1.0, 1.0), fps: int = 10, dpi: int = 100,
                       title=None):
    """A GIF of the robot moving through a navigation sequence: `frames`, a
    `trijax._nav._frames.Frames` (poses and exact shapes, period by period). Two panels:
    the robot to scale (spheres at their radius `radius`, rods; the target pose drawn as
    dashed outlines of the base shape, the centroid's path so far), and the same path
    zoomed in (paths are thousandths of `L`) with the period starts, the target (cross and
    heading arrow) and the robot shrunk to a quarter of the view. Written with
    Pillow (`path`, `.gif`); returns the number of frames."""
    from PIL import Image

    from .._core._geometry import lab_positions

    plt = _plt()
    spheres = np.asarray(frames.spheres)
    poses = np.asarray(frames.poses)
    times = np.asarray(frames.times)
    starts = np.isclose(times, np.round(times))
    fig, (big, zoom) = plt.subplots(1, 2, figsize=(6.4, 3.2), dpi=dpi, layout="constrained")
    ghost = None
    pts = spheres.reshape(-1, 2)
    if target is not None:
        target = np.asarray(target, float)
        ghost = np.asarray(lab_positions(np.asarray(base, float), target))
        pts = np.concatenate([pts, ghost])
    lo, hi = pts.min(axis=0) - 1.3 * radius, pts.max(axis=0) + 1.3 * radius
    big.set_xlim(lo[0], hi[0])
    big.set_ylim(lo[1], hi[1])
    big.set_aspect("equal")
    big.set_xlabel("X / L")
    big.set_ylabel("Y / L")
    big.set_title("to scale", fontsize=8)
    if ghost is not None:
        draw_robot(big, ghost, radius, fill=False, alpha=0.6, rod_colour="0.6", rod_width=0.6, zorder=2)
        big.plot([], [], "--", color="0.5", lw=0.7, label="target pose")
    robot = draw_robot(big, spheres[0], radius)
    big_path, = big.plot([], [], "k-", lw=0.8, label="centroid")
    big.legend(fontsize=6, loc="lower right")
    label = big.text(0.02, 0.97, "", transform=big.transAxes, va="top", fontsize=7)

    allp, extent = _path_extent(poses, target)
    size = float(np.ptp(spheres[0], axis=0).max() + 2 * radius)
    shrink = 0.25 * extent / size
    zoom.set_title(f"zoomed: robot drawn {shrink:.2g} x size", fontsize=8, loc="right")  # the left holds the axis offset (1e-3)
    _frame_path(zoom, allp, extent, target)
    zoom_path, = zoom.plot([], [], "-", color="tab:blue", lw=0.6, label="centroid")
    zoom_dots, = zoom.plot([], [], ".", color="tab:blue", ms=2.5, label="period starts")
    small = draw_robot(zoom, spheres[0], shrink * radius, rod_width=0.8)
    zoom.legend(fontsize=6, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=8)
    # Lay the figure out once: the constrained layout would be solved again for every frame.
    fig.canvas.draw()
    fig.set_layout_engine("none")
    n = int(np.max(times))

    def draw(i):
        c = poses[i, :2]
        robot.move(spheres[i])
        big_path.set_data(poses[: i + 1, 0], poses[: i + 1, 1])
        zoom_path.set_data(poses[: i + 1, 0], poses[: i + 1, 1])
        done = starts[: i + 1]
        zoom_dots.set_data(poses[: i + 1][done, 0], poses[: i + 1][done, 1])
        small.move(c + shrink * (spheres[i] - c))
        label.set_text(f"period {times[i]:.2f} of {n}")
        return [*robot.artists, *small.artists, big_path, zoom_path, zoom_dots, label]

    # The axes, ticks, legends and titles (most of the drawing time: text) are drawn once;
    # each frame restores that background and draws only what moves, then reads the canvas.
    moving = draw(0)
    for a in moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for i in range(len(times)):
        draw(i)
        canvas.restore_region(background)
        for a in moving:
            a.axes.draw_artist(a)
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB"))
    plt.close(fig)
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return len(times)
