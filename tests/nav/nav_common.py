"""Constants of the navigation tests (the fixtures are in conftest.py). A module of its own
name: `from conftest import ...` finds whichever `conftest` was imported last when several
test folders are collected together (tests/noise's has a `ROBOT` too)."""

import trijax as tj

# delta = 0.1, RPY; a single harmonic and the default nodes (64): one per-period kernel.
ROBOT = tj.Robot.from_delta(0.1, "rpy")
EPS = 0.15
