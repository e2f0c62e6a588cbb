"""trijax against the peer a user would pick instead: SoftMobility, on the same robot and gaits.

**The peer.** SoftMobility (PyPI `softmobility`, 1.2.0, C. Eloy; BSD) is a JAX library for
deformable assemblies of rigid spheres in Stokes flow: a body is a list of spheres whose
body-frame positions and Rodrigues orientations are functions of degrees of freedom
(`dofs`), design parameters and time; at every right-hand side it builds the 6N x 6N
grand mobility (far-field Rotne-Prager-Yamakawa translation, rotation and coupling
blocks), inverts it, projects it onto the body's rigid motions and its `dofs`, and
`FlowBodyRollout.rollout` integrates the lab pose and the `dofs` with a fixed-step RK4
(`jax.lax.scan`; `jax.jit`, `jax.vmap`, `jax.grad` through it). It has no per-period map:
a period is a time integration, and its accuracy is set by the step count.

**The same robot.** Three spheres of radius `R = 0.1` (`_common.py`), their body-frame
centres prescribed through `time` from the gait's sides exactly as trijax's body frame
(centroid origin, x-axis to sphere 1, counter-clockwise labels); the 3 mean sides and
`6 H` Fourier coefficients are the peer's design vector. Torque-free spheres (trijax's
`spin="free"`): each sphere's orientation is `(0, 0, phi_i)` with `phi_i` a free `dof`
(no force or torque on it), so the peer solves for the spin rates with zero torques; the
out-of-plane torques vanish by the mirror symmetry `z -> -z`. With zero torques the peer's
translation-translation block is the RPY mobility of trijax's `"rpy"` model, so both codes
compute the same physics. Net motion: the peer's final lab position `(x, y)` and the
`z` component of its final Rodrigues vector, from the origin at `tau = 0`, period `2 pi`.

**Correctness first.** Reference: `tj.net_motion` at `N = 1024` nodes, cross-checked against
the independent scipy baseline (`baseline_scipy.py`, DOP853, rtol 1e-9) on a few gaits.
Errors of both codes are `_common.relative_error` against it, max over the gaits. The peer's
step count is scanned (`n = 32 * 2^(k/2)`, then bisected to 3%) and its settings are the
smallest `n` found whose error is at most 1e-6 and 1e-9 (RK4: the error falls as `n^-4`). The scan and the timings use the peer's own RK4 step
(`FlowBodyRollout._step_rk4`, the step `rollout` scans) in a `jax.lax.fori_loop` with a traced
step count, so that one compiled program serves every `n` (each `rollout` length is a new
compilation of minutes on this machine); the public `rollout` at the 1e-6 setting is run
too and must agree to 1e-12, and its rate is reported beside.

**Speed.** Gait-periods per second, both codes in this process, `jax.jit`, after warm-up,
`jax.block_until_ready`, timed in alternating rounds (trijax, then the peer at each
setting) and each quantity's best round kept, so that the machine's drift does not enter
the ratios: trijax at its default accuracy at the peer's batch
and at 10^4 (its throughput), under `jax.jit` and as its eager call (certified validation
included; split over one host thread per core), the peer at its batch (`--batch`, vmapped). Gradients of
`|dZ|^2` (`dZ = dX + i dY`) w.r.t. the `6 H` Fourier coefficients: trijax `jax.grad` of the
batch sum (`bench_gradient.functions`); the peer forward mode (`jax.jacfwd`, per gait,
vmapped): an earlier measurement (issue 16) found its reverse mode through the RK4 scan did
not finish compiling, and its forward-mode program alone compiles for minutes
(`--reverse-timeout S` tries the reverse mode in a subprocess). The peer's gradients are
checked against trijax's. Ratios are trijax/peer throughputs (trijax at 10^4).

    PYTHONPATH=.:/path/to/peer-site python benchmarks/bench_peer.py [--batch 16]

Install the peer without its notebook dependencies (jupyterlab, ipywidgets) into a
separate folder (README, "The peer"): it imports only jax, numpy, optax, sympy, pyyaml.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import subprocess
import sys
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import trijax as tj  # noqa: E402
from _common import (  # noqa: E402
    RADIUS, RESULTS, benchmark_gaits, mean_call_time, relative_error, take, write_json,
)

HARMONICS = 2
REFERENCE_NODES = 1024
TARGETS = (1e-6, 1e-9)
STEP_GRID = tuple(int(round(32 * 2 ** (k / 2))) for k in range(13))  # 32 ... 2048
THROUGHPUT_BATCH = 10_000
INSTALL = ("pip download softmobility==1.2.0 --no-deps -d DL && pip install --no-deps --target SITE "
           "DL/softmobility-1.2.0-py3-none-any.whl sympy mpmath pyyaml; then PYTHONPATH=.:SITE")


def peer_available():
    try:
        import softmobility  # noqa: F401
    except ImportError:
        return False
    return True


# ---------------------------------------------------------------- the robot in the peer


def _sides(design, tau, harmonics):
    """Sides `(k, l, m)` at `tau` from the design vector `[mean(3), cos(3 H), sin(3 H)]`."""
    mean = design[:3]
    cos = design[3:3 + 3 * harmonics].reshape(3, harmonics)
    sin = design[3 + 3 * harmonics:].reshape(3, harmonics)
    n = jnp.arange(1, harmonics + 1)
    return mean + cos @ jnp.cos(n * tau) + sin @ jnp.sin(n * tau)


def _body_frame(q):
    """Sphere centres (3 x 2) in trijax's body frame: sphere 1 at the origin, 2 on the x-axis,
    3 above it (counter-clockwise), moved to the centroid and turned so that sphere 1 lies on
    the positive x-axis (written here, not taken from trijax)."""
    k, l, m = q[0], q[1], q[2]
    px = (k * k + l * l - m * m) / (2.0 * l)
    py = jnp.sqrt(k * k - px * px)
    pts = jnp.array([[0.0, 0.0], [l, 0.0], [px, py]])
    pts = pts - pts.mean(axis=0)
    n = jnp.sqrt(pts[0] @ pts[0])
    c, s = pts[0, 0] / n, pts[0, 1] / n
    return jnp.stack([c * pts[:, 0] + s * pts[:, 1], -s * pts[:, 0] + c * pts[:, 1]], axis=1)


def _sphere_functions(i, harmonics):
    # The peer checks that these take exactly (dofs, design, time): no default arguments.
    def position(dofs, design, time):
        p = _body_frame(_sides(design, time[0], harmonics))[i]
        return jnp.array([p[0], p[1], 0.0])

    def orientation(dofs, design, time):
        return jnp.array([0.0, 0.0, dofs[i]])  # the free spin of sphere i about z

    return position, orientation


def peer_robot(harmonics=HARMONICS, radius=RADIUS):
    """The triangle as a SoftMobility body with three free spins, and its rollout."""
    import softmobility as sm

    # The peer prints every added variable and warns that an empty body has no geometry.
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        body = sm.SoftBody()
        for i in range(3):
            body.add_dof(f"spin{i}", 0.0)
        for j in range(3 + 6 * harmonics):
            body.add_design(f"gait{j}", 1.0 if j < 3 else 0.0)
        for i in range(3):
            position, orientation = _sphere_functions(i, harmonics)
            body.add_sphere(sm.Sphere(radius=radius, position=position, orientation=orientation))
    return sm.FlowBodyRollout(soft_body=body, flow=sm.no_flow())


def designs(gait):
    b = gait.mean.shape[0]
    return jnp.concatenate([gait.mean, gait.cos.reshape(b, -1), gait.sin.reshape(b, -1)], axis=1)


def peer_functions(rollout, harmonics=HARMONICS):
    """`(net, loss_jacobian)`, jitted and vmapped over designs, with the step count traced."""
    zero = jnp.zeros(3)

    def net(design, steps):
        dt = 2.0 * jnp.pi / steps
        carry = jax.lax.fori_loop(
            0, steps, lambda t, c: rollout._step_rk4(c, t, design, dt)[0], (zero, zero, zero))
        pos, ori, _ = carry
        return jnp.stack([pos[0], pos[1], ori[2]])

    def loss(coeffs, mean, steps):
        d = net(jnp.concatenate([mean, coeffs]), steps)
        return d[0] ** 2 + d[1] ** 2

    fwd = jax.jit(jax.vmap(net, in_axes=(0, None)))
    jac = jax.jit(jax.vmap(jax.jacfwd(loss), in_axes=(0, 0, None)))
    return fwd, jac


def peer_public_net(rollout, steps):
    """The same through the public `rollout` (one compilation per step count)."""
    def one(design):
        pos, ori, _ = rollout.rollout(2.0 * np.pi / steps, steps, design=design)
        return jnp.stack([pos[-1, 0], pos[-1, 1], ori[-1, 2]])

    return jax.jit(jax.vmap(one))


def _first_call(fn, *args):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return out, time.perf_counter() - t0


REVERSE_CODE = """
import sys, time; sys.path.insert(0, %r)
import jax, jax.numpy as jnp, numpy as np
import bench_peer as bp
from _common import benchmark_gaits
roll = bp.peer_robot()
d = bp.designs(benchmark_gaits(1))[0]
def loss(coeffs):
    pos, ori, _ = roll.rollout(2 * np.pi / %d, %d, design=jnp.concatenate([d[:3], coeffs]))
    return pos[-1, 0] ** 2 + pos[-1, 1] ** 2
t0 = time.perf_counter()
jax.jit(jax.grad(loss)).lower(d[3:]).compile()
print("compiled", time.perf_counter() - t0)
"""


def reverse_compile(steps, timeout):
    """Seconds to compile the peer's reverse-mode gradient through `rollout`, or None if it
    did not finish within `timeout` (a fresh process, killed then)."""
    code = REVERSE_CODE % (os.path.dirname(os.path.abspath(__file__)), steps, steps)
    try:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    for line in res.stdout.splitlines():
        if line.startswith("compiled"):
            return float(line.split()[1])
    raise RuntimeError(f"reverse-mode compile failed: {res.stderr[-2000:]}")


def step_settings(error, grid=STEP_GRID, targets=TARGETS):
    """For each target the smallest step count found whose `error(steps)` meets it: the grid
    until the tightest target is met, then a bisection between the last failing and first
    passing count to 3% (the error of RK4 falls monotonically, as `n^-4`). `error` caches."""
    for steps in grid:
        if error(steps) <= min(targets):
            break
    settings = []
    for target in targets:
        done = {n: error(n) for n in grid if n <= steps}  # cached values
        passing = [n for n in sorted(done) if done[n] <= target]
        if not passing:
            print(f"  the peer does not reach {target:.0e} within {grid[-1]} steps")
            continue
        lo, hi = max([n for n in done if n < passing[0]], default=passing[0]), passing[0]
        while hi - lo > max(1, lo // 32):
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if error(mid) <= target else (mid, hi)
        settings.append(dict(target=target, steps=hi, max_rel_err=error(hi)))
    return settings


# ---------------------------------------------------------------- the benchmark


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=16, help="gaits for the accuracy scan and the peer's timing")
    p.add_argument("--grad-batch", type=int, default=4, help="gaits for the peer's gradient timing")
    p.add_argument("--scipy-gaits", type=int, default=3)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--reverse-timeout", type=float, default=0.0,
                   help="try compiling the peer's reverse mode in a subprocess for this many seconds (0: skip)")
    p.add_argument("--out", default=RESULTS)
    args = p.parse_args(argv)
    if not peer_available():
        print(f"peer benchmark skipped: softmobility is not importable (install: {INSTALL})")
        write_json(args.out, "peer.json", dict(skipped=True, note="softmobility not importable; " + INSTALL))
        return None
    import softmobility as sm

    load0 = os.getloadavg()
    print(f"trijax vs SoftMobility {sm.__version__} (RPY, torque-free spheres, H = {HARMONICS}, R = {RADIUS}); "
          f"{os.cpu_count()} CPUs, load average {load0[0]:.2f}")
    robot = tj.Robot(RADIUS, "rpy")
    gait = benchmark_gaits(max(args.batch, THROUGHPUT_BATCH))
    small = take(gait, slice(0, args.batch))

    # Reference and its cross-check against the scipy baseline.
    import baseline_scipy

    ref = np.asarray(jax.jit(lambda g: tj.net_motion(g, robot, nodes=REFERENCE_NODES))(small))
    arrays = [np.asarray(x)[: args.scipy_gaits] for x in (small.mean, small.cos, small.sin)]
    scipy_net = np.array([baseline_scipy.net_motion(m, c, s, RADIUS, "rpy")[0] for m, c, s in zip(*arrays)])
    scipy_diff = float(relative_error(scipy_net, ref[: args.scipy_gaits]).max())
    print(f"reference: tj.net_motion at N = {REFERENCE_NODES}; scipy baseline (DOP853, rtol 1e-9) on "
          f"{args.scipy_gaits} gaits: max rel. diff {scipy_diff:.1e}")
    if not scipy_diff < 1e-7:
        raise RuntimeError(f"reference and scipy baseline disagree: {scipy_diff}")

    # trijax at its default accuracy.
    tj_fwd = jax.jit(lambda g: tj.net_motion(g, robot))
    tj_err = float(relative_error(np.asarray(tj_fwd(small)), ref).max())

    # The peer: step-count scan on one compiled program.
    roll = peer_robot()
    fwd, jac = peer_functions(roll)
    d_small = designs(small)
    _, peer_compile = _first_call(fwd, d_small, 8)
    errors = {}

    def error(steps):
        if steps not in errors:
            errors[steps] = float(relative_error(np.asarray(fwd(d_small, steps)), ref).max())
            print(f"  peer RK4, {steps:5d} steps per period: max rel. error {errors[steps]:.2e}", flush=True)
        return errors[steps]

    settings = step_settings(error)
    scan = [dict(steps=n, max_rel_err=errors[n]) for n in sorted(errors)]
    if not settings:
        raise RuntimeError("the peer reaches none of the accuracy settings")

    # The public rollout at the first setting: the same numbers.
    n6 = settings[0]["steps"]
    public = peer_public_net(roll, n6)
    pub_out, pub_compile = _first_call(public, d_small)
    pub_diff = float(np.abs(np.asarray(pub_out) - np.asarray(fwd(d_small, n6))).max() / np.abs(ref).max())
    print(f"  public FlowBodyRollout.rollout at {n6} steps vs the fori_loop of its step: max diff {pub_diff:.1e}")
    if not pub_diff < 1e-12:
        raise RuntimeError(f"public rollout disagrees with its step in a fori_loop: {pub_diff}")

    # Gradients: check the peer's against trijax's.
    from bench_gradient import functions

    g_small = take(small, slice(0, args.grad_batch))
    _, _, tj_grad_small = functions(robot, g_small.mean)
    gc, gs = tj_grad_small(g_small.cos, g_small.sin)
    tj_g = np.concatenate([np.asarray(gc).reshape(args.grad_batch, -1), np.asarray(gs).reshape(args.grad_batch, -1)], 1)
    coeffs = designs(g_small)[:, 3:]
    _, peer_grad_compile = _first_call(jac, coeffs, g_small.mean, n6)

    # Timings, in alternating rounds: each round times trijax and then the peer at each
    # setting once, and each quantity keeps its best round. The machine's speed drifts by up
    # to 2x within minutes, and timing one code after the other would put the drift into
    # the ratio.
    rep = args.repeats
    big = take(gait, slice(0, THROUGHPUT_BATCH))
    _, _, tj_grad_big = functions(robot, big.mean)
    # trijax's eager call too (certified validation and refinement included), which splits a
    # concrete batch over one host thread per core (trijax/_core/_streams.py).
    def tj_eager(g):
        return tj.net_motion(g, robot)

    eager_diff = float(np.abs(np.asarray(tj_eager(big)) - np.asarray(tj_fwd(big))).max() / np.abs(ref).max())
    if not eager_diff < 1e-12:
        raise RuntimeError(f"trijax's eager and jitted maps disagree: {eager_diff}")
    for f, a in ((tj_fwd, (small,)), (tj_fwd, (big,)), (tj_grad_big, (big.cos, big.sin)), (public, (d_small,))):
        jax.block_until_ready(f(*a))
    inf = float("inf")
    t_tj_small = t_tj_big = t_tj_grad = t_public = t_tj_eager = inf
    t_peer = {s["steps"]: inf for s in settings}
    t_jac = dict(t_peer)
    for r in range(max(rep, 2)):
        t_tj_small = min(t_tj_small, mean_call_time(tj_fwd, small, min_time=0.2))
        t_tj_big = min(t_tj_big, mean_call_time(tj_fwd, big, min_time=0.2))
        t_tj_eager = min(t_tj_eager, mean_call_time(tj_eager, big, min_time=0.2))
        t_tj_grad = min(t_tj_grad, mean_call_time(tj_grad_big, big.cos, big.sin, min_time=0.2))
        t_public = min(t_public, mean_call_time(public, d_small))
        for s in settings:
            n = s["steps"]
            t_peer[n] = min(t_peer[n], mean_call_time(fwd, d_small, n))
            if r < max(1, rep - 1):
                t_jac[n] = min(t_jac[n], mean_call_time(jac, coeffs, g_small.mean, n))
    tj_rate = THROUGHPUT_BATCH / t_tj_big
    tj_eager_rate = THROUGHPUT_BATCH / t_tj_eager
    tj_grad_rate = THROUGHPUT_BATCH / t_tj_grad
    print(f"\ntrijax: error {tj_err:.1e} (default nodes); {args.batch / t_tj_small:.3g} gait-periods/s at batch "
          f"{args.batch}, {tj_rate:.3g}/s at {THROUGHPUT_BATCH} (jitted), {tj_eager_rate:.3g}/s eagerly (validated, "
          f"as the jitted map to {eager_diff:.0e}); gradients {tj_grad_rate:.3g}/s at {THROUGHPUT_BATCH}")
    print(f"peer compile: forward {peer_compile:.0f} s, public rollout {pub_compile:.0f} s, "
          f"forward-mode gradient {peer_grad_compile:.0f} s")
    print(f"\n{'setting':>8s} {'steps':>6s} {'peer err':>9s} {'peer /s':>9s} {'trijax/peer':>12s} "
          f"{'peer grad /s':>13s} {'grad diff':>10s} {'trijax/peer grad':>17s}")
    rows = []
    for s in settings:
        n = s["steps"]
        pg = np.asarray(jac(coeffs, g_small.mean, n))
        gdiff = float((np.linalg.norm(pg - tj_g, axis=1) / np.linalg.norm(tj_g, axis=1)).max())
        row = dict(s, peer_rate=args.batch / t_peer[n], peer_grad_rate=args.grad_batch / t_jac[n],
                   grad_rel_diff=gdiff, trijax_rate=tj_rate, trijax_grad_rate=tj_grad_rate)
        row["ratio"] = tj_rate / row["peer_rate"]
        row["eager_ratio"] = tj_eager_rate / row["peer_rate"]
        row["grad_ratio"] = tj_grad_rate / row["peer_grad_rate"]
        rows.append(row)
        print(f"{s['target']:8.0e} {n:6d} {s['max_rel_err']:9.1e} {row['peer_rate']:9.3g} {row['ratio']:11.3g}x "
              f"{row['peer_grad_rate']:13.3g} {gdiff:10.1e} {row['grad_ratio']:16.3g}x", flush=True)
    public_rate = args.batch / t_public
    print(f"public rollout at {n6} steps: {public_rate:.3g} gait-periods/s ({tj_rate / public_rate:.3g}x)")
    reverse = None
    if args.reverse_timeout > 0:
        reverse = reverse_compile(n6, args.reverse_timeout)
        print("peer reverse mode (jax.grad through rollout): "
              + (f"compiled in {reverse:.0f} s" if reverse is not None
                 else f"did not finish compiling in {args.reverse_timeout:.0f} s"))
    load1 = os.getloadavg()
    print(f"load average: {load0[0]:.2f} at start, {load1[0]:.2f} at end")
    payload = dict(
        skipped=False, peer=f"softmobility {sm.__version__}", harmonics=HARMONICS, radius=RADIUS,
        batch=args.batch, grad_batch=args.grad_batch, reference_nodes=REFERENCE_NODES,
        scipy_gaits=args.scipy_gaits, scipy_rel_diff=scipy_diff, trijax_max_rel_err=tj_err,
        trijax_rate_small_batch=args.batch / t_tj_small, trijax_rate=tj_rate, trijax_grad_rate=tj_grad_rate,
        trijax_eager_rate=tj_eager_rate, trijax_eager_vs_jitted=eager_diff,
        throughput_batch=THROUGHPUT_BATCH, peer_scan=scan, rows=rows,
        public_rollout=dict(steps=n6, rate=public_rate, max_diff=pub_diff, compile_s=pub_compile),
        peer_compile_s=dict(forward=peer_compile, forward_mode_gradient=peer_grad_compile),
        peer_gradient_mode="forward (jax.jacfwd per gait, vmapped)",
        peer_reverse_compile_s=reverse, reverse_timeout_s=args.reverse_timeout or None,
        load_average_start=load0, load_average_end=load1)
    write_json(args.out, "peer.json", payload)
    return payload


if __name__ == "__main__":
    main()
