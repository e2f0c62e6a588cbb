"""Shared test helpers (importable from every test module: `pythonpath = ["tests"]`)."""

import numpy as np

import trijax as tj

MODELS = tj.MODELS



def random_gait(rng, harmonics=2, amplitude=0.15, mean=(1.0, 1.0, 1.0), radius=0.1, margin=0.05):
    """A random valid gait with peak relative side amplitude `amplitude` (rejection sampling)."""
    mean = np.asarray(mean, float)
    robot = tj.Robot(radius, "rpy")
    for _ in range(1000):
        c = rng.normal(size=(3, harmonics))
        s = rng.normal(size=(3, harmonics))
        peak = float(tj.Gait(mean, c, s).amplitude(4096))
        g = tj.Gait(mean, c * amplitude / peak, s * amplitude / peak)
        try:
            tj.validate(g, robot, triangle_margin=margin)
            return g
        except ValueError:
            continue
    raise RuntimeError("no valid random gait found")
