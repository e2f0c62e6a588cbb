"""The float64 policy (`trijax/_precision.py`): entry points refuse to compute in float32;
host data is converted and placed without compiling anything."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._precision import as_float64, on_host, stack_on_host

from helpers import jax_events


def test_entry_points_refuse_float32_after_x64_is_switched_off():
    gait, robot = tj.generic_gait(0.1), tj.Robot(0.1)
    calls = (lambda: tj.net_motion(gait, robot), lambda: tj.period_summary(gait, robot),
             lambda: tj.simulate(gait, robot), lambda: tj.small_amplitude(gait, robot),
             lambda: tj.paper_surrogate(gait, robot), lambda: tj.Gait((1, 1, 1), [[0.1], [0], [0]]))
    jax.config.update("jax_enable_x64", False)
    try:
        for call in calls:
            with pytest.raises(RuntimeError, match="trijax needs float64"):
                call()
    finally:
        jax.config.update("jax_enable_x64", True)
    assert tj.net_motion(gait, robot).dtype == jax.numpy.float64


def test_host_data_is_placed_without_compiling_and_where_jax_would_put_it():
    # Eagerly, `jnp.asarray` of host data and every reshaping or indexing operation compile
    # a program per shape; trijax's conversions and glue work on the host instead. Shapes
    # no other test uses, so that nothing comes from a cache.
    rng = np.random.default_rng(0)
    host = rng.standard_normal((7, 3, 5))
    with jax_events() as events:
        a, ints = as_float64(host, "x"), as_float64(np.arange(11), "n")
        glued = on_host(lambda v: v[None, 2:, ::2], jax.device_put(host))
        stacked = stack_on_host([host[0], jax.device_put(host[1]), host[2]])
    assert [name for event, name in events if event.endswith("backend_compile_duration")] == []
    np.testing.assert_array_equal(np.asarray(a), host)
    assert a.dtype == jnp.float64 and not a.weak_type and not a.committed
    assert ints.dtype == jnp.float64 and np.array_equal(np.asarray(ints), np.arange(11.0))
    np.testing.assert_array_equal(np.asarray(glued), host[None, 2:, ::2])
    np.testing.assert_array_equal(np.asarray(stacked), host[:3])
    assert not glued.committed and not stacked.committed
    # The device arrays own their data: writing to the host array afterwards changes none
    # of them. (`jax.device_put` keeps an aligned host buffer of this size as it is: a
    # gait built from a numpy array that its caller then reuses would change with it.)
    for big in (host, rng.standard_normal(300_000)):
        kept = big.copy()
        placed = (as_float64(big, "x"), on_host(lambda v: v[:], big), stack_on_host([big]))
        big[...] = np.nan
        for y in placed:
            np.testing.assert_array_equal(np.asarray(y).reshape(kept.shape), kept)
    cos = 0.01 * rng.standard_normal((100_000, 3, 1))
    gait = tj.Gait(np.ones((100_000, 3)), cos, np.zeros_like(cos))
    kept, cos[...] = cos.copy(), 1.0
    np.testing.assert_array_equal(np.asarray(gait.cos), kept)
    # An array committed to its device stays so, as the result of a JAX operation on it would
    # (jit keys its programs on it).
    device = jax.devices()[0]
    committed = on_host(lambda v: v[1:], jax.device_put(host, device))
    assert committed.committed and committed.sharding.device_set == {device}
    assert stack_on_host([jax.device_put(host[0], device), host[1]]).committed
    # Traced, the same functions are JAX's operations.
    f = jax.jit(lambda x: (as_float64(x, "x"), on_host(lambda v: v[None, 2:, ::2], x), stack_on_host([x, 2 * x])))
    got = f(host)
    np.testing.assert_array_equal(np.asarray(got[1]), host[None, 2:, ::2])
    np.testing.assert_array_equal(np.asarray(got[2]), np.stack([host, 2 * host]))
    for bad, message in ((np.ones(3, complex), "must be real, got dtype complex128"), (None, "must be a real array"),
                         ([1.0, "a"], "must be real"), (np.ones(2, bool), "must be real, got dtype bool")):
        with pytest.raises(ValueError, match=message):
            as_float64(bad, "x")
