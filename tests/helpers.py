"""Shared test helpers (importable from every test module: `pythonpath = ["tests"]`)."""

import contextlib
import functools

import jax
import jax.numpy as jnp
import numpy as np

import trijax as tj
from trijax._core._geometry import body_positions_and_velocities

MODELS = tj.MODELS

# Single test gaits of up to this many harmonics are padded to it with zeros (the same gait,
# `Gait.with_harmonics`): one compiled per-period kernel per model then serves them all.
HARMONICS = 3


# One listener for the whole process, registered on first use and never removed:
# `jax.monitoring.unregister_event_duration_listener` is absent from jax 0.8.0, the declared
# minimum. `jax_events()` blocks append to the lists that are open while an event fires.
_OPEN_RECORDERS = []


def _record(event, duration, **kwargs):
    for names in _OPEN_RECORDERS:
        names.append((event, kwargs.get("fun_name", "?")))


@functools.cache
def _listen():
    jax.monitoring.register_event_duration_secs_listener(_record)


@contextlib.contextmanager
def jax_events():
    """Every `jax.monitoring` duration event inside the block, as `(event, fun_name)` pairs
    (traces, lowerings, backend compilations, cache reads)."""
    _listen()
    names = []
    _OPEN_RECORDERS.append(names)
    try:
        yield names
    finally:
        _OPEN_RECORDERS.remove(names)


def padded(gait):
    """`gait` with its harmonics padded to `HARMONICS` (unchanged if it has more)."""
    return gait.with_harmonics(max(HARMONICS, gait.harmonics))


def random_gait(rng, harmonics=2, amplitude=0.15, mean=(1.0, 1.0, 1.0), radius=0.1, margin=0.05):
    """A random valid gait with peak relative side amplitude `amplitude` (rejection sampling)."""
    mean = np.asarray(mean, float)
    robot = tj.Robot(radius, "rpy")
    for _ in range(1000):
        c = rng.normal(size=(3, harmonics))
        s = rng.normal(size=(3, harmonics))
        g = tj.Gait(mean, c, s).with_amplitude(amplitude)
        try:
            tj.validate(g, robot, triangle_margin=margin)
            return g
        except ValueError:
            continue
    raise RuntimeError("no valid random gait found")


def near_limit_gaits(radius=0.1):
    """Three gaits whose side `k` comes down to `2R (1 + gap)` (near contact) and four whose
    `k + l - m` comes down to `margin` (near a degenerate triangle; the last is 1.2 times
    the least margin `trijax.validate` accepts, 0.001 of the mean perimeter 3.4), padded to
    the suite's harmonics."""
    margins = (0.1, 0.03, 0.01, 0.0042)
    cos, sin = np.zeros((3 + len(margins), 3, 2)), np.zeros((3 + len(margins), 3, 2))
    mean = np.ones((3 + len(margins), 3))
    for i, gap in enumerate((0.1, 0.02, 0.005)):
        cos[i, 0, 0] = 1 - 2 * radius * (1 + gap)
        sin[i, 1, 0] = sin[i, 2, 1] = 0.05
    for i, margin in enumerate(margins, start=3):
        mean[i, 2] = 1.4
        cos[i, 2, 0] = 0.6 - margin
        sin[i, 0, 1], sin[i, 1, 1] = 0.02, -0.01
    return tj.Gait(mean, cos, sin).with_harmonics(HARMONICS)


def rel(a, b):
    """Relative error `|a - b| / |b|` (Euclidean norms)."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(np.asarray(b)))


def check_directional_derivatives(f, args, h=1e-6, seed=2):
    """`jax.grad` of `f` along random directions against central differences."""
    rng = np.random.default_rng(seed)
    grads = jax.jit(jax.grad(f, argnums=tuple(range(len(args)))))(*args)  # one program: compiles faster than eager
    for i, (arg, gr) in enumerate(zip(args, grads)):
        d = jnp.asarray(rng.normal(size=np.shape(arg)))
        plus, minus = list(args), list(args)
        plus[i], minus[i] = arg + h * d, arg - h * d
        fd = (f(*plus) - f(*minus)) / (2 * h)
        np.testing.assert_allclose(jnp.sum(gr * d), fd, rtol=1e-6)
        assert abs(float(jnp.sum(gr * d))) > 0


# The batch of tests/core/test_integrate_batch.py and its configuration, shared with
# tests/core/test_integrate.py so that the vmapped integrator compiles once.
BATCH_PERIODS, BATCH_SAMPLES = 2, 4


@functools.lru_cache(maxsize=None)
def batch_gaits():
    """Four random two-harmonic gaits of amplitudes 0.1 to 0.25, stacked."""
    rng = np.random.default_rng(17)
    return tj.stack_gaits([random_gait(rng, harmonics=2, amplitude=a) for a in (0.1, 0.2, 0.15, 0.25)])


def vmapped_simulate(gaits, robot):
    """`jax.vmap` of `tj.simulate` over `gaits` in the shared batch configuration."""
    return jax.vmap(lambda g: tj.simulate(g, robot, BATCH_PERIODS, samples_per_period=BATCH_SAMPLES))(gaits)


def random_shapes(rng, n, radius):
    """`n` random triangles, sides in `[0.5, 1.5]`, spheres apart by more than `0.5 R`."""
    out = []
    while len(out) < n:
        s = rng.uniform(0.5, 1.5, 3)
        if 2 * s.max() < s.sum() - 0.1 and s.min() > 2.5 * radius:
            out.append(s)
    return jnp.asarray(np.array(out))


def dense_reference(sides, rates, radius, model):
    """Twist, forces and sphere velocities by the textbook route: the 6x6 resistance
    matrix, the 3x3 rigid-body system, numpy. Sides and rates `(..., 3)`: a batch is one
    call."""
    rho, rdot = (np.asarray(x) for x in body_positions_and_velocities(sides, rates))
    res = np.asarray(tj.resistance_matrix(jnp.asarray(rho), tj.Robot(radius, model)))
    batch = rho.shape[:-2]
    k = np.zeros(batch + (6, 3))
    k[..., 0::2, 0] = 1
    k[..., 1::2, 1] = 1
    k[..., 0::2, 2] = -rho[..., 1]
    k[..., 1::2, 2] = rho[..., 0]
    kt = np.swapaxes(k, -1, -2)
    u0 = rdot.reshape(batch + (6, 1))
    xi = -np.linalg.solve(kt @ res @ k, kt @ res @ u0)
    u = k @ xi + u0
    return xi[..., 0], -(res @ u).reshape(batch + (3, 2)), u.reshape(batch + (3, 2))


def cli_exit_code(argv):
    """`trijax._app._cli.main(argv)` in this process: its exit code, argparse's own errors
    (a `SystemExit`) included."""
    from trijax._app._cli import main

    try:
        return main(argv)
    except SystemExit as e:
        return e.code
