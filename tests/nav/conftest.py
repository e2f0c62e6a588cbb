"""Shared objects of the navigation tests: one robot, one family, its stroke model and its
library (built once per worker; the kernels come from the session's compilation cache)."""

import pytest

import trijax as tj
from nav_common import EPS, ROBOT


@pytest.fixture(scope="session")
def family():
    return tj.Family(ROBOT, eps=EPS)


@pytest.fixture(scope="session")
def stroke_model(family):
    return tj.StrokeModel(family)


@pytest.fixture(scope="session")
def library(family, stroke_model):
    return tj.build_library(family, turn_radius=0.05, model=stroke_model)
