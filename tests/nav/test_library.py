"""The primitives keep their promises on the full model; the baseline reaches its target."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from conftest import ROBOT


def test_primitives(library, family):
    rows = {r["primitive"]: r for r in library.describe()}
    assert set(rows) == set(tj.PRIMITIVES)
    # Independent of the library's own numbers: the full model of each stored gait.
    summ = tj.period_summary(family.gait(library.cos, library.sin), ROBOT)
    net = {n: np.asarray(summ.net[i]) for i, n in enumerate(library.names)}
    for name in ("fastest", "efficient"):
        assert net[name][0] > 0 and abs(net[name][1]) < 1e-12 * net[name][0] and abs(net[name][2]) < 1e-12
    assert net["sideways"][1] > 0 and abs(net["sideways"][0]) < 1e-12 * net["sideways"][1]
    for name, sign in (("rotor+", 1), ("rotor-", -1)):
        assert sign * net[name][2] > 0 and np.hypot(*net[name][:2]) < 1e-12 * abs(net[name][2])
    for name, sign in (("left", 1), ("right", -1)):
        mm = tj.mean_motion_from_net(jnp.asarray(net[name]))
        assert float(mm.radius) == pytest.approx(library.turn_radius, rel=1e-9)
        assert sign * float(mm.omega) > 0
        assert abs(float(mm.velocity[1])) < 1e-9 * float(mm.speed)  # the circle's tangent is the body x-axis
    # The small stroke is the more efficient straight swimmer, the large one the faster.
    assert rows["efficient"]["speed_per_power"] > rows["fastest"]["speed_per_power"]
    assert rows["fastest"]["speed"] > rows["efficient"]["speed"]
    # All members of the family, inside its bound.
    assert float(jnp.max(family.relative_amplitude(library.cos, library.sin))) < 1
    np.testing.assert_allclose(family.gait(library.cos, library.sin).sides(jnp.array([0.0]))[:, 0], 1.0, atol=1e-14)


def test_library_saves_and_loads(library, tmp_path):
    paths = library.save(tmp_path)
    saved = tj.load_gait(tmp_path / "rotorp.json")
    i = library.index("rotor+")
    np.testing.assert_allclose(saved.gait.cos, library.cos[i], rtol=1e-15)
    np.testing.assert_allclose(saved.provenance["net_motion"], library.nets[i], rtol=1e-15)
    assert saved.robot.radius == pytest.approx(float(ROBOT.radius))
    assert tj.load_gait(paths[-1]).gait.batch_shape == (len(tj.PRIMITIVES),)


def test_baseline_reaches_target(library):
    start, target = jnp.array([0.1, 0.2, 0.3]), jnp.array([0.1015, 0.2005, 0.45])
    b = tj.baseline(library, start, target)
    np.testing.assert_allclose(b.chain.end, target, rtol=0, atol=1e-12)
    names = [n for n, _ in b.legs]
    assert names[1] == "fastest" and names[0].startswith("rotor") and names[2].startswith("rotor")
    assert b.periods == sum(n for _, n in b.legs) and float(b.energy) > 0
    with pytest.raises(ValueError, match="target must be a pose"):
        tj.baseline(library, start, jnp.zeros(2))
    with pytest.raises(ValueError, match="target must be finite"):
        tj.baseline(library, start, jnp.array([0.0, np.inf, 0.0]))
