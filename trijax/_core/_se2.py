"""Rigid motions of the plane, `g = (x, y, theta)`, and the mean motion of a gait.

The per-period map of a gait is an element `G` of SE(2): if `g(tau)` is the pose and the
shape is `2 pi`-periodic, `g(tau + 2 pi) = G g(tau)` exactly (the body twist is periodic
and left-invariant). So `n` periods are `G^n`, and `G = exp(2 pi xi_bar)` defines the exact
mean body twist `xi_bar = (V_bar, Omega_bar)`: the constant twist that reproduces the
per-period map. Its flow is a circle of radius `|V_bar|/|Omega_bar|` about the fixed point
of `G`; the centroid visits that circle once per period (the seed's eqs. circle,
eqn-X-final: its Ptolemaic orbit).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp

from .. import _checks as checks
from .._precision import as_float64
from ._trig import sinc
from .._typing import Array, Float, Motion

PERIOD = 2.0 * jnp.pi

# The functions are jitted: called eagerly (a chain of periods composed on the host, a
# summary), each is one program, not one per operation; inside other programs they are inlined.


def _motions(**named):
    """Each argument a rigid motion (or twist) `(..., 3)`: a `ValueError` otherwise. Shapes
    are static, so under `jit` this costs nothing at run time (JAX would otherwise clamp
    the index 2 of a shape `(..., 2)` and return numbers)."""
    for name, x in named.items():
        if jnp.ndim(x) < 1 or jnp.shape(x)[-1] != 3:
            raise ValueError(f"{name} must have shape (..., 3) (x, y, theta), got {jnp.shape(x)}")


@jax.jit
def wrap_angle(a):
    """The angle `a` brought into `(-pi, pi]`."""
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))


@jax.jit
def compose(g1: Motion, g2: Motion) -> Motion:
    """`g1 g2`: first `g1`, then `g2` expressed in the frame reached by `g1`."""
    _motions(g1=g1, g2=g2)
    c, s = jnp.cos(g1[..., 2]), jnp.sin(g1[..., 2])
    return jnp.stack(
        [
            g1[..., 0] + c * g2[..., 0] - s * g2[..., 1],
            g1[..., 1] + s * g2[..., 0] + c * g2[..., 1],
            g1[..., 2] + g2[..., 2],
        ],
        axis=-1,
    )


@jax.jit
def inverse(g: Motion) -> Motion:
    """`g^-1`: `compose(g, inverse(g))` is the identity."""
    _motions(g=g)
    c, s = jnp.cos(g[..., 2]), jnp.sin(g[..., 2])
    return jnp.stack(
        [-(c * g[..., 0] + s * g[..., 1]), s * g[..., 0] - c * g[..., 1], -g[..., 2]], axis=-1
    )


def _v_factor(angle):
    """`(sin a + i (1 - cos a)) / a = exp(i a/2) sinc(a / 2 pi)`, smooth at `a = 0`."""
    return jnp.exp(0.5j * angle) * sinc(angle / (2.0 * jnp.pi))


@jax.jit
def exp(xi: Float[Array, "... 3"]) -> Motion:
    """The rigid motion after unit time at constant body twist `xi = (v_x, v_y, omega)`."""
    _motions(xi=xi)
    p = _v_factor(xi[..., 2]) * (xi[..., 0] + 1j * xi[..., 1])
    return jnp.stack([p.real, p.imag, xi[..., 2]], axis=-1)


@jax.jit
def log(g: Motion) -> Float[Array, "... 3"]:
    """The body twist whose unit-time flow is `g` (principal branch, `|theta| < 2 pi`)."""
    _motions(g=g)
    v = (g[..., 0] + 1j * g[..., 1]) / _v_factor(g[..., 2])
    return jnp.stack([v.real, v.imag, g[..., 2]], axis=-1)


@jax.jit
def power(g: Motion, n) -> Motion:
    """`g^n` for (arrays of) integers `n`, exactly: `exp(n log g)`."""
    n = jnp.asarray(n, jnp.float64)
    return exp(n[..., None] * log(g))


class MeanMotion(eqx.Module):
    """The exact mean motion of a gait, from its per-period map (not asymptotic).

    Body-frame components refer to the body axes at `tau = 0`, positions to the starting
    frame (centroid at the origin, sphere 1 on the x-axis at `tau = 0`).
    """

    net: Motion  # (dX, dY, dtheta) over one period
    omega: Float[Array, "..."]  # Omega_bar = dtheta / 2 pi
    velocity: Float[Array, "... 2"]  # V_bar, body frame at tau = 0
    speed: Float[Array, "..."]  # |V_bar|
    curvature: Float[Array, "..."]  # Omega_bar / |V_bar| (signed; 0 for a straight swimmer and at rest)
    centre: Float[Array, "... 2"]  # fixed point of the per-period map (inf if no rotation)
    radius: Float[Array, "..."]  # |V_bar| / |Omega_bar| (inf if |dtheta| < 64 eps: straight)


@jax.jit
def mean_motion_from_net(net: Motion) -> MeanMotion:
    """Mean twist, circle centre and radius from a per-period map `net` (`(..., 3)`)."""
    _motions(net=net)
    xi = log(net) / PERIOD
    v = xi[..., 0] + 1j * xi[..., 1]
    omega = xi[..., 2]
    speed = jnp.abs(v)
    # A rotation per period at rounding level (|dtheta| < 64 eps) is a straight swimmer.
    with_rotation = jnp.abs(net[..., 2]) > 64 * jnp.finfo(jnp.float64).eps
    safe = jnp.where(with_rotation, omega, 1.0)
    centre = jnp.where(with_rotation, 1j * v / safe, jnp.inf)
    # A robot at rest (a rigid gait) turns on no circle: curvature 0 as for a straight
    # swimmer (0/0 was NaN); one that rotates in place has infinite curvature.
    rest = (speed == 0) & ~with_rotation
    return MeanMotion(
        net=net,
        omega=omega,
        velocity=xi[..., :2],
        speed=speed,
        curvature=jnp.where(rest, 0.0, omega / jnp.where(rest, 1.0, speed)),
        centre=jnp.stack([centre.real, centre.imag], axis=-1),
        radius=jnp.where(with_rotation, speed / jnp.abs(safe), jnp.inf),
    )


# ----------------------------------------------------------------------------------------
# The public entry points (`trijax.compose_motions`, ...): the functions above, with their
# arguments read as arrays (a list or a tuple of numbers too) and, called eagerly, refused
# when not finite. The library calls the jitted functions themselves.
# ----------------------------------------------------------------------------------------


def _public(fn, name: str, params: tuple[str, ...]):
    from ._shapes import broadcast_batches  # local: the shapes module imports the models

    @functools.wraps(fn)
    def call(*args):
        if len(args) != len(params):
            raise ValueError(f"{name} takes {len(params)} argument(s) ({', '.join(params)}), got {len(args)}")
        arrays = [as_float64(a, f"{name}: {p}") for a, p in zip(args, params)]
        _motions(**{p: a for a, p in zip(arrays, params) if p != "n"})
        broadcast_batches(name, **{p: (a, 0 if p == "n" else 1) for a, p in zip(arrays, params)})
        checks.values(name, None, **dict(zip(params, arrays)))  # when concrete
        return fn(*arrays)

    call.__name__ = call.__qualname__ = name
    return call


compose_motions = _public(compose, "compose_motions", ("g1", "g2"))
inverse_motion = _public(inverse, "inverse_motion", ("g",))
power_motion = _public(power, "power_motion", ("g", "n"))
mean_motion_from_net_checked = _public(mean_motion_from_net, "mean_motion_from_net", ("net",))
