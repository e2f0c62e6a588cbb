import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj


def random_sides(rng, n):
    out = []
    while len(out) < n:
        s = rng.uniform(0.4, 1.6, size=3)
        if 2 * s.max() < s.sum() - 0.05:
            out.append(s)
    return np.array(out)


def test_positions_reproduce_sides_and_frame(rng):
    sides = random_sides(rng, 200)
    rho = np.asarray(tj.body_positions(jnp.asarray(sides)))
    k = np.linalg.norm(rho[:, 0] - rho[:, 2], axis=-1)
    l = np.linalg.norm(rho[:, 1] - rho[:, 0], axis=-1)
    m = np.linalg.norm(rho[:, 2] - rho[:, 1], axis=-1)
    np.testing.assert_allclose(np.stack([k, l, m], -1), sides, rtol=1e-13)
    # Centroid at the origin; sphere 1 on the positive x-axis.
    np.testing.assert_allclose(rho.sum(axis=1), 0.0, atol=1e-14)
    np.testing.assert_allclose(rho[:, 0, 1], 0.0, atol=1e-15)
    assert (rho[:, 0, 0] > 0).all()
    # Counter-clockwise: 1 -> 2 -> 3 turns left.
    e1, e2 = rho[:, 1] - rho[:, 0], rho[:, 2] - rho[:, 1]
    assert (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0).all()
    # The seed's eq. (klmabc): k^2 = 2(a^2 + c^2) - b^2, etc., with a, b, c the medians' 2/3.
    a, b, c = (np.linalg.norm(rho[:, i], axis=-1) for i in range(3))
    np.testing.assert_allclose(k**2, 2 * (a**2 + c**2) - b**2, rtol=1e-12)
    np.testing.assert_allclose(l**2, 2 * (a**2 + b**2) - c**2, rtol=1e-12)
    np.testing.assert_allclose(m**2, 2 * (b**2 + c**2) - a**2, rtol=1e-12)


def test_velocities_match_finite_differences(rng):
    from trijax._core._geometry import body_positions_and_velocities

    s = jnp.asarray(random_sides(rng, 1)[0])
    q = jnp.asarray(rng.normal(size=3))
    _, v = body_positions_and_velocities(s, q)
    h = 1e-6
    fd = (tj.body_positions(s + h * q) - tj.body_positions(s - h * q)) / (2 * h)
    np.testing.assert_allclose(v, fd, atol=1e-9)


def test_equilateral_is_the_seeds_triangle():
    rho = np.asarray(tj.body_positions(jnp.ones(3)))
    np.testing.assert_allclose(np.linalg.norm(rho, axis=-1), 1 / np.sqrt(3), rtol=1e-14)
    ang = np.degrees(np.arctan2(rho[:, 1], rho[:, 0]))
    np.testing.assert_allclose(ang, [0.0, 120.0, -120.0], atol=1e-12)


def test_lab_positions_rigid_transform(rng):
    s = jnp.asarray(random_sides(rng, 1)[0])
    pose = jnp.array([0.3, -0.7, 1.1])
    x = np.asarray(tj.lab_positions(s, pose))
    rho = np.asarray(tj.body_positions(s))
    c, sn = np.cos(1.1), np.sin(1.1)
    np.testing.assert_allclose(x, rho @ np.array([[c, sn], [-sn, c]]) + [0.3, -0.7], atol=1e-15)


def test_shapes_that_are_not_triangles_are_refused():
    # A short last axis raises, also under jit (JAX would clamp the index of the missing side).
    for f in (tj.body_positions, jax.jit(tj.body_positions)):
        with pytest.raises(ValueError, match=r"^body_positions: sides must have shape \(\.\.\., 3\)"):
            f(jnp.array([1.0, 1.0]))
    with pytest.raises(ValueError, match=r"^lab_positions: pose must have shape \(\.\.\., 3\)"):
        tj.lab_positions(jnp.ones(3), jnp.zeros(2))
    # Eagerly, a broken triangle is named by row (it gave three spheres on a line whose
    # distances are not the sides); a flat one is the collinear limit and computes.
    with pytest.raises(ValueError, match=r"^body_positions: sides\[1\]: not a triangle: k \+ m - l is -1 < 0$"):
        tj.body_positions(jnp.array([[1.0, 1.0, 1.0], [1.0, 3.0, 1.0]]))
    with pytest.raises(ValueError, match=r"^lab_positions: sides: side lengths must be finite and positive"):
        tj.lab_positions(jnp.array([1.0, np.nan, 1.0]), jnp.zeros(3))
    flat = np.asarray(tj.body_positions(jnp.array([2.0, 1.0, 1.0])))
    np.testing.assert_allclose(np.linalg.norm(flat[0] - flat[2]), 2.0, rtol=1e-14)
    np.testing.assert_allclose(flat[:, 1], 0.0, atol=1e-15)
    # The collinear robot's k is not read.
    np.testing.assert_allclose(np.asarray(tj.body_positions(jnp.array([0.0, 1.0, 1.0]), collinear=True)), flat,
                               atol=1e-15)
