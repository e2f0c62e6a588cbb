"""Constants and helpers of the thermal-noise tests (the fixtures are in conftest.py)."""

import jax
import numpy as np

import trijax as tj
from helpers import padded

ROBOT = tj.Robot(0.1, "rpy")
PASSIVE_MEAN = np.array([1.0, 1.25, 0.85])  # non-equilateral: its centre of mobility is off the centroid
KT_WALK = 4e-4  # D_r ~ 4e-4: many periods per rotational decorrelation (the map is valid)
WALK = dict(periods=2000, robots=1000, save_every=20)
# 20 periods: one save of the walk; Brownian increments drawn per step ("grid": the tree
# costs log2(640) draws per increment: about 15 times the run time here).
SDE = dict(periods=20, realisations=1000, steps_per_period=32, brownian="grid")


def gaits():
    """Passive rigid triangle (zero amplitude), straight swimmer (isosceles), circling swimmer
    (isosceles plus a small travelling wave: Omega comparable to D_r at KT_WALK)."""
    iso = tj.isosceles_gait(0.3)
    passive = tj.Gait(PASSIVE_MEAN, np.zeros((3, 1)))
    return tj.stack_gaits([padded(passive), padded(iso), padded(iso + tj.travelling_wave_gait(0.01))])


def stroke_average_mobility(gs, robot=ROBOT, samples=64):
    """`<M_b>` over the stroke from the rigid mobility at `samples` times (independent of the
    per-period quadrature)."""
    tau = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    return np.asarray(jax.jit(tj.rigid_mobility)(gs.sides(tau), robot)).mean(axis=-3)


