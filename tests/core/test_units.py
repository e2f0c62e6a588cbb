"""Physical units (`_core/_units.py`): scales, conversions, the seed's dimensional estimate."""

import math

import numpy as np
import pytest

import trijax as tj


def test_isolated_sphere_drag_in_si_is_stokes_law():
    # A sphere of radius R dragged at speed U feels 6 pi eta R U: in trijax's units the drag
    # of a sphere moving at v (units L omega) is -v (units 6 pi eta R L omega).
    robot = tj.Robot(0.1)
    units = tj.Units.of(robot, radius=5e-6, frequency=10.0)
    v = 0.37
    u_si = units.speed_m_per_s(v)
    np.testing.assert_allclose(units.force_n(v), 6 * math.pi * tj.WATER_20C * 5e-6 * u_si, rtol=1e-14)
    # Power = force x speed, in watts.
    np.testing.assert_allclose(units.power_w(v * v), units.force_n(v) * u_si, rtol=1e-14)
    assert units.length == pytest.approx(5e-5) and units.omega == pytest.approx(20 * math.pi)


def test_units_of_a_gait_with_another_length_scale():
    # Mean sides summing to 6: L = 2 (gait units); R = 0.2 gait units = 0.1 L.
    gait = tj.generic_gait(0.1, length=2.0)
    robot = tj.Robot(0.2)
    units = tj.Units.of(robot, gait=gait, length=1e-5, omega=1.0)
    assert units.radius == pytest.approx(1e-6)
    # kT in the robot's energy unit 6 pi eta R L^2 omega.
    np.testing.assert_allclose(units.kT_dimensionless,
                               1.380649e-23 * 293.15 / (6 * math.pi * 1.0016e-3 * 1e-6 * 1e-10), rtol=1e-12)


def test_seed_estimate_and_bad_units():
    assert tj.Units.seed_estimate() == pytest.approx(0.24)  # omega eps^2 delta at (30, 0.2, 0.2)
    robot = tj.Robot()
    with pytest.raises(ValueError, match="exactly one of length"):
        tj.Units.of(robot, frequency=1.0)
    with pytest.raises(ValueError, match="exactly one of omega"):
        tj.Units.of(robot, length=1e-5, omega=1.0, frequency=1.0)
    with pytest.raises(ValueError, match="viscosity must be a positive"):
        tj.Units.of(robot, length=1e-5, omega=1.0, viscosity=-1.0)
