"""Hydrodynamic models: limits, symmetry, definiteness, frame covariance, first order in delta."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._core._models import interaction_matrix

from helpers import MODELS


def triangle(sides):
    return tj.body_positions(jnp.asarray(sides, dtype=float))


@pytest.mark.parametrize("model", MODELS)
def test_isolated_sphere_feels_drag_minus_v(model):
    # Spheres 1e6 L apart: couplings are O(R/r) = 1e-7, their effect on the self term
    # O((R/r)^2) = 1e-14, so each sphere feels its own Stokes drag -v.
    far = triangle([1e6, 1e6, 1e6])
    res = np.asarray(tj.resistance_matrix(far, tj.Robot(0.1, model)))
    v = np.array([0.3, -0.2, 0, 0, 0, 0])
    np.testing.assert_allclose((-res @ v)[:2], -v[:2], atol=1e-13)
    np.testing.assert_allclose(res, np.eye(6), atol=2 * 0.75 * 0.1 / 1e6)


def test_stokes_has_no_interaction():
    rho = triangle([1.0, 0.8, 1.1])
    np.testing.assert_array_equal(np.asarray(tj.mobility_matrix(rho, tj.Robot(0.2, "stokes"))), np.eye(6))


@pytest.mark.parametrize("model", MODELS)
def test_matrices_symmetric_positive_definite(model, rng):
    count = 0
    while count < 100:
        s = rng.uniform(0.5, 1.5, 3)
        if 2 * s.max() >= s.sum() - 0.05:
            continue
        radius = rng.uniform(0.01, 0.5 * s.min()) if model == "rpy" else rng.uniform(0.01, 0.1)
        mob = np.asarray(tj.mobility_matrix(triangle(s), tj.Robot(radius, model)))
        res = np.asarray(tj.resistance_matrix(triangle(s), tj.Robot(radius, model)))
        np.testing.assert_allclose(mob, mob.T, atol=1e-15)
        assert np.linalg.eigvalsh(mob).min() > 0
        np.testing.assert_allclose(mob @ res, np.eye(6), atol=1e-12)
        count += 1


def test_definiteness_at_contact():
    # Touching spheres (r = 2R) in an equilateral triangle: the RPY and Oseen mobilities stay
    # positive definite, the seed's first-order resistance I - delta S does not (so
    # validation refuses such gaits for "oseen-linear"). The positions come from the sides
    # with a few ulp of rounding, so their spheres touch to rounding: R = 0.5 (1 - 1e-12).
    rho, touching = triangle([1.0, 1.0, 1.0]), 0.5 * (1.0 - 1e-12)
    assert np.linalg.eigvalsh(np.asarray(tj.mobility_matrix(rho, tj.Robot(touching, "rpy")))).min() > 0
    assert np.linalg.eigvalsh(np.asarray(tj.mobility_matrix(rho, tj.Robot(touching, "oseen")))).min() > 0
    assert np.linalg.eigvalsh(np.asarray(interaction_matrix(rho, touching, "oseen-linear"))).min() < 0
    g = tj.Gait(np.ones(3), np.zeros((3, 1)), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="not positive definite"):
        tj.validate(g, tj.Robot(0.5, "oseen-linear"))
    tj.validate(g, tj.Robot(0.5, "rpy"))


@pytest.mark.parametrize("model", MODELS)
def test_frame_covariance(model):
    # M(Q x + b) = Q M(x) Q^T for a rotation Q and translation b.
    rho = np.asarray(triangle([1.0, 0.8, 1.1]))
    a = 0.9
    q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = rho @ q.T + np.array([3.0, -2.0])
    big_q = np.kron(np.eye(3), q)
    m0 = np.asarray(interaction_matrix(jnp.asarray(rho), 0.1, model))
    m1 = np.asarray(interaction_matrix(jnp.asarray(moved), 0.1, model))
    np.testing.assert_allclose(m1, big_q @ m0 @ big_q.T, atol=1e-14)


def test_oseen_linear_is_the_seeds_printed_force_law():
    # F_nu = -v_nu + delta * sum_mu S^(nu mu) v_mu, l^3 S^(12) = l^2 I + l l^T, delta = 3R/4
    # for L = 1; check sphere 1 of an arbitrary triangle against the formula written out.
    rho = np.asarray(triangle([1.2, 0.9, 1.0]))
    radius = 0.07
    v = np.random.default_rng(0).normal(size=(3, 2))
    force = -(np.asarray(tj.resistance_matrix(jnp.asarray(rho), tj.Robot(radius, "oseen-linear"))) @ v.ravel()).reshape(3, 2)
    delta = 0.75 * radius
    pi1 = np.zeros(2)
    for mu in (1, 2):
        r = rho[mu] - rho[0]
        d = np.linalg.norm(r)
        pi1 += ((d**2 * np.eye(2) + np.outer(r, r)) / d**3) @ v[mu]
    np.testing.assert_allclose(force[0], -v[0] + delta * pi1, atol=1e-15)


@pytest.mark.parametrize("model", ["oseen", "rpy"])
def test_agree_with_oseen_linear_to_first_order_in_delta(model):
    # Resistances and the resulting twists differ from "oseen-linear" only at O(delta^2).
    s = jnp.array([1.1, 0.9, 1.0])
    q = jnp.array([0.3, -0.5, 0.2])
    rho = triangle(s)
    radii = np.array([0.02, 0.01, 0.005, 0.0025])
    dr, dt = [], []
    for radius in radii:
        r_lin = np.asarray(tj.resistance_matrix(rho, tj.Robot(radius, "oseen-linear")))
        r_mod = np.asarray(tj.resistance_matrix(rho, tj.Robot(radius, model)))
        dr.append(np.abs(r_mod - r_lin).max())
        t_lin = np.asarray(tj.solve_shape(s, q, tj.Robot(radius, "oseen-linear")).twist)
        t_mod = np.asarray(tj.solve_shape(s, q, tj.Robot(radius, model)).twist)
        dt.append(np.abs(t_mod - t_lin).max())
    for diffs in (dr, dt):
        slope = np.polyfit(np.log(radii), np.log(diffs), 1)[0]
        assert 1.9 < slope < 2.1, slope
    # ... while the first-order term itself is O(delta): the models do interact.
    t_stokes = np.asarray(tj.solve_shape(s, q, tj.Robot(0.0025, "stokes")).twist)
    t_lin = np.asarray(tj.solve_shape(s, q, tj.Robot(0.0025, "oseen-linear")).twist)
    assert np.abs(t_lin - t_stokes).max() > 50 * dt[-1]
