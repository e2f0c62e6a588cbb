"""The twist solve's primitive (`_core/_adjoint.py`): its hand-derived reverse mode against
finite differences of an independent dense solve and against JAX's autodiff of `_solve`;
forward mode, batching and second derivatives through it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._core._adjoint import twist_and_power, uses_adjoint
from trijax._core._solve import solve_components

from helpers import dense_reference, random_shapes

MOBILITY = ("rpy", "oseen", "stokes")


class _MyRPY(tj.HydroModel):
    """RPY written again as a user would: the primitive must differentiate its `pair`."""

    name = "test-adjoint-rpy"

    def pair(self, r, radius):
        g = 0.75 * radius / r
        q = (radius / r) ** 2
        return g * (1.0 + 2.0 * q / 3.0), g * (1.0 - 2.0 * q)


def _weighted(out, w):
    return sum(wi * oi for wi, oi in zip(w, out))


def _autodiff(model):
    """The same scalar through `_solve` under JAX's own reverse mode (no primitive)."""
    def f(sides, rates, radius, w):
        out = solve_components(tuple(sides), tuple(rates), tj.Robot(radius, model))
        return jnp.sum(_weighted((*out[0], out[2]), w))
    return f


def _primitive(model):
    def f(sides, rates, radius, w):
        return jnp.sum(_weighted(twist_and_power(tuple(sides), tuple(rates), tj.Robot(radius, model)), w))
    return f


def test_which_robots_take_the_primitive():
    assert uses_adjoint(tj.Robot(0.1, "rpy")) and uses_adjoint(tj.Robot(0.1, _MyRPY()))
    assert not uses_adjoint(tj.Robot(0.1, "oseen-linear"))  # resistance law
    assert not uses_adjoint(tj.Robot(0.1, "rpy", spin="body"))
    assert not uses_adjoint(tj.Robot(0.1, "rpy", collinear=True))


@pytest.mark.parametrize("model", MOBILITY)
def test_gradient_against_finite_differences_of_a_dense_solve(model, rng):
    """Reverse mode through the adjoint against Richardson-extrapolated central differences
    of the textbook 6x6 resistance solve (numpy, `helpers.dense_reference`), to 1e-9:
    sides, rates and the radius."""
    radius = 0.08
    sides = np.asarray(random_shapes(rng, 4, radius))
    rates = rng.normal(size=sides.shape)
    weights = rng.normal(size=4)

    def dense(s, q, r):  # the weighted scalar of a batch of shapes, one call
        xi, force, u = dense_reference(jnp.asarray(s), jnp.asarray(q), r, model)
        return xi @ weights[:3] - weights[3] * (force * u).sum(axis=(-1, -2))

    h = 1e-3
    steps = np.array([h, -h, h / 2, -h / 2])

    def richardson(v):  # values at x + steps: (4 d(h/2) - d(h)) / 3 of central differences
        return (4 * (v[2] - v[3]) / h - (v[0] - v[1]) / (2 * h)) / 3

    # the radius for every shape at once, each offset a robot of its own
    r_fd = richardson(np.stack([dense(sides, rates, radius + dh) for dh in steps]))
    grad = jax.jit(jax.grad(_primitive(model), argnums=(0, 1, 2)))
    for s, q, gr_fd in zip(sides, rates, r_fd):
        gs, gq, gr = grad(s, q, jnp.asarray(radius), weights)
        scale = max(np.abs(gs).max(), np.abs(gq).max())
        moved = steps[:, None, None] * np.eye(3)  # (offset, component, side)
        gs_fd = richardson(dense(s + moved, np.broadcast_to(q, moved.shape), radius))
        gq_fd = richardson(dense(np.broadcast_to(s, moved.shape), q + moved, radius))
        for i in range(3):
            assert abs(gs[i] - gs_fd[i]) < 1e-9 * scale
            assert abs(gq[i] - gq_fd[i]) < 1e-9 * scale
        assert abs(gr - gr_fd) < 1e-9 * max(abs(gr_fd), scale)


@pytest.mark.parametrize("model", ("oseen", _MyRPY()))
def test_reverse_and_forward_mode_equal_autodiff_of_the_solve(model, rng):
    """The primitive against JAX's own derivatives of `_solve` on 64 shapes at once (a
    built-in model and a user's; the finite-difference test covers the others):
    values bit for bit, reverse mode (sides, rates, radius), forward mode, a
    Hessian-vector product (forward over reverse), and `vmap` of the gradient."""
    radius = 0.08
    sides = tuple(jnp.asarray(c) for c in np.asarray(random_shapes(rng, 64, radius)).T)
    rates = tuple(jnp.asarray(rng.normal(size=64)) for _ in range(3))
    w = tuple(jnp.asarray(rng.normal(size=64)) for _ in range(4))
    r0 = jnp.asarray(radius)
    ref, ours = _autodiff(model), _primitive(model)
    assert float(ref(sides, rates, r0, w)) == float(ours(sides, rates, r0, w))

    def close(a, b, rtol):
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
            np.testing.assert_allclose(np.asarray(y), np.asarray(x), rtol=rtol, atol=rtol * np.abs(x).max())

    close(jax.grad(ref, (0, 1, 2))(sides, rates, r0, w), jax.jit(jax.grad(ours, (0, 1, 2)))(sides, rates, r0, w), 1e-12)
    tangent = (tuple(jnp.asarray(rng.normal(size=64)) for _ in range(3)),
               tuple(jnp.asarray(rng.normal(size=64)) for _ in range(3)), jnp.asarray(0.01))
    close(jax.jvp(lambda *a: ref(*a, w), (sides, rates, r0), tangent)[1],
          jax.jvp(lambda *a: ours(*a, w), (sides, rates, r0), tangent)[1], 1e-12)
    hvp = lambda f: jax.jvp(lambda s: jax.grad(f)(s, rates, r0, w), (sides,), (tangent[0],))[1]  # noqa: E731
    close(hvp(ref), hvp(ours), 1e-10)
    # vmap of the gradient over a batch of 2 (the rows: a scaled copy and the original)
    stacked = tuple(jnp.stack([x, 1.01 * x]) for x in sides)
    per_row = jax.vmap(jax.grad(ours, (0, 1)), in_axes=(0, None, None, None))(stacked, rates, r0, w)
    close(jax.grad(ref, (0, 1))(tuple(x[1] for x in stacked), rates, r0, w),
          jax.tree_util.tree_map(lambda x: x[1], per_row), 1e-12)
