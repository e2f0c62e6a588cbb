"""Shared ensembles of the thermal-noise tests: one batch of three gaits, one per-period
map, one random walk and one resolved-SDE kernel for every test (compiled once)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from noise_common import KT_WALK, PASSIVE_MEAN, ROBOT, SDE, WALK, gaits, stroke_average_mobility


@pytest.fixture(scope="session")
def noise_gaits():
    return gaits()


@pytest.fixture(scope="session")
def reference(noise_gaits):
    """Independent reference values per gait: stroke-averaged mobility `(3, 3, 3)` (for the
    passive gait its constant mobility), and speed and rotation rate of the mean motion."""
    mm = tj.mean_motion(noise_gaits, ROBOT)
    return dict(mobility=stroke_average_mobility(noise_gaits), speed=np.asarray(mm.speed), omega=np.asarray(mm.omega))


@pytest.fixture(scope="session")
def walk(noise_gaits):
    noise = tj.period_noise(noise_gaits, ROBOT, KT_WALK)
    return noise, tj.random_walk(noise, jax.random.key(7), **WALK)


@pytest.fixture(scope="session")
def sde(noise_gaits):
    """`run(kT, extra=None, key=0)`: resolved trajectories of the three gaits (the passive one
    followed at sphere 1, started with its centroid at the origin), cached."""
    from trijax._core._geometry import body_positions

    rho1 = np.asarray(body_positions(jnp.asarray(PASSIVE_MEAN)))[0]
    point = np.zeros((3, 2))
    point[0] = rho1
    pose0 = np.zeros((3, 3))
    pose0[0, :2] = rho1
    done = {}

    def run(kT, extra=None, key=0):
        if (kT, extra, key) not in done:
            done[kT, extra, key] = tj.brownian_trajectories(
                noise_gaits, ROBOT, kT, jax.random.key(key), point=point, initial_pose=pose0, _extra_drift=extra, **SDE)
        return done[kT, extra, key]

    run.rho1 = rho1
    return run
