"""`trijax/_core/_fusion.py`: results packed in pairs come back unchanged."""

import jax
import numpy as np

from trijax._core._fusion import in_pairs


def test_pairs_come_back_bit_for_bit(rng):
    # Finite values of every magnitude, both signs and zeros: the division by 1 + 0i is exact.
    values = [rng.standard_normal(64) * 10.0 ** rng.integers(-300, 300, 64) for _ in range(4)]
    values[1][:4] = [0.0, -0.0, 1e-300, -1e300]
    side = rng.uniform(0.5, 2.0, 64)
    out = jax.jit(lambda v, k: in_pairs(v, k / k))(values, side)
    assert len(out) == 4
    for got, want in zip(out, values):
        assert np.array_equal(np.asarray(got), want)  # -0.0 == 0.0: only a zero's sign may move
    # Its derivative is the identity (second derivatives through the adjoint pass through it).
    g = jax.grad(lambda a: sum(x.sum() * (i + 1) for i, x in enumerate(in_pairs([a, 2 * a], side / side))))(values[0])
    np.testing.assert_allclose(np.asarray(g), 5.0, rtol=0)
