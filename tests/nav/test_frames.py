"""The robot within the periods (`trijax._nav._frames`): frames at the period starts are the
chain's exact poses, within a period the integration from the chained start, and the
integrated period ends meet the next exact start."""

import jax.numpy as jnp
import numpy as np

import trijax as tj
from trijax._nav._frames import frames, within_periods


def test_frames_follow_the_chain(family, rng):
    # Three members and samples_per_period=2: the integration program of test_family.
    cos, sin = family.bounded(jnp.asarray(rng.normal(size=(3, 3, 2, 1))))
    start = jnp.array([0.3, -0.2, 0.7])
    ch = tj.chain(family, cos, sin, start)
    within = within_periods(family, cos, sin, samples=2)
    assert within.shape == (3, 3, 3)
    np.testing.assert_array_equal(within[:, 0], 0.0)  # each period from the identity
    # Each integrated period, composed onto its exact start, ends at the next exact start.
    ends = np.asarray(tj.compose_motions(ch.poses[:-1], jnp.asarray(within[:, -1])))
    np.testing.assert_allclose(ends, ch.poses[1:], rtol=0, atol=1e-9)
    # A recurring member is integrated once, each period given its own member's motion.
    order = jnp.array([2, 0, 2, 2])
    np.testing.assert_array_equal(within_periods(family, cos[order], sin[order], samples=2), within[np.asarray(order)])
    fr = frames(family, cos, sin, ch.poses, within, per_period=2)
    assert fr.count == 7 and fr.times.tolist() == [0, 0.5, 1, 1.5, 2, 2.5, 3]
    whole = np.isclose(fr.times, np.round(fr.times))
    np.testing.assert_allclose(fr.poses[whole], ch.poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fr.sides[whole], np.broadcast_to(family.base, (4, 3)), atol=1e-14)
    # Half periods: the pose integrated from the chained start, the shape of the gait there.
    np.testing.assert_allclose(fr.poses[~whole], np.asarray(tj.compose_motions(ch.poses[:-1], jnp.asarray(within[:, 1]))),
                               atol=1e-15)
    np.testing.assert_allclose(fr.sides[~whole], np.asarray(family.gait(cos, sin).sides(jnp.array([np.pi])))[:, 0],
                               atol=1e-15)
    np.testing.assert_allclose(fr.spheres, tj.lab_positions(jnp.asarray(fr.sides), jnp.asarray(fr.poses)), atol=1e-15)
    # A frame budget shows a subset of whole periods (the first and the last) and the end.
    few = frames(family, cos, sin, ch.poses, within, per_period=2, max_frames=5)
    assert few.count == 5 and sorted(set(np.asarray(few.period).tolist())) == [0, 2, 3]
    np.testing.assert_allclose(few.poses[-1], ch.poses[-1], atol=0)
