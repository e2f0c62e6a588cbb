"""The per-period map: symmetries, the scallop theorem, convergence, batching, gradients."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from trijax._core._period import CHUNK, REFINE_ROWS, _eager_kernel, _evaluate, _evaluate_few, bucket, needs_more_nodes

from helpers import HARMONICS, MODELS, jax_events, near_limit_gaits, random_gait

ROBOT_RADIUS = 0.1


def robot(model):
    return tj.Robot(ROBOT_RADIUS, model)


@pytest.fixture(scope="module")
def gaits():
    rng = np.random.default_rng(7)
    return [random_gait(rng, harmonics=h, amplitude=a).with_harmonics(HARMONICS) for h, a in ((1, 0.2), (2, 0.15), (3, 0.25))]


def rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


@pytest.mark.parametrize("model", MODELS)
def test_relabelling_rotates_displacement(model, gaits):
    for g in gaits:
        net = np.asarray(tj.net_motion(g, robot(model)))
        new = np.asarray(tj.net_motion(g.relabelled(), robot(model)))
        # The new body axis points to old sphere 2: at tau = 0 it is at angle psi0.
        rho = np.asarray(tj.body_positions(g.sides(jnp.zeros(1))[0]))
        psi0 = np.arctan2(rho[1, 1], rho[1, 0])
        np.testing.assert_allclose(new[2], net[2], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(new[:2]), np.linalg.norm(net[:2]), rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(rot(psi0) @ new[:2], net[:2], rtol=1e-10, atol=1e-14)
        # Three relabellings are the identity.
        back = np.asarray(tj.net_motion(g.relabelled(3), robot(model)))
        np.testing.assert_allclose(back, net, rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("model", MODELS)
def test_mirror_image(model, gaits):
    for g in gaits:
        net = np.asarray(tj.net_motion(g, robot(model)))
        mir = np.asarray(tj.net_motion(g.mirrored(), robot(model)))
        np.testing.assert_allclose(mir, net * np.array([1, -1, -1]), rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_scallop_theorem(model, rng):
    # Reciprocal gaits: the shape moves back and forth along one curve in shape space.
    for h in (1, 3):
        f_cos, f_sin = rng.normal(size=h), rng.normal(size=h)
        direction = rng.normal(size=3)
        scale = 0.2 / (np.abs(direction).max() * (np.abs(f_cos).sum() + np.abs(f_sin).sum()))
        g = tj.Gait(np.ones(3), scale * np.outer(direction, f_cos), scale * np.outer(direction, f_sin))
        net = np.asarray(tj.net_motion(g.with_harmonics(HARMONICS), robot(model)))
        assert np.abs(net).max() < 1e-12, net
    # A non-reciprocal gait of the same size does move.
    g = tj.Gait(np.ones(3), 0.1 * np.eye(3)[:, :1], 0.1 * np.eye(3)[:, 1:2]).with_harmonics(HARMONICS)
    assert np.abs(np.asarray(tj.net_motion(g, robot(model)))).max() > 1e-5


@pytest.mark.parametrize("model", MODELS)
def test_time_reversal_gives_inverse_motion(model, gaits):
    for g in gaits:
        net = tj.net_motion(g, robot(model))
        rev = np.asarray(tj.net_motion(g.reversed(), robot(model)))
        np.testing.assert_allclose(rev, tj.inverse_motion(net), rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(tj.compose_motions(net, rev), 0.0, atol=1e-14)


@pytest.mark.parametrize("model", MODELS)
def test_scaling_every_length_scales_the_translation_alone(model, gaits):
    """Stokes flow has no length of its own: sides and sphere radius times `lam` give the
    same rotation per period, `lam` times the translation, and `lam^2` times the power (whose
    unit `6 pi eta R L^2 omega^2` holds one power of the radius)."""
    lam = 1.7
    for g in gaits:
        ref = tj.period_summary(g, robot(model))
        big = tj.period_summary(tj.Gait(lam * g.mean, lam * g.cos, lam * g.sin), tj.Robot(lam * ROBOT_RADIUS, model))
        net = np.asarray(ref.net)
        np.testing.assert_allclose(np.asarray(big.net), net * np.array([lam, lam, 1.0]), rtol=1e-10,
                                   atol=1e-13 * np.abs(net).max())
        np.testing.assert_allclose(float(big.mean_power), lam**2 * float(ref.mean_power), rtol=1e-12)


def test_stokes_rotates_without_translating(gaits):
    # The seed's discussion (iii): no hydrodynamic interaction, no net translation, but the
    # drag and the constraint reactions alone rotate the robot.
    for g in gaits:
        net = np.asarray(tj.net_motion(g, robot("stokes")))
        assert np.abs(net[:2]).max() < 1e-15
        assert abs(net[2]) > 1e-4


def test_spectral_convergence(gaits):
    g = gaits[2]
    r = robot("rpy")

    # One entry point (one compiled kernel per node count): `net_motion_and_error`'s net is
    # `net_motion`'s.
    @functools.cache
    def net_and_error(n):
        net, est = tj.net_motion_and_error(g, r, nodes=n)
        return np.asarray(net), np.asarray(est)

    ref = net_and_error(512)[0]
    nodes = np.array([16, 24, 32, 40, 48])
    err = np.array([np.abs(net_and_error(int(n))[0] - ref).max() for n in nodes])
    # Geometric decay: log(error) is linear in N and falls by orders of magnitude.
    slope, intercept = np.polyfit(nodes, np.log(err), 1)
    assert slope < -0.3, (err, slope)
    fit = np.exp(intercept + slope * nodes)
    assert np.all(np.abs(np.log(err / fit)) < 2.5), err
    assert np.abs(np.asarray(tj.net_motion(g, r, nodes=128)) - ref).max() < 1e-14
    # Above 512 nodes the antiderivative is two FFTs instead of a matrix: the same numbers.
    assert np.abs(np.asarray(tj.net_motion(g, r, nodes=1024)) - ref).max() < 1e-14
    # The built-in estimate |net(N) - net(N/2)| bounds the error of the N/2-node result.
    for n in (32, 48, 64):
        est = net_and_error(n)[1]
        coarse = net_and_error(n // 2)[0]
        assert np.all(np.abs(coarse - ref) <= est * 1.01 + 1e-17)


def test_default_nodes_reach_1e9_at_8_harmonics_and_40_percent():
    rng = np.random.default_rng(3)
    r = robot("rpy")
    for _ in range(3):
        g = random_gait(rng, harmonics=8, amplitude=0.4)
        ref = np.asarray(tj.net_motion(g, r, nodes=1024))
        net = np.asarray(tj.net_motion(g, r))
        assert np.linalg.norm(net[:2] - ref[:2]) < 1e-9 * np.linalg.norm(ref[:2])
        assert abs(net[2] - ref[2]) < 1e-9 * abs(ref[2])


def test_default_refines_near_degenerate_triangles():
    """Near a degenerate triangle the default node count converges slowly (README,
    "Per-period map"); where the estimate `|net(N) - net(N/2)|` exceeds 1e-6 of the motion
    the default evaluates again on 8 times the nodes, and these gaits, down to 1.2 times
    the least margin `trijax.validate` accepts, are good to 1e-9. With `nodes` given there
    is no refinement."""
    g, r = near_limit_gaits(ROBOT_RADIUS), robot("rpy")
    tj.validate(g, r)
    ref = np.asarray(tj.net_motion(g, r, nodes=2048))
    scale = np.abs(ref).max(axis=-1)
    fixed, est = (np.asarray(x) for x in tj.net_motion_and_error(g, r, nodes=tj.default_nodes(HARMONICS)))
    fixed_err = np.abs(fixed - ref).max(axis=-1) / scale
    flagged = est.max(axis=-1) / scale > 1e-6
    rule = needs_more_nodes(fixed, est, xp=np)  # what a program with refine=True flags
    # The fixed default misses 1e-9 near degeneracy, and the estimate says so.
    assert np.all(fixed_err[-2:] > 1e-8), fixed_err
    assert np.all(flagged | (fixed_err < 1e-9)), (fixed_err, flagged)
    # Near contact the fixed default is as accurate as anywhere else.
    assert np.all(fixed_err[:3] < 1e-12), fixed_err
    # The default refines.
    net, est = (np.asarray(x) for x in tj.net_motion_and_error(g, r))
    err = np.abs(net - ref).max(axis=-1) / scale
    assert np.all(err < 1e-9), err
    assert np.all(est.max(axis=-1) / scale <= 1e-6), est
    # Under jit refinement is asked for (`refine=True`), inside the program. A chunk refines
    # only its flagged rows, `REFINE_ROWS` at a time: 70 rows of which 60 are flagged (two
    # rounds of 32, a third skipped), the others as without refinement; and the derivative
    # through the rounds (forward mode, whose transpose is reverse mode) against central
    # differences. Then one gait alone (refined whole), and its derivative.
    rows = np.concatenate([np.tile(np.flatnonzero(rule), 60 // rule.sum()), np.arange(10) % 3])
    assert rule[rows[:60]].all() and not rule[rows[60:]].any() and REFINE_ROWS == 32
    batch = jax.tree_util.tree_map(lambda x: np.asarray(x)[rows], g)
    refined = jax.jit(lambda gg: tj.net_motion(gg, r, refine=True))
    jitted = np.asarray(refined(batch))
    assert np.all(np.abs(jitted - ref[rows]).max(axis=-1) / scale[rows] < 1e-9)
    np.testing.assert_allclose(jitted[60:], fixed[rows[60:]], rtol=1e-13, atol=1e-17)
    u = jnp.array([0.3, 1.0, -0.7])
    fb = jax.jit(lambda c: jnp.sum(tj.net_motion(tj.Gait(batch.mean, c, batch.sin), r, refine=True) @ u))
    d = jnp.asarray(np.random.default_rng(3).normal(size=batch.cos.shape)) * 1e-2
    slope = jax.jit(lambda c: jax.jvp(fb, (c,), (d,))[1])(batch.cos)
    h = 1e-5
    np.testing.assert_allclose(float(slope), float((fb(batch.cos + h * d) - fb(batch.cos - h * d)) / (2 * h)),
                               rtol=1e-5)
    w = jnp.array([1.0, -2.0, 0.5])
    f = jax.jit(lambda c: jnp.dot(w, tj.net_motion(tj.Gait(g.mean[6], c, g.sin[6]), r, refine=True)))
    d = jnp.asarray(np.random.default_rng(2).normal(size=g.cos[6].shape))
    value, slope = jax.jit(lambda c: jax.jvp(f, (c,), (d,)))(g.cos[6])
    assert abs(float(value) - float(w @ ref[6])) < 1e-9 * scale[6]
    h = 1e-5
    fd = (f(g.cos[6] + h * d) - f(g.cos[6] - h * d)) / (2 * h)
    np.testing.assert_allclose(float(slope), float(fd), rtol=1e-6)


# Three gaits of `tj.random_gaits(jax.random.key(2012), 10**4, harmonics=2, eps=0.4,
# robot=tj.Robot(0.1, "rpy"), spectrum="flat", triangle_margin=0.05)` (rows 7351, 7564,
# 492): they turn 0.3-0.6 rad per period and translate only 4e-4 to 5e-3 L.
TURNING = tj.Gait(
    np.ones((3, 3)),
    [[[0.01900856410883996, -0.24802372795632438], [-0.15926268330543095, -0.1947479531674288],
      [-0.041874369820153245, 0.23322517952718397]],
     [[-0.035701530872223636, -0.20710812418245003], [-0.15919467715768104, -0.1186910336507865],
      [0.198426898761611, 0.10464462874372829]],
     [[-0.15798790410011768, -0.03030038948401926], [-0.05896566772857534, 0.032857419633562646],
      [0.02105927190415099, 0.17981498092588927]]],
    [[[-0.15167309884597213, 0.022677784405454475], [-0.05347140452325, -0.12288874081695562],
      [-0.13735213438352792, 0.10750507160653361]],
     [[0.023016415355144686, 0.2539781292301529], [-0.12256887794778688, -0.1632507390223906],
      [-0.027393818737200346, -0.020866266531186683]],
     [[-0.010564828241721018, 0.15863366566593737], [-0.18179814059568342, -0.21872817222414576],
      [-0.06397134683369382, -0.27874469768478927]]])


def test_default_refines_gaits_that_turn_more_than_they_translate():
    """At large amplitude the translation of a gait that turns much more than it translates
    converges more slowly than its rotation. With the fixed default these gaits'
    translations are off by more than 1e-9 of themselves, while the estimate is below 1e-6
    of the largest component (the rotation): a rule comparing it with that component does
    not refine them. Compared component by component (`needs_more_nodes`) it does, and the
    default is good to 1e-9 in the translation and in the rotation."""
    r = robot("rpy")
    ref = np.asarray(tj.net_motion(TURNING, r, nodes=2048))

    def error(net):  # translation relative to the translation, rotation to the rotation
        moved = np.hypot(*(net - ref)[:, :2].T) / np.hypot(*ref[:, :2].T)
        return np.maximum(moved, np.abs(net[:, 2] - ref[:, 2]) / np.abs(ref[:, 2]))

    fixed, est = (np.asarray(x) for x in tj.net_motion_and_error(TURNING, r, nodes=tj.default_nodes(2)))
    assert np.all(np.abs(ref[:, 2]) > 10 * np.hypot(*ref[:, :2].T))
    assert np.all(error(fixed) > 1e-9), error(fixed)
    assert np.all(est.max(axis=-1) < 1e-6 * np.abs(fixed).max(axis=-1))
    assert np.all(needs_more_nodes(fixed, est, xp=np))
    assert np.all(error(np.asarray(tj.net_motion(TURNING, r))) < 1e-9)


def test_batched_gait_equals_vmap_equals_loop():
    rng = np.random.default_rng(11)
    n = 1000
    pad = [(0, 0), (0, 0), (0, HARMONICS - 2)]  # two harmonics, padded (helpers.HARMONICS)
    c = np.pad(rng.normal(size=(n, 3, 2)) * 0.03, pad)
    s = np.pad(rng.normal(size=(n, 3, 2)) * 0.03, pad)
    batch = tj.Gait(np.ones((n, 3)), c, s)
    r = robot("rpy")
    direct = np.asarray(tj.net_motion(batch, r))
    vm = np.asarray(jax.vmap(tj.net_motion, in_axes=(0, None))(batch, r))
    # (The batch was validated above; validating each gait again would change no number.)
    loop = np.array([np.asarray(tj.net_motion(tj.Gait(np.ones(3), c[i], s[i]), r, validate=False)) for i in range(n)])
    # (atol: rounding of the smallest components, 1e-15 of the motion's scale, ~1e-2.)
    np.testing.assert_allclose(direct, loop, rtol=1e-12, atol=1e-17)
    np.testing.assert_allclose(vm, loop, rtol=1e-12, atol=1e-17)
    # Leading batch axes of any rank.
    two = tj.Gait(np.ones((10, 100, 3)), c.reshape(10, 100, 3, HARMONICS), s.reshape(10, 100, 3, HARMONICS))
    np.testing.assert_allclose(np.asarray(tj.net_motion(two, r)).reshape(n, 3), loop, rtol=1e-12, atol=1e-17)


def test_no_recompilation(gaits):
    g = gaits[0]
    compiled = lambda: _evaluate._cache_size() + _evaluate_few._cache_size()  # noqa: E731
    tj.net_motion(g, robot("rpy"))
    size = compiled()
    other = tj.Gait(g.mean * 1.01, g.cos * 0.9, g.sin * 1.1)
    tj.net_motion(other, robot("rpy"))
    tj.net_motion(g, tj.Robot(0.07, "rpy"))  # another radius: a leaf, not static
    f = jax.jit(lambda gg: tj.net_motion(gg, robot("rpy")))
    f(g)
    n_jit = f._cache_size()
    f(other)
    assert compiled() == size
    assert f._cache_size() == n_jit == 1
    # Eager calls of fewer than CHUNK rows run the quickly compiled program, larger ones the
    # optimised one (trijax/_compile.py); both compute the same map.
    assert [_eager_kernel(n) for n in (1, CHUNK - 1, CHUNK, 10_000)] == [_evaluate_few] * 2 + [_evaluate] * 2


def test_eager_batches_of_nearby_sizes_share_one_program():
    # An eager batch runs as `bucket(size)` rows, padded with copies of its last gait and
    # dropped again: sizes 5 to 8 share one compiled program, 17 to 32 another. Every row
    # equals the batch evaluated under jit as it is (no padding there), a rank-2 batch keeps
    # its shape, and an invalid gait is named at its own index, not a padded one.
    r = robot("rpy")
    rng = np.random.default_rng(12)
    c, s = (np.pad(rng.normal(size=(32, 3, 2)) * 0.03, [(0, 0), (0, 0), (0, HARMONICS - 2)]) for _ in range(2))
    mean = np.ones((32, 3))
    ref = np.asarray(jax.jit(lambda g: tj.net_motion(g, r))(tj.Gait(mean, c, s)))
    assert [bucket(n) for n in (1, 5, 8, 17, 32, 256, 257, 10_000)] == [1, 8, 8, 32, 32, 256, 257, 10_000]
    tj.net_motion(tj.Gait(mean[:8], c[:8], s[:8]), r)
    with jax_events() as events:
        for n in (5, 6, 7, 17, 24, 31):
            out = tj.net_motion(tj.Gait(mean[:n], c[:n], s[:n]), r)
            assert isinstance(out, jax.Array) and out.shape == (n, 3)
            np.testing.assert_allclose(out, ref[:n], rtol=1e-12, atol=1e-17)
    traces = [name for event, name in events if event.endswith("jaxpr_trace_duration") and name == "_evaluate_summary"]
    assert len(traces) <= 1, traces  # the 32-row program, unless traced before
    two = tj.period_summary(tj.Gait(mean[:6].reshape(2, 3, 3), c[:6].reshape(2, 3, 3, -1), s[:6].reshape(2, 3, 3, -1)), r)
    assert two.net.shape == (2, 3, 3) and two.mean.centre.shape == (2, 3, 2)
    np.testing.assert_allclose(two.net.reshape(6, 3), ref[:6], rtol=1e-12, atol=1e-17)
    bad = mean[:6].copy()
    bad[5, 0] = 0.15  # side k of the last gait, gait[1, 2], below 2R = 0.2
    with pytest.raises(ValueError, match=r"gait\[1, 2\]"):
        tj.net_motion(tj.Gait(bad.reshape(2, 3, 3), c[:6].reshape(2, 3, 3, -1), s[:6].reshape(2, 3, 3, -1)), r,
                      validate=False)


@pytest.mark.parametrize("model", MODELS)
def test_gradients_against_finite_differences(model, gaits):
    g = gaits[1]
    weights = jnp.array([1.0, -2.0, 0.5])

    def objective(mean, cos, sin, radius):
        return jnp.dot(weights, tj.net_motion(tj.Gait(mean, cos, sin), tj.Robot(radius, model)))

    args = (g.mean, g.cos, g.sin, jnp.asarray(ROBOT_RADIUS))
    grads = jax.jit(jax.grad(objective, argnums=(0, 1, 2, 3)))(*args)  # one program: compiles faster
    rng = np.random.default_rng(5)
    h = 1e-5
    for i, (arg, grad) in enumerate(zip(args, grads)):
        direction = jnp.asarray(rng.normal(size=np.shape(arg)))
        plus = list(args)
        minus = list(args)
        plus[i] = arg + h * direction
        minus[i] = arg - h * direction
        fd = (objective(*plus) - objective(*minus)) / (2 * h)
        an = jnp.sum(grad * direction)
        np.testing.assert_allclose(an, fd, rtol=1e-6, atol=1e-12)
        if not (model == "stokes" and i == 3):  # Stokes drag does not depend on R here
            assert abs(float(an)) > 1e-8  # a non-trivial derivative



def test_derivatives_at_a_mirror_symmetric_gait():
    """The isosceles gait turns by zero to rounding (`delta ~ 1e-17`), where `jnp.sinc`'s
    derivative was wrong (forward mode 1e-3 off here): forward and reverse mode against
    central differences, for every cosine coefficient."""
    g, model = tj.isosceles_gait(0.1), tj.Robot(ROBOT_RADIUS, "rpy")
    assert abs(float(tj.net_motion(g, model)[2])) < 1e-15
    w = jnp.array([1.0, -2.0, 0.5])
    f = lambda c: jnp.dot(w, tj.net_motion(tj.Gait(g.mean, c, g.sin), model, validate=False))  # noqa: E731
    both = jax.jit(lambda c: (jax.jacfwd(f)(c), jax.grad(f)(c)))
    fwd, rev = both(g.cos)
    h = 1e-6
    fd = np.zeros(g.cos.shape)
    for idx in np.ndindex(g.cos.shape):
        e = np.zeros(g.cos.shape)
        e[idx] = h
        fd[idx] = (f(g.cos + e) - f(g.cos - e)) / (2 * h)
    assert np.abs(fd).max() > 1e-2
    np.testing.assert_allclose(fwd, fd, atol=1e-9 * np.abs(fd).max())
    np.testing.assert_allclose(rev, fd, atol=1e-9 * np.abs(fd).max())

def test_mean_motion_is_consistent(gaits):
    g = gaits[2]
    mm = tj.mean_motion(g, robot("rpy"))
    net = np.asarray(mm.net)
    # The constant twist reproduces the per-period map.
    from trijax._core._se2 import exp

    np.testing.assert_allclose(exp(2 * np.pi * np.append(mm.velocity, mm.omega)), net, atol=1e-15)
    np.testing.assert_allclose(float(mm.radius) * abs(float(mm.omega)), float(mm.speed), rtol=1e-12)
    # Start and end of the period lie on the circle.
    c = np.asarray(mm.centre)
    np.testing.assert_allclose(np.linalg.norm(c), float(mm.radius), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(net[:2] - c), float(mm.radius), rtol=1e-12)
