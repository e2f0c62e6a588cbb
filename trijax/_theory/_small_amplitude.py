"""The generalised small-amplitude theory: connection, curvature, `small_amplitude`.

**The generalisation** (`small_amplitude`), for any mean triangle and any model, exact in
`delta`: the twist is linear in the shape rate, `xi = A(q) q_dot`, with `A` the local
connection. To second order in the amplitude the per-period map is `exp(2 pi xi_bar)` with

    xi_bar = (1/2) sum_ij F_ji <q~_j q~_i,tau>,
    F_ji = d_j A_i - d_i A_j + [A_j, A_i],   [x, y] = (w_x J v_y - w_y J v_x, 0),

the curvature of the connection (`A_i` the i-th column, a body twist; the bracket is the
se(2) bracket, with this sign because body velocities compose on the right). With the
dissipation metric `G(q_bar)`, `<P> = sum_n n^2 (c_n^T G c_n + s_n^T G s_n) / 2`.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp

from .. import _checks as checks
from .._core import _fourier
from .._core._gait import Gait, check_finite
from .._core._robot import Robot
from .._core._shapes import check_sides
from .._core._se2 import exp as se2_exp
from .._core._solve import dissipation_metric, local_connection
from .._core._guard import guard_at_nodes, guarded
from .._core._validate import is_traced, validate as validate_gait
from .._precision import require_float64
from .._compile import CLASSIC_CPU_EMITTERS, stored_jit
from .._typing import Array, Float


def averages(gait: Gait) -> Float[Array, "... 3 3"]:
    """`W[j, i] = <q~_j q~_i,tau>` from the Fourier coefficients (no quadrature), see
    `_fourier.rate_averages`; antisymmetric."""
    if not isinstance(gait, Gait):
        raise ValueError(f"averages needs a trijax.Gait, got {type(gait).__name__}")
    check_finite(gait, "averages: gait")
    return _fourier.rate_averages(gait.cos, gait.sin)


def se2_bracket(x, y):
    """Lie bracket of body twists `(v, w)`: `(w_x J v_y - w_y J v_x, 0)`."""
    jvx = jnp.stack([-x[..., 1], x[..., 0]], -1)
    jvy = jnp.stack([-y[..., 1], y[..., 0]], -1)
    v = x[..., 2:3] * jvy - y[..., 2:3] * jvx
    return jnp.concatenate([v, jnp.zeros_like(v[..., :1])], -1)


class Connection(eqx.Module):
    """Local geometry of shape space at a mean shape: connection `A` (`[twist, side]`), its
    curvature `F` (`[twist, j, i]`, antisymmetric in `j, i`) and the dissipation metric `G`."""

    A: Float[Array, "... 3 3"]
    F: Float[Array, "... 3 3 3"]
    G: Float[Array, "... 3 3"]


# Large forward-mode programs: the classic emitters (trijax/_compile.py).
def connection(mean, robot: Robot) -> Connection:
    """Connection, curvature and metric at mean sides `mean` (`(..., 3)`), by autodiff.
    Called eagerly, `mean` must be a shape of `robot` (`_core/_shapes.check_sides`: finite,
    the spheres apart, a triangle); its shape is checked always, and `robot` is a `Robot`."""
    mean = check_sides(mean, robot, "connection", name="mean")
    return _connection(mean, robot)


@stored_jit(cpu_options=CLASSIC_CPU_EMITTERS)
def _connection(mean, robot: Robot) -> Connection:

    def one(q):
        conn = lambda x: local_connection(x, robot)  # noqa: E731
        a = conn(q)
        da = jax.jacfwd(conn)(q)  # [twist, i, j] = d A_i / d q_j
        curl = jnp.swapaxes(da, -1, -2) - da  # [twist, j, i] = d_j A_i - d_i A_j
        br = se2_bracket(a.T[:, None, :], a.T[None, :, :])  # [j, i, twist] = [A_j, A_i]
        f = curl + jnp.moveaxis(br, -1, 0)
        return Connection(A=a, F=f, G=dissipation_metric(q, robot))

    mean = jnp.asarray(mean, jnp.float64)
    fn = one
    for _ in mean.shape[:-1]:
        fn = jax.vmap(fn)
    return fn(mean)


class SmallAmplitude(eqx.Module):
    """Second-order (in amplitude) prediction, exact in `delta`, any mean triangle/model.
    Body-frame components at `tau = 0`, as `trijax.mean_motion`."""

    twist: Float[Array, "... 3"]  # xi_bar = (V_x, V_y, Omega)
    velocity: Float[Array, "... 2"]
    omega: Float[Array, "..."]
    speed: Float[Array, "..."]
    radius: Float[Array, "..."]
    mean_power: Float[Array, "..."]
    net: Float[Array, "... 3"]  # exp(2 pi xi_bar): the predicted per-period map


def small_amplitude(gait: Gait, robot: Robot, conn: Connection | None = None, *,
                    validate: bool = True, check: bool = True) -> SmallAmplitude:
    """The generalised small-amplitude theory for `gait` (module docstring). `conn` may be
    passed to reuse a precomputed `connection(gait.mean, robot)` across many gaits.
    `validate`: called eagerly, the gait is certified over its period first, as for
    `trijax.net_motion`. `check`: the sides at the per-period map's nodes (and a finite
    result) are checked at run time, as for `trijax.net_motion` (an invalid gait raises,
    also under `jit`/`vmap`/`grad`; `check=False`: NaN in every field of its row)."""
    if not isinstance(gait, Gait) or not isinstance(robot, Robot):
        raise ValueError("small_amplitude(gait, robot) needs a trijax.Gait and a trijax.Robot")
    if conn is not None and not isinstance(conn, Connection):
        raise ValueError(f"conn must be a trijax.Connection (from trijax.connection), got {type(conn).__name__}")
    require_float64()
    if checks.flag("validate", validate) and not is_traced(gait, robot):
        validate_gait(gait, robot)
    return guarded(_small_amplitude, gait, robot, check, conn=_connection(gait.mean, robot) if conn is None else conn)


def prediction(gait: Gait, conn: Connection) -> SmallAmplitude:
    """The theory's formulas (module docstring) for `gait` with the connection `conn` at its
    mean, unguarded: for callers that certify the gait themselves (`optimal_stroke`)."""
    w = averages(gait)
    twist = 0.5 * jnp.einsum("...xji,...ji->...x", conn.F, w)
    n2 = jnp.arange(1, gait.harmonics + 1, dtype=jnp.float64) ** 2
    power = 0.5 * (
        jnp.einsum("n,...in,...ij,...jn->...", n2, gait.cos, conn.G, gait.cos)
        + jnp.einsum("n,...in,...ij,...jn->...", n2, gait.sin, conn.G, gait.sin)
    )
    speed = jnp.hypot(twist[..., 0], twist[..., 1])
    return SmallAmplitude(
        twist=twist,
        velocity=twist[..., :2],
        omega=twist[..., 2],
        speed=speed,
        radius=speed / jnp.abs(twist[..., 2]),
        mean_power=power,
        net=se2_exp(2.0 * jnp.pi * twist),
    )


@functools.partial(jax.jit, static_argnames=("mode",))
def _small_amplitude(gait: Gait, robot: Robot, mode: str, conn: Connection) -> SmallAmplitude:
    out = prediction(gait, conn)
    return guard_at_nodes(out, gait, robot, mode, "small_amplitude", result=(out.twist, out.mean_power))
