"""Family through a base shape: continuity at period boundaries (checked), the amplitude
bound, the product of per-period maps against a direct integration, transitions."""

import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from nav_common import ROBOT


def _members(family, rng, n):
    raw = rng.normal(size=(n, 3, 2, 1))
    return family.bounded(jnp.asarray(raw))


def test_members_are_continuous_and_bounded(family, rng):
    cos, sin = _members(family, rng, 6)
    gaits = family.gait(cos, sin)
    # Every member starts and ends its period at the base shape ...
    np.testing.assert_allclose(gaits.sides(jnp.array([0.0, 2 * np.pi]))[..., 0, :], np.ones((6, 3)), atol=1e-14)
    for k in range(5):
        a = tj.Gait(gaits.mean[k], gaits.cos[k], gaits.sin[k])
        b = tj.Gait(gaits.mean[k + 1], gaits.cos[k + 1], gaits.sin[k + 1])
        assert float(tj.continuity_gap(a, b)) < 1e-14
    # ... and a gait about the base mean (not a member) does not.
    other = tj.Gait(family.base, cos[0], sin[0])
    assert float(tj.continuity_gap(gaits_k(gaits, 0), other)) > 1e-3
    # The bound holds for any raw parameters, and each side stays in base (1 +- 2 eps).
    assert float(jnp.max(family.relative_amplitude(cos, sin))) < 1
    sides = gaits.sides(jnp.linspace(0, 2 * np.pi, 257))
    assert float(jnp.max(jnp.abs(sides - 1.0))) < 2 * float(family.eps)
    # unbounded inverts bounded.
    c2, s2 = family.bounded(family.unbounded(cos, sin))
    np.testing.assert_allclose(c2, cos, atol=1e-14)
    np.testing.assert_allclose(s2, sin, atol=1e-14)


def gaits_k(g, k):
    return tj.Gait(g.mean[k], g.cos[k], g.sin[k])


def test_chain_equals_direct_integration(family, rng):
    """Three different members, one after the other: the product of their exact per-period
    maps against diffrax integrating each period from the pose the previous one reached."""
    cos, sin = _members(family, rng, 3)
    start = jnp.array([0.3, -0.2, 0.7])
    ch = tj.chain(family, cos, sin, start)
    pose = start
    for k in range(3):
        traj = tj.simulate(family.gait(cos[k], sin[k]), ROBOT, periods=1, samples_per_period=2, initial_pose=pose)
        pose = traj.poses[-1]
        np.testing.assert_allclose(pose, ch.poses[k + 1], rtol=0, atol=1e-9)
    assert float(jnp.max(jnp.abs(ch.nets[:, :2]))) > 1e-6  # the robot moved
    # The energy of each period is 2 pi <P> of its gait.
    np.testing.assert_allclose(ch.energy, 2 * np.pi * tj.period_summary(family.gait(cos, sin), ROBOT).mean_power,
                               rtol=1e-12)


def test_transition_between_shapes(family, rng):
    cos, sin = _members(family, rng, 1)
    a = family.gait(cos[0], sin[0])
    other = tj.Family(ROBOT, base=(1.05, 0.95, 1.0), eps=0.1)
    b = other.gait(cos[0] * 0.5, sin[0] * 0.5)
    assert float(tj.continuity_gap(a, b)) > 0.01
    tr = tj.transition(a, b, ROBOT)
    # The transition stroke is reciprocal: at tau = pi it has reached b's shape, and over the
    # full period it comes back with no net motion (scallop theorem), so its half-period pose
    # is the whole motion of the transition.
    np.testing.assert_allclose(tr.gait.sides(jnp.array([np.pi]))[0], b.sides(jnp.array([0.0]))[0], atol=1e-14)
    full = tj.simulate(tr.gait, ROBOT, periods=1, samples_per_period=2).poses[-1]
    assert float(jnp.max(jnp.abs(full))) < 1e-10
    assert float(jnp.max(jnp.abs(tr.motion))) > 1e-5 and float(tr.energy) > 0


def test_family_rejects_bad_input(family):
    # Before 2026-12-24 a start (2,) was named by an internal argument ("g1") and wrong types
    # gave an AttributeError.
    c, s = jnp.full((2, 3, 1), 0.01), jnp.zeros((2, 3, 1))
    with pytest.raises(ValueError, match=r"^chain: start must be a pose \(x, y, theta\), got shape \(2,\)"):
        tj.chain(family, c, s, start=jnp.zeros(2))
    # A NaN start gave NaN poses, and a NaN stroke the message "non-finite value in
    # gait.mean", before 2026-12-25.
    with pytest.raises(ValueError, match=r"^chain: start must be finite"):
        tj.chain(family, c, s, start=(0.0, 0.0, np.nan))
    with pytest.raises(ValueError, match=r"^chain: sin\[1, 2, 0\] \(period 1\) is not finite"):
        tj.chain(family, c, s.at[1, 2, 0].set(np.inf))
    with pytest.raises(ValueError, match="^chain needs a trijax.Family"):
        tj.chain(ROBOT, c, s)
    with pytest.raises(ValueError, match=r"^transition\(first, second, robot\) needs two trijax.Gait"):
        tj.transition("a", tj.generic_gait(0.1), ROBOT)
    with pytest.raises(ValueError, match=r"^transition: periods cannot be chosen"):  # a TypeError before
        tj.transition(tj.generic_gait(0.1), tj.generic_gait(0.1), ROBOT, periods=0)
    with pytest.raises(ValueError, match="largest eps"):
        tj.Family(ROBOT, eps=0.3)
    with pytest.raises(ValueError, match="base must be three positive"):
        tj.Family(ROBOT, base=(1.0, np.nan, 1.0))
    with pytest.raises(ValueError, match="harmonics"):
        tj.Family(ROBOT, harmonics=0)
