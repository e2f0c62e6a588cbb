"""The rigid-body mobility of the assembly: closed forms, an independent dense route, the
change of reference point, kT in the robot's units."""

import functools
import math

import jax

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._noise._mobility import rigid_mobility_dense, shift_mobility

SHAPES = jnp.array([[1.0, 1.0, 1.0], [1.0, 1.25, 0.85], [0.9, 1.3, 1.1]])
_MOBILITY = jax.jit(tj.rigid_mobility)  # one compiled program per model for the batch SHAPES


@functools.lru_cache(maxsize=None)
def mobility(model):
    return np.asarray(_MOBILITY(SHAPES, tj.Robot(0.1, model)))


def test_stokes_closed_form():
    # No interactions: every sphere has unit drag, so K^T K = diag(3, 3, sum |rho|^2) about
    # the centroid, whatever the shape.
    m = mobility("stokes")
    rho = np.asarray(tj.body_positions(SHAPES))
    inertia = np.sum(rho**2, axis=(-2, -1))
    for i in range(3):
        expect = np.diag([1 / 3, 1 / 3, 1 / inertia[i]])
        np.testing.assert_allclose(m[i], expect, atol=1e-15)


@pytest.mark.parametrize("model", ["rpy", "oseen-linear"])
def test_components_match_dense_route(model):
    # Tension route (mobility laws) or K^T R K (resistance laws) against the dense
    # 6x6 resistance of tj.resistance_matrix inverted and projected.
    robot = tj.Robot(0.1, model)
    a = mobility(model)
    b = np.asarray(rigid_mobility_dense(SHAPES, robot))
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    assert np.all(np.linalg.eigvalsh(a) > 0)
    # Hydrodynamic interactions make the assembly more mobile than three free spheres.
    assert np.all(a[:, 0, 0] > 1 / 3)


def test_reference_point_and_centre_of_mobility():
    robot = tj.Robot(0.1, "rpy")
    shape = SHAPES[1]
    p = jnp.array([0.3, -0.2])
    # Independent: K built about p (sphere offsets rho - p) in the dense route.
    rho = np.asarray(tj.body_positions(shape)) - np.asarray(p)
    k = np.zeros((6, 3))
    for nu in range(3):
        k[2 * nu, 0] = k[2 * nu + 1, 1] = 1.0
        k[2 * nu, 2], k[2 * nu + 1, 2] = -rho[nu, 1], rho[nu, 0]
    res = np.asarray(tj.resistance_matrix(tj.body_positions(shape), robot))
    direct = np.linalg.inv(k.T @ res @ k)
    m = jnp.asarray(mobility("rpy")[1])
    moved = np.asarray(shift_mobility(m, p))
    np.testing.assert_allclose(moved, direct, rtol=1e-12, atol=1e-14)
    star = tj.centre_of_mobility(m)
    assert float(jnp.linalg.norm(star)) > 1e-3  # off the centroid for this shape ...
    np.testing.assert_allclose(np.asarray(shift_mobility(m, star))[:2, 2], 0.0, atol=1e-15)
    # ... and on it for the equilateral triangle (three-fold symmetry).
    np.testing.assert_allclose(np.asarray(tj.centre_of_mobility(mobility("rpy")[0])), 0.0, atol=1e-14)
    # The rotational mobility does not depend on the point.
    assert moved[2, 2] == pytest.approx(float(m[2, 2]), rel=1e-14)


def test_thermal_energy_in_robot_units():
    robot = tj.Robot(0.1, "rpy")
    length, omega = 2e-6, 30.0
    radius = 0.1 * length
    expect = 1.380649e-23 * 293.15 / (6 * math.pi * 1.0016e-3 * radius * length**2 * omega)
    assert tj.thermal_energy(robot, length=length, omega=omega) == pytest.approx(expect, rel=1e-12)
