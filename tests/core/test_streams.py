"""A large eager batch split over host threads (`_core/_streams.py`): the same numbers, the
same errors, one compiled program."""

import jax
import numpy as np
import pytest

import trijax as tj
from trijax._core import _period, _streams

ROWS = 2 * _streams.MIN_ROWS_PER_STREAM + 7  # two parts, the second padded by one row


def _gaits(rows=ROWS, seed=5):
    rng = np.random.default_rng(seed)
    raw = tj.Gait(np.ones((rows, 3)), rng.normal(size=(rows, 3, 2)), rng.normal(size=(rows, 3, 2)))
    return raw.with_amplitude(0.15)


def test_split_rows_concatenates_the_parts_in_order():
    # A kernel of several outputs, its rows distinguishable: split into 1-4 parts (padded
    # where the rows do not divide), the rows come back in order and the padding dropped.
    rows = np.arange(11.0)

    def kernel(t, scale):
        return {"a": t["x"] * scale, "b": np.stack([t["x"], -t["x"]], axis=-1)}, t["x"] + 1

    for parts in (1, 2, 3, 4):
        out, plus = _streams.split_rows(kernel, {"x": rows}, 2.0, parts=parts)
        np.testing.assert_array_equal(out["a"], 2.0 * rows)
        np.testing.assert_array_equal(out["b"], np.stack([rows, -rows], axis=-1))
        np.testing.assert_array_equal(plus, rows + 1)
        later = _streams.split_rows(kernel, {"x": rows}, 2.0, parts=parts, wait=False)
        np.testing.assert_array_equal(later()[1], rows + 1)

    def failing(t):
        if t["x"][0] > 0:  # the second part's
            raise ValueError("part failed")
        return t["x"]

    with pytest.raises(ValueError, match="part failed"):
        _streams.split_rows(failing, {"x": rows}, parts=2)


def test_streamed_eager_map_equals_the_unsplit_program(monkeypatch):
    gaits, robot = _gaits(), tj.Robot(0.1, "rpy")
    monkeypatch.setenv("TRIJAX_STREAMS", "1")
    whole = tj.period_summary(gaits, robot)
    monkeypatch.setenv("TRIJAX_STREAMS", "2")
    calls = []
    monkeypatch.setattr(_period, "split_rows", lambda *a, **k: calls.append(k["parts"]) or _streams.split_rows(*a, **k))
    split = tj.period_summary(gaits, robot)
    assert calls == [2]  # the split path
    compiled = _period._evaluate_serial._cache_size()
    # To rounding: the parts' chunks of the map (whose size follows the batch's) differ from
    # the whole batch's, and XLA rounds each shape's arithmetic differently.
    for a, b in zip(jax.tree_util.tree_leaves(split), jax.tree_util.tree_leaves(whole)):
        assert a.shape == b.shape
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-15)
    # The same size again compiles nothing; `net_motion` reads the same numbers.
    np.testing.assert_array_equal(np.asarray(tj.net_motion(gaits, robot)), np.asarray(split.net))
    assert calls == [2, 2] and _period._evaluate_serial._cache_size() == compiled
    # Against a direct evaluation of a few rows (another program): to rounding.
    few = jax.tree_util.tree_map(lambda x: x[ROWS - 3:], gaits)
    np.testing.assert_allclose(np.asarray(split.net)[ROWS - 3:], np.asarray(tj.net_motion(few, robot)), atol=1e-15)


def test_streamed_eager_map_names_an_invalid_gait_of_the_second_part(monkeypatch):
    monkeypatch.setenv("TRIJAX_STREAMS", "2")
    gaits, robot = _gaits(), tj.Robot(0.1, "rpy")
    row = ROWS - 2  # in the second part
    cos = np.array(gaits.cos)
    cos[row, 1, 0] = 0.9  # side l dips to 0.1 < 2R
    bad = tj.Gait(gaits.mean, cos, gaits.sin)
    # The certified validation (before any result) and the kernel's own guard (without it).
    with pytest.raises(ValueError, match=rf"gait\[{row}\]: spheres overlap: side l"):
        tj.net_motion(bad, robot)
    with pytest.raises(ValueError, match=rf"gait\[{row}\]"):
        tj.net_motion(bad, robot, validate=False)
    masked = np.asarray(tj.net_motion(bad, robot, validate=False, check=False))
    assert np.isnan(masked[row]).all() and np.isfinite(np.delete(masked, row, axis=0)).all()


def test_streams_setting(monkeypatch):
    monkeypatch.setenv("TRIJAX_STREAMS", "3")
    assert _streams.streams() == 3
    assert _streams.parts_for(10 * _streams.MIN_ROWS_PER_STREAM) == 3
    assert _streams.parts_for(2 * _streams.MIN_ROWS_PER_STREAM - 1) == 1  # too few rows to split
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv("TRIJAX_STREAMS", bad)
        with pytest.raises(ValueError, match="TRIJAX_STREAMS must be a positive integer"):
            _streams.streams()
    monkeypatch.delenv("TRIJAX_STREAMS")
    assert _streams.streams() >= 1


def test_the_threads_take_over_a_float64_switch_of_the_calling_thread(monkeypatch):
    # JAX's float64 switch as a context is the calling thread's alone: the parts' threads
    # must compute in float64 as the caller does, not in the process's float32 default.
    monkeypatch.setenv("TRIJAX_STREAMS", "2")
    gaits, robot = _gaits(), tj.Robot(0.1, "rpy")
    reference = np.asarray(tj.net_motion(gaits, robot, validate=False, refine=False))
    jax.config.update("jax_enable_x64", False)
    try:
        with jax.enable_x64(True):
            net = tj.net_motion(gaits, robot, validate=False, refine=False)
    finally:
        jax.config.update("jax_enable_x64", True)
    assert net.dtype == np.float64
    np.testing.assert_array_equal(np.asarray(net), reference)


def test_the_threads_take_over_the_calling_threads_switches():
    # JAX's switches set as a context are the calling thread's alone (`jax.debug_nans` and
    # the others of `_streams._THREAD_SWITCHES`): a part run by another thread sees them.
    import jax.numpy as jnp

    log = jax.jit(jnp.log)
    rows = np.ones(20)
    rows[15] = -1.0  # a NaN in the second part only
    with jax.debug_nans(True):
        with pytest.raises(FloatingPointError, match="nan"):
            _streams.split_rows(log, rows, parts=2)
    out = _streams.split_rows(log, rows, parts=2)  # without the context: NaN, no error
    assert np.isnan(out[15]) and np.all(out[:15] == 0.0)
    seen = []

    def probe(t):  # each part records the switches its thread sees
        seen.append(_streams._callers_switches())
        return t

    with jax.numpy_rank_promotion("raise"), jax.default_matmul_precision("highest"):
        wanted = _streams._callers_switches()
        _streams.split_rows(probe, rows, parts=2, wait=False)()  # both parts on other threads
    assert len(seen) == 2 and all(v == wanted for v in seen)
    assert wanted["jax_numpy_rank_promotion"] == "raise" and wanted["jax_default_matmul_precision"] == "highest"
