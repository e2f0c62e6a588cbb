"""The primitives keep their promises on the full model; the baseline reaches its target."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from nav_common import ROBOT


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
    # The two rotors are one stroke run forwards and backwards (time reversal: the opposite
    # turn at the same power); their theory starts have a degenerate phase, which the
    # stroke model breaks by a fixed rule, not by rounding (which once made them differ by
    # 5e-5 in power and 0.0335 against 0.0281 rad between XLA's two CPU emitters).
    assert net["rotor+"][2] == pytest.approx(-net["rotor-"][2], rel=1e-12)
    assert float(summ.mean_power[library.index("rotor+")]) == pytest.approx(
        float(summ.mean_power[library.index("rotor-")]), rel=1e-12)
    for name, sign in (("left", 1), ("right", -1)):
        mm = tj.mean_motion_from_net(jnp.asarray(net[name]))
        assert float(mm.radius) == pytest.approx(library.turn_radius, rel=1e-9)
        assert sign * float(mm.omega) > 0
        assert abs(float(mm.velocity[1])) < 1e-9 * float(mm.speed)  # the circle's tangent is the body x-axis
    # The fastest is the fastest straight swimmer of the library, faster than the sideways one
    # too (the same family and bound), and does not turn to the matching tolerance.
    speed = {n: np.hypot(*net[n][:2]) for n in net}
    assert speed["fastest"] > speed["efficient"] and speed["fastest"] > speed["sideways"]
    assert abs(net["fastest"][2]) < 1e-13 and abs(net["fastest"][1]) < 1e-13  # match_motion's tolerance
    # The efficient one has the largest speed per power of every primitive that translates.
    per_power = {n: r["speed_per_power"] for n, r in rows.items()}
    assert per_power["efficient"] == max(per_power.values())
    assert per_power["efficient"] > per_power["fastest"] > per_power["sideways"]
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
    # A sequence holds every period: a distant target (1e4 L: about 4e6 periods of the
    # fastest stroke) ran out of memory or time, and 1e300 L was an OverflowError, before
    # 2026-12-25. The limit is named, and a target within it is reached.
    for far in (1e4, 1e300):
        with pytest.raises(ValueError, match=r"^baseline: the fastest leg \(distance .*\) takes .* periods of its "
                                             r"primitive, more than 100000: choose a nearer target"):
            tj.baseline(library, start, start + jnp.array([far, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"^baseline: periods must be at most 100000, got 1000000"):
        tj.baseline(library, start, target, periods=10**6)


def test_baseline_in_a_given_number_of_periods(library, family):
    """Fitted into fewer periods than its legs need, the turns go faster (strokes scaled up
    within the bound) and the end is still exact; into more, idle periods follow that cost
    nothing; into too few, a ValueError."""
    start, target = jnp.zeros(3), jnp.array([0.0008, -0.0006, -0.9])
    natural = tj.baseline(library, start, target)
    assert natural.periods > 24 and [n for n, _ in natural.legs] == ["rotor-", "fastest", "rotor-"]
    fitted = tj.baseline(library, start, target, periods=24)
    assert fitted.periods == 24 and sum(n for _, n in fitted.legs) == 24
    np.testing.assert_allclose(fitted.chain.end, target, rtol=0, atol=1e-12)
    amp = np.asarray(family.relative_amplitude(fitted.cos, fitted.sin))
    rotor = float(family.relative_amplitude(*library.coefficients("rotor-")))
    assert rotor < amp[0] < 1 and amp[-1] > rotor  # both turns faster than the primitive
    padded = tj.baseline(library, start, target, periods=natural.periods + 6)
    assert padded.legs[-1] == ("idle", 6) and padded.periods == natural.periods + 6
    # Each leg's period matched to 1e-13 (match_motion's tolerance): the end to periods x that.
    np.testing.assert_allclose(padded.chain.end, target, rtol=0, atol=natural.periods * 1e-13)
    assert float(padded.energy) == pytest.approx(float(natural.energy), rel=1e-12)
    with pytest.raises(ValueError, match="too few"):
        tj.baseline(library, start, target, periods=2)
    with pytest.raises(ValueError, match="within the family's amplitude bound"):
        tj.baseline(library, start, target, periods=8)  # 0.1 rad per period: beyond the bound
    with pytest.raises(ValueError, match="periods must be a positive integer"):
        tj.baseline(library, start, target, periods=0)
    here = tj.baseline(library, start, start, periods=5)  # at the target already: idle only
    assert here.legs == (("idle", 5),) and float(here.energy) == 0.0
    np.testing.assert_array_equal(here.chain.end, start)


@pytest.mark.parametrize("name", ["fastest", "efficient"])
def test_straight_primitives_are_local_optima(library, family, name):
    """Neighbours of the fastest (efficient) stroke that stay straight and within the bound
    swim no faster (no more efficiently): the isosceles strokes (phases moved 0.05 rad
    with sides 1 and 2 kept in phase: mirror-symmetric, so straight along x) and strokes
    of smaller amplitude. An independent check of `straight_stroke`'s ascent (one batch of
    seven, computed afresh)."""
    from trijax._nav._stroke import _straight_members

    c, s = library.coefficients(name)
    np.testing.assert_allclose(family.relative_amplitude(c, s), 0.95, rtol=1e-6)
    phases = np.arctan2(np.asarray(s)[:, 0], np.asarray(c)[:, 0])
    assert abs(phases[0] - phases[1]) < 1e-9  # isosceles: sides 1 and 2 in phase
    h = 0.05
    moves = np.zeros((7, 6))
    moves[1:5, :3] = [[h, h, 0], [-h, -h, 0], [0, 0, h], [0, 0, -h]]
    moves[5, 3:], moves[6, 5] = -h, -h  # every side smaller; side 3 smaller
    params = np.concatenate([phases, np.full(3, 0.95)]) + moves
    summ = tj.period_summary(family.gait(*_straight_members(family, params)), ROBOT)
    net, power = np.asarray(summ.net), np.asarray(summ.mean_power)
    score = net[:, 0] if name == "fastest" else net[:, 0] / power
    assert np.all(score[1:] <= score[0] * (1 + 1e-6))
    assert np.all(np.abs(net[:, 1:]) < 1e-13)  # the mirror: straight along x, no rotation
