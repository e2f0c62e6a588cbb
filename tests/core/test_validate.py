"""Bad input: a clear ValueError naming the problem, eagerly; a run-time error under jit."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj

GOOD = dict(mean=np.ones(3), cos=0.1 * np.eye(3)[:, :2], sin=0.1 * np.eye(3)[:, 1:])


def spike_gait(depth_side=1):
    """Side `depth_side` dips to exactly 0.7 at eight points that fall midway between the
    points of a 256-sample grid (where it only reaches 0.70144)."""
    cos = np.zeros((3, 8))
    sin = np.zeros((3, 8))
    tau0 = np.pi / 256
    # 0.3 cos(8 (tau - tau0)) = 0.3 cos(8 tau0) cos(8 tau) + 0.3 sin(8 tau0) sin(8 tau)
    cos[depth_side, 7] = 0.3 * np.cos(8 * tau0)
    sin[depth_side, 7] = 0.3 * np.sin(8 * tau0)
    return tj.Gait(np.ones(3), cos, sin)


def test_overlap_between_samples_is_caught():
    g = spike_gait()
    tau = 2 * np.pi * np.arange(256) / 256
    assert np.asarray(g.sides(tau))[:, 1].min() > 0.7014  # sampling alone would pass
    with pytest.raises(ValueError, match=r"spheres overlap: side l \(spheres 1-2\)"):
        tj.validate(g, tj.Robot(0.70025 / 2, "rpy"))
    tj.validate(g, tj.Robot(0.69975 / 2, "rpy"))  # just clear of contact: certified valid


def test_triangle_inequality_between_samples():
    # m = 1.45 - 0.45 cos(8 (tau - tau0)) peaks at 1.9 midway between 256-grid points, so
    # k + l - m reaches 0.1 there but only 0.1021 on the grid.
    g = spike_gait(depth_side=2)
    g = tj.Gait(np.array([1.0, 1.0, 1.45]), -1.5 * g.cos, -1.5 * g.sin)
    tau = 2 * np.pi * np.arange(256) / 256
    assert 2.0 - np.asarray(g.sides(tau))[:, 2].max() > 0.102
    robot = tj.Robot(0.01, "rpy")
    with pytest.raises(ValueError, match=r"not a valid triangle: k \+ l - m reaches 0.1\b"):
        tj.validate(g, robot, triangle_margin=(0.1 + 1e-5) / 3.45)
    tj.validate(g, robot, triangle_margin=(0.1 - 1e-5) / 3.45)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(GOOD, cos=np.full((3, 2), np.nan)), "non-finite value in gait.cos"),
        (dict(GOOD, sin=np.where(np.eye(3)[:, 1:] > 0, np.inf, 0.0)), "non-finite value in gait.sin"),
        (dict(GOOD, mean=[1.0, np.nan, 1.0]), "non-finite value in gait.mean"),
        (dict(GOOD, mean=[1.0, -1.0, 1.0]), "mean sides must be positive"),
        (dict(GOOD, mean=[1.0, 1.0, 3.0]), "not a valid triangle"),
        (dict(GOOD, cos=0.85 * np.eye(3)[:, :2], sin=np.zeros((3, 2))), r"spheres overlap: side k .* near tau = 3.14"),
    ],
)
def test_bad_values(kwargs, message):
    g = tj.Gait(**kwargs)
    with pytest.raises(ValueError, match=message):
        tj.net_motion(g, tj.Robot(0.1, "rpy"))
    with pytest.raises(ValueError, match=message):
        tj.simulate(g, tj.Robot(0.1, "rpy"))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(mean=[1.0, 1.0], cos=np.zeros((3, 1))), r"gait.mean must have shape \(..., 3\)"),
        (dict(mean=np.ones(3), cos=np.zeros(3)), r"gait.cos must have shape \(..., 3, H\)"),
        (dict(mean=np.ones(3), cos=np.zeros((2, 4))), r"gait.cos must have shape"),
        (dict(mean=np.ones(3), cos=np.zeros((3, 0))), r"H >= 1"),
        (dict(mean=np.ones(3), cos=np.zeros((3, 2)), sin=np.zeros((3, 3))), "differ in harmonics"),
        (dict(mean=np.ones((4, 3)), cos=np.zeros((5, 3, 2))), "batch axes differ"),
        (dict(mean=np.ones(3), cos=np.zeros((3, 2), complex)), "must be real"),
        (dict(mean="abc", cos=np.zeros((3, 2))), "gait.mean must be"),
    ],
)
def test_bad_shapes_and_types(kwargs, message):
    with pytest.raises(ValueError, match=message):
        tj.Gait(**kwargs)


def test_bad_robot_and_options():
    with pytest.raises(ValueError, match="unknown hydrodynamic model"):
        tj.Robot(0.1, "lattice-boltzmann")
    for r in (0.0, -0.1, np.nan, np.inf):
        with pytest.raises(ValueError, match="radius must be positive"):
            tj.Robot(r)
    with pytest.raises(ValueError, match="radius must be a scalar"):
        tj.Robot([0.1, 0.2])
    g = tj.Gait(**GOOD)
    for nodes in (7, 4, 33, 62, 64.0, True):
        with pytest.raises(ValueError, match="nodes must be a multiple of 4"):
            tj.net_motion(g, tj.Robot(0.1), nodes=nodes)
    with pytest.raises(ValueError, match="expected a trijax.Robot"):
        tj.net_motion(g, 0.1)
    with pytest.raises(ValueError, match=r"is_valid\(gait, robot\) needs a trijax.Gait and a trijax.Robot"):
        tj.is_valid(np.ones(3), tj.Robot(0.1))
    with pytest.raises(ValueError, match=r"is_valid\(gait, robot\) needs .* got Gait and str"):
        tj.is_valid(g, "rpy")
    with pytest.raises(ValueError, match="periods must be a positive integer"):
        tj.simulate(g, tj.Robot(0.1), periods=0)
    with pytest.raises(ValueError, match="initial_pose"):
        tj.simulate(g, tj.Robot(0.1), initial_pose=(0.0, 1.0))
    with pytest.raises(ValueError, match="one gait"):
        tj.simulate(tj.stack_gaits([g, g]), tj.Robot(0.1))


def test_batched_validation_names_the_gait():
    good = tj.Gait(**GOOD)
    bad = tj.Gait(np.ones(3), 0.85 * np.eye(3)[:, :2], np.zeros((3, 2)))
    batch = tj.stack_gaits([good, good, bad, good])
    with pytest.raises(ValueError, match=r"gait\[2\]"):
        tj.net_motion(batch, tj.Robot(0.1))


def test_amplitude_certificate_changes_no_verdict_and_no_message(monkeypatch):
    """`validate` skips the grid for gaits certified by their amplitude bounds alone
    (`_validate._certain`). Over batches spanning three chunks, with gaits near contact, near
    a flat triangle and invalid ones in any chunk, its verdict and message are those of
    the grid alone (the certificate switched off)."""
    from trijax._core import _validate

    rng = np.random.default_rng(7)
    n, h = 5000, 2
    mean = 1.0 + 0.05 * rng.standard_normal((n, 3))
    scale = rng.choice([0.02, 0.08, 0.1], size=(n, 1, 1), p=[0.8, 0.1, 0.1])
    cos, sin = scale * rng.standard_normal((n, 3, h)), scale * rng.standard_normal((n, 3, h))
    # Planted: spheres 1-3 overlap (side k) at 700 and 4100, a flat triangle at 2600.
    for row, m, side, amp in ((700, (0.45, 1.0, 1.0), 0, 0.1), (2600, (1.0, 1.0, 1.9), 2, 0.2),
                              (4100, (0.5, 1.0, 1.0), 0, 0.15)):
        mean[row], cos[row], sin[row] = m, 0.0, 0.0
        cos[row, side, 0] = amp
    robot = tj.Robot(0.2, "oseen")  # a model without a definiteness theorem: that check too
    sure = _validate._certain(mean, cos, sin, 0.2, robot.model, _validate.DEFAULT_TRIANGLE_MARGIN)
    assert 20 < (~sure).sum() < n // 2  # the certificate is used, and the grid too

    def verdict(m, c, s):
        try:
            tj.validate(tj.Gait(m, c, s), robot)
        except ValueError as e:
            return str(e)
        return None

    def grid_alone(m, c, s):
        with monkeypatch.context() as patch:
            patch.setattr(_validate, "_certain", lambda mean, *a: np.zeros(len(mean), dtype=bool))
            return verdict(m, c, s)

    keep = np.ones(n, dtype=bool)
    found = {}
    for _ in range(8):  # the first invalid gait, then the next one with it removed, ...
        got = verdict(mean[keep], cos[keep], sin[keep])
        assert got == grid_alone(mean[keep], cos[keep], sin[keep])
        if got is None:
            break
        row = np.flatnonzero(keep)[int(got.split("[")[1].split("]")[0])]
        found[int(row)] = got.split(": ")[1]
        keep[row] = False
    assert got is None  # every invalid gait found, and the rest passes
    assert {700: "spheres overlap", 2600: "not a valid triangle", 4100: "spheres overlap"}.items() <= found.items()


def test_host_definiteness_checks_compile_one_program_per_power_of_two():
    # `validate`'s definiteness checks for a model without a theorem (`_validate._on_rows`):
    # batches of 5 to 8 gaits near contact share one compiled program per check (their rows
    # padded to 8), and give the matrices and verdicts of the model's eager arithmetic.
    from trijax._core import _fourier, _validate
    from trijax._core._geometry import body_positions
    from trijax._core._models import interaction_matrix

    rng = np.random.default_rng(7)
    robot = tj.Robot(0.3, "oseen")
    raw = tj.Gait(np.ones(3), rng.normal(size=(60, 3, 2)), rng.normal(size=(60, 3, 2)))
    gaits = raw.with_amplitude(rng.uniform(0.05, 0.3, 60))
    mean, cos, sin = (np.asarray(x) for x in (gaits.mean, gaits.cos, gaits.sin))
    lower = mean - _fourier.amplitude_bound(cos, sin)
    near = np.flatnonzero(~robot.model.certifies_definite(lower, 0.3))[:8]  # the bound is inconclusive
    assert near.size == 8
    mean, cos, sin, lower = mean[near], cos[near], sin[near], lower[near]
    checks = (_validate._definite_by_bound, _validate._sampled_matrices)
    tj.validate(tj.Gait(mean[:5], cos[:5], sin[:5]), robot)  # valid: every check ran
    compiled = [f._cache_size() for f in checks]
    for k in (6, 7, 8):
        tj.validate(tj.Gait(mean[:k], cos[:k], sin[:k]), robot)
    assert [f._cache_size() for f in checks] == compiled
    sides = np.swapaxes(_fourier.on_grid(mean, cos, sin, 64), -1, -2)
    for k in (1, 5, 8):
        np.testing.assert_allclose(_validate._sampled_matrices(sides[:k], 0.3, robot.model),
                                   interaction_matrix(body_positions(sides[:k]), 0.3, robot.model),
                                   rtol=1e-14, atol=1e-15)
        assert np.array_equal(_validate._definite_by_bound(lower[:k], 0.3, robot.model),
                              robot.model.certifies_definite(lower[:k], 0.3))


def test_invalid_gait_under_jit_raises_not_nan():
    # m = 1 + 1.1 cos(tau) > k + l near tau = 0: no triangle at the first node.
    bad = tj.Gait(np.ones(3), np.array([[0.0], [0.0], [1.1]]), np.zeros((3, 1)))
    f = jax.jit(lambda g: tj.net_motion(g, tj.Robot(0.05)))
    with pytest.raises(Exception, match="invalid gait"):
        jax.block_until_ready(f(bad))
    batch = tj.stack_gaits([tj.Gait(np.ones(3), np.zeros((3, 1)), 0.05 * np.eye(3)[:, :1]), bad])
    with pytest.raises(Exception, match="invalid gait"):
        jax.block_until_ready(jax.vmap(f)(batch))
    # Opting out of the run-time check gives NaN (for masked sweeps) - never silently.
    out = jax.jit(lambda g: tj.net_motion(g, tj.Robot(0.05), check=False))(bad)
    assert not np.isfinite(np.asarray(out)).all()


def test_float64_is_enforced():
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(RuntimeError, match="float64"):
            tj.Gait(**GOOD)
    finally:
        jax.config.update("jax_enable_x64", True)
    assert tj.Gait(**GOOD).cos.dtype == jnp.float64
