"""Constraint solve: force- and torque-free, power, against an independent dense solve."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from helpers import MODELS, dense_reference, random_shapes


@pytest.mark.parametrize("model", MODELS)
def test_force_and_torque_free(model, rng):
    radius = 0.08
    sides = random_shapes(rng, 500, radius)
    rates = jnp.asarray(rng.normal(size=sides.shape))
    sol = tj.solve_shape(sides, rates, tj.Robot(radius, model))
    rho = np.asarray(tj.body_positions(sides))
    f = np.asarray(sol.forces)
    total = f.sum(axis=1)
    torque = (rho[..., 0] * f[..., 1] - rho[..., 1] * f[..., 0]).sum(axis=1)
    assert np.abs(total).max() < 1e-12
    assert np.abs(torque).max() < 1e-12
    # Forces are non-trivial (the residuals are small relative to them).
    assert np.abs(f).max() > 0.1


@pytest.mark.parametrize("model", MODELS)
def test_against_dense_reference(model, rng):
    radius = 0.08
    for sides in random_shapes(rng, 20, radius):
        rates = jnp.asarray(rng.normal(size=3))
        sol = tj.solve_shape(sides, rates, tj.Robot(radius, model))
        xi, force, u = dense_reference(sides, rates, radius, model)
        np.testing.assert_allclose(sol.twist, xi, atol=1e-13)
        np.testing.assert_allclose(sol.forces, force, atol=1e-13)
        np.testing.assert_allclose(sol.velocities, u, atol=1e-13)
        np.testing.assert_allclose(sol.power, -(force * u).sum(), rtol=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_power_positive_and_metric(model, rng):
    radius = 0.08
    sides = random_shapes(rng, 50, radius)
    g = np.asarray(tj.dissipation_metric(sides, tj.Robot(radius, model)))
    np.testing.assert_allclose(g, np.swapaxes(g, -1, -2), atol=1e-13)
    assert np.linalg.eigvalsh(g).min() > 0
    rates = rng.normal(size=sides.shape)
    p = np.asarray(tj.solve_shape(sides, jnp.asarray(rates), tj.Robot(radius, model)).power)
    np.testing.assert_allclose(p, np.einsum("bi,bij,bj->b", rates, g, rates), rtol=1e-12)
    assert (p > 0).all()


@pytest.mark.parametrize("model", MODELS)
def test_twist_linear_in_rate_local_connection(model, rng):
    radius = 0.08
    sides = random_shapes(rng, 10, radius)
    rates = rng.normal(size=sides.shape)
    a = np.asarray(tj.local_connection(sides, tj.Robot(radius, model)))
    tw = np.asarray(tj.solve_shape(sides, jnp.asarray(rates), tj.Robot(radius, model)).twist)
    np.testing.assert_allclose(tw, np.einsum("bij,bj->bi", a, rates), atol=1e-14)


def test_stokes_translation_vanishes_identically(rng):
    # No interactions: the centroid velocity is the mean sphere velocity, which the zero
    # total drag forces to vanish (the seed's discussion (iii)); the rotation does not.
    sides = random_shapes(rng, 100, 0.05)
    rates = jnp.asarray(rng.normal(size=sides.shape))
    tw = np.asarray(tj.solve_shape(sides, rates, tj.Robot(0.05, "stokes")).twist)
    assert np.abs(tw[:, :2]).max() < 1e-14
    assert np.abs(tw[:, 2]).min() > 0


def test_solve_is_jittable_vmappable_differentiable(rng):
    sides = random_shapes(rng, 8, 0.05)
    rates = jnp.asarray(rng.normal(size=sides.shape))
    f = jax.jit(jax.vmap(lambda s, q: tj.solve_shape(s, q, tj.Robot(0.05, "rpy")).twist[2]))
    np.testing.assert_allclose(f(sides, rates), tj.solve_shape(sides, rates, tj.Robot(0.05, "rpy")).twist[:, 2], atol=1e-15)
    g = jax.grad(lambda s: tj.solve_shape(s, rates[0], tj.Robot(0.05, "rpy")).power)(sides[0])
    h = 1e-6
    e = jnp.eye(3)
    fd = [(tj.solve_shape(sides[0] + h * e[i], rates[0], tj.Robot(0.05, "rpy")).power
           - tj.solve_shape(sides[0] - h * e[i], rates[0], tj.Robot(0.05, "rpy")).power) / (2 * h) for i in range(3)]
    np.testing.assert_allclose(g, fd, rtol=1e-7)
