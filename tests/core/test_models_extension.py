"""A hydrodynamic model written by a user, as the README shows (`_core/_models.py`): one
class, and the whole library works with it."""

from typing import ClassVar

import numpy as np
import pytest

import trijax as tj


class MyOseen(tj.HydroModel):
    """The Oseen mobility written again outside trijax (its arithmetic as the built-in's,
    so that the results are bit for bit the same)."""

    name: ClassVar[str] = "test-my-oseen"

    def pair(self, r, radius):
        g = 0.75 * radius * (1.0 / r)
        return g, g


class MySeedResistance(tj.HydroModel):
    """The seed's first-order resistance written again outside trijax (as above)."""

    name: ClassVar[str] = "test-my-seed"
    resistance: ClassVar[bool] = True

    def pair(self, r, radius):
        g = 0.75 * radius * (1.0 / r)
        return g, g


@pytest.mark.parametrize("mine, builtin", [(MyOseen, "oseen"), (MySeedResistance, "oseen-linear")])
def test_a_user_model_reproduces_the_builtin_everywhere(mine, builtin):
    gait = tj.generic_gait(0.15)
    ours, theirs = tj.Robot(0.1, mine()), tj.Robot(0.1, builtin)
    assert tj.Robot(0.1, mine.name).model == mine()  # registered under its alias
    assert mine.name in tj.registered_models()
    np.testing.assert_array_equal(np.asarray(tj.net_motion(gait, ours)), np.asarray(tj.net_motion(gait, theirs)))
    np.testing.assert_allclose(np.asarray(tj.small_amplitude(gait, ours).twist),
                               np.asarray(tj.small_amplitude(gait, theirs).twist), rtol=1e-13)
    # Validation refuses the same too-close spheres (definiteness is checked: no theorem).
    touching = tj.Gait((1.0, 1.0, 1.0), np.zeros((3, 1)))
    for robot in (tj.Robot(0.5, mine()), tj.Robot(0.5, builtin)):
        if builtin == "oseen-linear":
            with pytest.raises(ValueError, match="not positive definite"):
                tj.validate(touching, robot)
        else:
            tj.validate(touching, robot)


def test_unknown_models_and_duplicate_names_are_refused():
    with pytest.raises(ValueError, match="unknown hydrodynamic model 'brinkman'"):
        tj.Robot(0.1, "brinkman")
    with pytest.raises(ValueError, match="exists already"):
        class Clash(tj.HydroModel):  # noqa: F841
            name: ClassVar[str] = "rpy"

            def pair(self, r, radius):
                return r, r
