"""The shape-level functions check their shapes when called eagerly (`_core/_shapes.py`):
overlapping spheres, broken triangles, non-finite values and wrong shapes raise a
`ValueError` naming the function, the row and the side; at contact exactly they compute.
Wrong array shapes raise also unvalidated and under `jit`."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

ROBOT = tj.Robot(0.1)
GOOD = np.array([1.0, 1.1, 0.9])
RATES = np.array([0.1, -0.2, 0.05])


def batch(bad_row):
    return np.stack([GOOD, GOOD, bad_row])


SIDE_FUNCTIONS = {
    "solve_shape": lambda s, **kw: tj.solve_shape(
        s, np.broadcast_to(RATES, s.shape[:-1] + (3,)) if hasattr(s, "shape") else RATES, ROBOT, **kw).twist,
    "local_connection": lambda s, **kw: tj.local_connection(s, ROBOT, **kw),
    "dissipation_metric": lambda s, **kw: tj.dissipation_metric(s, ROBOT, **kw),
    "rigid_mobility": lambda s, **kw: tj.rigid_mobility(s, ROBOT, **kw),
    "towing_drag": lambda s, **kw: tj.towing_drag(s, ROBOT, np.array([1.0, 0.0]), **kw),
}
POSITION_FUNCTIONS = {
    "mobility_matrix": lambda p, **kw: tj.mobility_matrix(p, ROBOT, **kw),
    "resistance_matrix": lambda p, **kw: tj.resistance_matrix(p, ROBOT, **kw),
    "grand_mobility_matrix": lambda p, **kw: tj.grand_mobility_matrix(p, ROBOT, **kw),
}


@pytest.mark.parametrize("name", list(SIDE_FUNCTIONS))
def test_sides_are_checked(name):
    f = SIDE_FUNCTIONS[name]
    with pytest.raises(ValueError, match=rf"^{name}: sides\[2\]: spheres overlap: side m \(spheres 2-3\) is 0\.15 < 2R = 0\.2$"):
        f(batch([1.0, 1.0, 0.15]))
    with pytest.raises(ValueError, match=rf"^{name}: sides\[2\]: not a triangle: k \+ m - l is -0\.5 <= 0$"):
        f(batch([1.0, 2.5, 1.0]))
    with pytest.raises(ValueError, match=rf"^{name}: sides\[2\]: non-finite side length$"):
        f(batch([1.0, np.nan, 1.0]))
    # A wrong shape raises also unvalidated and traced: JAX would clamp the index of a
    # missing side and compute.
    for call in (f, lambda s: f(s, validate=False), jax.jit(f)):
        with pytest.raises(ValueError, match=rf"^{name}: sides must have shape \(\.\.\., 3\)"):
            call(np.ones((3, 2)))
    # At contact exactly (a side of 2R) it computes, finite; `validate=False` skips the check.
    assert np.isfinite(np.asarray(f(batch([1.0, 1.0, 0.2])))).all()
    f(batch([1.0, 1.0, 0.15]), validate=False)
    f(batch([1.0, 2.5, 1.0]), validate=False)  # nothing inside re-checks the values


@pytest.mark.parametrize("name", list(POSITION_FUNCTIONS))
def test_positions_are_checked(name):
    f = POSITION_FUNCTIONS[name]
    good = np.asarray(tj.body_positions(jnp.asarray(GOOD)))
    close = good.copy()
    close[2] = close[1] + np.array([0.0, 0.12])  # spheres 2 and 3 at 0.12 < 2R
    with pytest.raises(ValueError, match=rf"^{name}: positions\[1\]: spheres overlap: side m \(spheres 2-3\) is 0\.12 < 2R = 0\.2$"):
        f(np.stack([good, close]))
    nan = good.copy()
    nan[0, 1] = np.inf
    with pytest.raises(ValueError, match=rf"^{name}: positions\[1\]: non-finite position$"):
        f(np.stack([good, nan]))
    for call in (f, lambda x: f(x, validate=False), jax.jit(f)):
        with pytest.raises(ValueError, match=rf"^{name}: positions must have shape \(\.\.\., 3, 2\)"):
            call(good[:2])
    f(np.stack([good, close]), validate=False)


def test_rates_are_checked_and_traced_values_are_not():
    with pytest.raises(ValueError, match=r"^solve_shape: rates\[1\]: non-finite rate$"):
        tj.solve_shape(np.stack([GOOD, GOOD]), np.array([RATES, [0.0, np.nan, 0.0]]), ROBOT)
    for call in (tj.solve_shape, lambda s, q, r: tj.solve_shape(s, q, r, validate=False),
                 jax.jit(tj.solve_shape)):
        with pytest.raises(ValueError, match=r"^solve_shape: rates must have shape"):
            call(GOOD, RATES[:2], ROBOT)
    # Traced values cannot be checked on the host: the function computes (the gait-level
    # functions guard their shapes at run time instead).
    twist = jax.jit(lambda s: tj.solve_shape(s, RATES, ROBOT).twist)(jnp.asarray([1.0, 1.0, 0.15]))
    assert twist.shape == (3,)
    # Valid shapes: the checked call is the unchecked one.
    np.testing.assert_array_equal(np.asarray(tj.local_connection(GOOD, ROBOT)),
                                  np.asarray(tj.local_connection(GOOD, ROBOT, validate=False)))


def test_towing_velocity_is_checked():
    # Only the direction of `velocity` is used: a zero one gave NaN before 2026-12-24.
    for v, message in ((np.zeros(2), "velocity must be finite and non-zero"),
                       (np.array([np.nan, 1.0]), "velocity must be finite and non-zero"),
                       (np.ones(3), r"velocity must have shape \(\.\.\., 2\)")):
        with pytest.raises(ValueError, match="^towing_drag: " + message):
            tj.towing_drag(GOOD, ROBOT, v)
    np.testing.assert_allclose(float(tj.towing_drag(GOOD, ROBOT, np.array([2.0, 0.0]))),
                               float(tj.towing_drag(GOOD, ROBOT, np.array([0.5, 0.0]))), rtol=1e-15)


@pytest.mark.parametrize("name", list(SIDE_FUNCTIONS))
def test_sides_as_lists_are_arrays_and_other_objects_are_refused(name):
    # Before 2026-12-25 a list of sides was a TypeError ("list indices must be integers")
    # or an AttributeError from inside the function, and `robot=None` an AttributeError.
    f = SIDE_FUNCTIONS[name]
    np.testing.assert_array_equal(np.asarray(f(GOOD.tolist())), np.asarray(f(jnp.asarray(GOOD))))
    for bad, words in ((None, "a real array, got NoneType"), ("abc", "real, got dtype <U3"),
                       ([1.0, [1.0, 2.0], 1.0], "a real array, got list"), (GOOD + 0j, "real, got dtype complex128")):
        with pytest.raises(ValueError, match=rf"^{name}: sides must be {words}"):
            f(bad)
    calls = {"solve_shape": lambda r: tj.solve_shape(GOOD, RATES, r),
             "local_connection": lambda r: tj.local_connection(GOOD, r),
             "dissipation_metric": lambda r: tj.dissipation_metric(GOOD, r),
             "rigid_mobility": lambda r: tj.rigid_mobility(GOOD, r),
             "towing_drag": lambda r: tj.towing_drag(GOOD, r, np.array([1.0, 0.0]))}
    with pytest.raises(ValueError, match=rf"^{name}: expected a trijax.Robot, got NoneType"):
        calls[name](None)


def test_positions_as_lists_and_a_robot_that_is_not_one():
    good = np.asarray(tj.body_positions(GOOD.tolist()))
    np.testing.assert_array_equal(good, np.asarray(tj.body_positions(jnp.asarray(GOOD))))
    for name, f in POSITION_FUNCTIONS.items():
        np.testing.assert_array_equal(np.asarray(f(good.tolist())), np.asarray(f(good)))
    with pytest.raises(ValueError, match="^mobility_matrix: expected a trijax.Robot, got str"):
        tj.mobility_matrix(good, "rpy")
    with pytest.raises(ValueError, match="^body_positions: sides must be a real array, got NoneType"):
        tj.body_positions(None)


def test_batches_that_do_not_broadcast_are_named():
    # Before: JAX's TypeError "mul got incompatible shapes" from inside the program.
    with pytest.raises(ValueError, match=r"^solve_shape: batch shapes do not broadcast: sides \(2, 3\), "
                                         r"rates \(3, 3\)$"):
        tj.solve_shape(np.stack([GOOD, GOOD]), np.stack([RATES] * 3), ROBOT)
    with pytest.raises(ValueError, match=r"^lab_positions: batch shapes do not broadcast: sides \(2, 3\), "
                                         r"pose \(3, 3\)$"):
        tj.lab_positions(np.stack([GOOD, GOOD]), np.zeros((3, 3)))
    # Batches that broadcast keep working: one rate for two shapes.
    two = tj.solve_shape(np.stack([GOOD, GOOD]), RATES, ROBOT).twist
    np.testing.assert_allclose(np.asarray(two[1]), np.asarray(tj.solve_shape(GOOD, RATES, ROBOT).twist), rtol=1e-14)


def test_a_pose_and_a_mobility_point_must_be_finite_and_of_their_shapes():
    # Before: NaN positions and mobilities came back silently, and a point of shape (3,) was taken.
    with pytest.raises(ValueError, match=r"^lab_positions: pose must be finite, got \[nan, 0.0, 0.0\]"):
        tj.lab_positions(GOOD, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"^rigid_mobility: point must be finite, got \[nan, 0.0\]"):
        tj.rigid_mobility(GOOD, ROBOT, point=np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"^rigid_mobility: point must have shape \(\.\.\., 2\) "
                                         r"\(body x, y\), got \(3,\)"):
        tj.rigid_mobility(GOOD, ROBOT, point=np.zeros(3))
    np.testing.assert_array_equal(np.asarray(tj.lab_positions(GOOD, [0.1, 0.2, 0.3])),
                                  np.asarray(tj.lab_positions(GOOD, np.array([0.1, 0.2, 0.3]))))
    np.testing.assert_array_equal(np.asarray(tj.rigid_mobility(GOOD, ROBOT, point=[0.1, 0.0])),
                                  np.asarray(tj.rigid_mobility(GOOD, ROBOT, point=np.array([0.1, 0.0]))))
