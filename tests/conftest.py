"""Test set-up: float64 before anything else, shared fixtures."""

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(20121002)
