"""The per-period map: the rigid motion of the robot over one period of its gait.

The shape is prescribed, so the body twist `xi(tau) = (V(tau), Omega(tau))` is a known
`2*pi`-periodic function and the motion over a period is a quadrature, not an initial-value
problem (the seed's eqs. eqn-X-2, eqn-theta-2 average exactly this integrand). Write
`theta(tau) = Omega_bar tau + theta_p(tau)` with `theta_p` periodic and `theta_p(0) = 0`;
then the complex centroid velocity is

    dZ/dtau = exp(i theta) (V_x + i V_y) = exp(i Omega_bar tau) g(tau),   g periodic,

so `dtheta = 2 pi Omega_bar` and, with `g = sum_n g_n exp(i n tau)`,

    dZ = sum_n g_n I(Omega_bar + n),   I(a) = integral_0^{2 pi} exp(i a tau) dtau
                                            = 2 pi exp(i pi a) sinc(a).

Sampling the twist on `N` equispaced nodes, `theta_p` (spectral antiderivative) and `g_n`
(FFT) are exact for band-limited integrands; the only error is aliasing of an analytic
periodic function, so the map converges spectrally in `N`. The difference to the result on
every other node (`N/2`) is a free and conservative error estimate (`net_motion_and_error`).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from equinox.internal import unvmap_any

from .. import _checks as checks
from .._compile import QUICK_CPU_COMPILE, SERIAL_CPU, on_default_device, stored_jit
from . import _fourier
from ._gait import Gait
from ._robot import Robot
from ._se2 import MeanMotion, mean_motion_from_net
from ._streams import parts_for, split_rows
from ._sharding import flatten_batch, local_part, over_batch, pad_rows
from ._adjoint import twist_and_power
from ._linalg import reciprocal
from ._trig import cos_sin, sinc
from .._precision import require_float64, to_device
from .._typing import Array, Float, Motion
from ._guard import diagnose, guard, kernel_mode, mode_for, raise_invalid
from ._validate import is_traced, validate as validate_gait


def default_nodes(harmonics: int) -> int:
    """Default number of quadrature nodes for a gait with `harmonics` harmonics: `32 (H + 1)`,
    at least 64.

    From the convergence study (`benchmarks/quadrature_convergence.py`, README): this reaches
    1e-9 relative accuracy (translation and rotation each) for gaits up to 8 harmonics with
    side amplitudes up to 20% of the mean side whose triangle inequalities keep a margin of
    5% of the mean perimeter, and for all but a few in a thousand at 40%; for those, and
    below that margin, `period_summary`'s refinement (`refine`) keeps 1e-9.
    """
    return int(max(64, 32 * (checks.integer("harmonics", harmonics) + 1)))


def check_nodes(nodes, harmonics: int) -> int:
    """The node count to use: `default_nodes(harmonics)` for `None`, else `nodes` if it is a
    multiple of 4 and at least 8 (the error estimate uses every other node, and the
    spectral quadrature wants an even count there too), and at most `MAX_NODES` (the map
    holds about 300 values per node and gait: `2**40` nodes was a `MemoryError`). The one
    rule for every caller."""
    if nodes is None:
        return default_nodes(harmonics)
    if (isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or nodes < 8 or nodes % 4
            or nodes > MAX_NODES):
        raise ValueError(f"nodes must be a multiple of 4, at least 8 and at most {MAX_NODES}, got {nodes!r}")
    return int(nodes)


# Far beyond any gait's need: the convergence study's references take 2048 nodes
# (`benchmarks/quadrature_convergence.py`).
MAX_NODES = 65536


@functools.lru_cache(maxsize=None)
def _antiderivative_multiplier(nodes: int) -> np.ndarray:
    """The spectral antiderivative's multiplier `1 / (i n)` on the FFT's frequencies, 0 for
    the mean and the Nyquist mode."""
    freq = np.fft.fftfreq(nodes, d=1.0 / nodes)
    keep = (freq != 0) & (freq != -(nodes // 2))
    return np.where(keep, 1.0 / (1j * np.where(keep, freq, 1.0)), 0.0)


@functools.lru_cache(maxsize=None)
def _antiderivative_matrix(nodes: int) -> np.ndarray:
    """Real `(N, N)` matrix `A` with `theta_rel = (Omega - Omega_bar) @ A`.

    `theta_rel` is the spectral antiderivative of the zero-mean samples (Nyquist mode
    dropped), shifted to vanish at the first node. Up to `MATRIX_NODES` a matrix product
    beats two FFTs: it is a single GEMM over the whole batch.
    """
    eye = np.eye(nodes)
    a = np.fft.ifft(np.fft.fft(eye, axis=-1) * _antiderivative_multiplier(nodes), axis=-1).real  # row i: e_i
    return a - a[:, :1]


# Up to this many nodes the antiderivative is a matrix product; above it, two FFTs (the
# matrix, `N^2` numbers, is a constant of the program: 8 MB at 1024 nodes).
MATRIX_NODES = 512


def _antiderivative(x):
    """`theta_rel` of zero-mean samples `x` `(..., N)` (`_antiderivative_matrix`)."""
    n_nodes = x.shape[-1]
    if n_nodes <= MATRIX_NODES:
        return x @ _antiderivative_matrix(n_nodes)
    a = jnp.fft.ifft(jnp.fft.fft(x, axis=-1) * _antiderivative_multiplier(n_nodes), axis=-1).real
    return a - a[..., :1]


def motion_from_twist(vx, vy, omega) -> Motion:
    """The exact rigid motion over a period from the twist on `N` equispaced nodes (even `N`)."""
    return _motion_and_mean_angle(vx, vy, omega)[0]


def _motion_and_mean_angle(vx, vy, omega):
    """`(motion, mean_angle)`: the per-period map and `<theta(tau) - Omega_bar tau>`.

    `vx`, `vy`, `omega` have shape `(..., N)`; the result `(..., 3)`. Writing
    `Omega_bar + n = delta + j` with `delta = Omega_bar - round(Omega_bar)` in `[-1/2, 1/2]`
    and integer `j`, `I(Omega_bar + n) = 2 pi exp(i pi delta) sinc(delta) * q_j` with
    `q_j = delta / (delta + j)` (`q_0 = 1`): one `sinc` per gait, and no division by zero for
    any mean rotation rate.
    """
    n_nodes = omega.shape[-1]
    freq = np.fft.fftfreq(n_nodes, d=1.0 / n_nodes)
    omega_bar = jnp.mean(omega, axis=-1, keepdims=True)
    theta = _antiderivative(omega - omega_bar)
    c, s = cos_sin(theta)  # vectorised; libm's cos and sin are scalar calls on the CPU
    g_hat = jnp.fft.fft((c * vx - s * vy) + 1j * (s * vx + c * vy), axis=-1) / n_nodes
    shift = jnp.round(omega_bar)
    delta = omega_bar - shift
    factor = 2.0 * jnp.pi * jnp.exp(1j * jnp.pi * delta) * sinc(delta)

    def q(n):
        j = n + shift
        resonant = j == 0
        return jnp.where(resonant, 1.0, delta * reciprocal(jnp.where(resonant, 1.0, delta + j)))

    # The Nyquist coefficient stands for the modes +N/2 and -N/2 equally.
    # (Its two quotients only for that one coefficient: divisions are slow.)
    half = n_nodes // 2
    weight = jnp.where(freq == -half, 0.5 * (q(-half) + q(half)), q(freq))
    dz = factor[..., 0] * jnp.sum(g_hat * weight, axis=-1)
    motion = jnp.stack([dz.real, dz.imag, 2.0 * jnp.pi * omega_bar[..., 0]], axis=-1)
    return motion, jnp.mean(theta, axis=-1)


@jax.jit  # one program where the property is read eagerly, not one per operation
def _rotated_back(angle, v):
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * v[..., 0] + s * v[..., 1], c * v[..., 1] - s * v[..., 0]], axis=-1)


class PeriodSummary(eqx.Module):
    """Everything one quadrature of the per-period map gives (see `period_summary`)."""

    net: Motion  # (dX, dY, dtheta), starting frame
    mean_power: Float[Array, "..."]  # <P> over the period, units 6 pi eta R L^2 omega^2
    mean_angle: Float[Array, "..."]  # <theta(tau) - Omega_bar tau>: the seed's mean axis at tau = 0
    error: Motion  # |net(N) - net(N/2)| componentwise: a conservative error estimate
    mean: MeanMotion  # exact mean twist, circle

    @property
    def velocity_mean_axes(self) -> Float[Array, "... 2"]:
        """Mean velocity in the seed's mean body axes (`a^`, `a^'` at `theta_bar`), the
        frame of its eq. (eqn-X-theta): the body-frame mean velocity rotated by
        `-mean_angle`."""
        return _rotated_back(self.mean_angle, self.mean.velocity)

    @property
    def speed_per_power(self) -> Float[Array, "..."]:
        """Scale-free efficiency `|V_bar| / <P>` (seed units; see README)."""
        return self.mean.speed / self.mean_power


# Refinement of the default quadrature (`period_summary`): where the estimate of the
# translation exceeds `REFINE_RTOL` of the translation, or that of the rotation `REFINE_RTOL`
# of the rotation (each also above `REFINE_ATOL`, for a component that barely moves), the
# gait is evaluated again on `REFINE_FACTOR` times the nodes. Per component, because a gait
# that turns much more than it translates can have a translation error far above 1e-9 of
# the translation while its estimate is small beside the rotation. Both numbers are
# empirical (README, "Per-period map"): on 2000 random valid gaits per cell at amplitude 0.4,
# H = 1, 2, 3, 5, 8, RPY and oseen-linear, no unrefined gait was off by more than 1.4e-10
# (up to 2.1e-9 with 1e-6); near degenerate triangles estimates from 4e-3 came with errors
# from 8.7e-6, and 8 times the default reaches 3.4e-12 at 1.2 times the least margin
# `trijax.validate` accepts.
REFINE_RTOL = 3e-7
REFINE_ATOL = 1e-13
REFINE_FACTOR = 8


def _quadrature(gait: Gait, robot: Robot, nodes: int):
    """`(net, mean_power, mean_angle, error)` of one gait on `nodes` nodes, and its sides
    there."""
    sides, rates = _fourier.at_nodes(gait.mean, gait.cos, gait.sin, nodes)
    *twist, power = twist_and_power(sides, rates, robot)
    net, angle = _motion_and_mean_angle(*twist)
    coarse = motion_from_twist(*(x[..., ::2] for x in twist))
    return (net, jnp.mean(power, axis=-1), angle, jnp.abs(net - coarse)), sides


def needs_more_nodes(net, error, xp=jnp):
    """Per gait: is the estimate `|net(N) - net(N/2)|` of the translation `(dX, dY)` above
    `REFINE_RTOL` of `|(dX, dY)|`, or that of the rotation above `REFINE_RTOL` of
    `|dtheta|`, each also above `REFINE_ATOL`? (`xp=np` on the host.)"""
    if xp is jnp:
        net, error = jax.lax.stop_gradient((net, error))
    translation = xp.hypot(net[..., 0], net[..., 1])
    off = xp.hypot(error[..., 0], error[..., 1]) > xp.maximum(REFINE_RTOL * translation, REFINE_ATOL)
    return off | (error[..., 2] > xp.maximum(REFINE_RTOL * xp.abs(net[..., 2]), REFINE_ATOL))


def _one_period(gait: Gait, robot: Robot, nodes: int):
    """The per-period quantities of one gait, `(net, mean_power, mean_angle, error)`, and
    its run-time `Diagnosis` (`_guard`: the sides at the nodes and a finite result). With
    refinement, `_rows_period(..., refine=True)` takes its place."""
    out, sides = _quadrature(gait, robot, nodes)
    return out, diagnose(gait, sides, robot, result=(out[0],))


def _rows_period(gaits: Gait, robot: Robot, nodes: int, refine: bool = False):
    """`_one_period` of the rows of a chunk (leading axis): the quadrature on the whole
    chunk at once (its arithmetic broadcasts over leading axes), the diagnosis per row.
    Traced for the chunk rather than under `vmap` of one gait: less to trace, the same
    numbers (`benchmarks/HISTORY.md`).

    With `refine`, the rows that `needs_more_nodes` flags are evaluated again on
    `REFINE_FACTOR * nodes` nodes (`_refine_flagged`). A single gait is a chunk of one;
    under a caller's `vmap` of single gaits the refinement's `lax.cond` is taken for the
    whole vmapped batch when one of them is flagged (a `cond` on a per-gait predicate would
    compute both branches for every gait)."""
    out, sides = _quadrature(gaits, robot, nodes)
    if refine:
        out = _refine_flagged(gaits, robot, nodes, out)
    return out, jax.vmap(lambda g, s, n: diagnose(g, s, robot, result=(n,)))(gaits, sides, out[0])


REFINE_ROWS = 32  # flagged gaits of a chunk evaluated again at a time (`_refine_flagged`)


def _refine_flagged(gaits: Gait, robot: Robot, nodes: int, out):
    """`out` (the quadrature of the rows of `gaits` on `nodes` nodes) with the rows that
    `needs_more_nodes` flags replaced by their quadrature on `REFINE_FACTOR * nodes` nodes.

    The flagged rows are gathered `REFINE_ROWS` at a time (rounds of a `lax.scan`, each
    skipped by a `lax.cond` once no flagged row is left), evaluated, and scattered back, so
    that a chunk with a few flagged gaits pays for those few, not for the whole chunk on the
    finer nodes. The rows that are not flagged keep their values."""
    flags = needs_more_nodes(out[0], out[3])
    rows = flags.shape[0]
    per = min(rows, REFINE_ROWS)
    rounds = -(-rows // per)
    order = jnp.nonzero(flags, size=rounds * per, fill_value=rows)[0]  # flagged rows first, then out of range
    count = jnp.sum(flags)
    finer = lambda g: _quadrature(g, robot, REFINE_FACTOR * nodes)[0]  # noqa: E731

    def one_round(out, start):
        idx = jax.lax.dynamic_slice(order, (start,), (per,))

        def refine(out):
            fine = finer(jax.tree_util.tree_map(lambda x: jnp.take(x, idx, axis=0, mode="clip"), gaits))
            return jax.tree_util.tree_map(lambda o, f: o.at[idx].set(f, mode="drop"), out, fine)

        return jax.lax.cond(unvmap_any(start < count), refine, lambda o: o, out), None

    # Checkpointed rounds: reverse mode stores each round's inputs, not the finer
    # quadrature's intermediates for every round (written as zeros where it was skipped).
    out, _ = jax.lax.scan(jax.checkpoint(one_round), out, jnp.arange(rounds) * per)
    return out


def _summary(gait: Gait, robot: Robot, nodes: int, mode: str, refine: bool = False):
    """The one per-period kernel: the full `PeriodSummary` of a (batched) gait, every
    output guarded (`_guard.guard`: `mode` `"raise"` or `"nan"`), and the
    per-gait `Diagnosis`. Callers that need only some fields select them inside their
    `jit`, and XLA drops the rest; the guard's checked scalar stays in every field."""
    if refine:
        rows = functools.partial(_rows_period, robot=robot, nodes=nodes, refine=True)
        one = lambda g: jax.tree_util.tree_map(lambda x: x[0], rows(jax.tree_util.tree_map(lambda x: x[None], g)))  # noqa: E731
    else:
        rows = functools.partial(_rows_period, robot=robot, nodes=nodes)
        one = functools.partial(_one_period, robot=robot, nodes=nodes)
    (net, power, angle, error), diag = _over_batch(one, gait, rows)
    net, power, angle, error = guard((net, power, angle, error), diag, mode, robot.radius, nodes)
    summary = PeriodSummary(net=net, mean_power=power, mean_angle=angle, error=error, mean=mean_motion_from_net(net))
    return summary, diag


CHUNK = 256


def _over_batch(fn, gait: Gait, rows=None):
    """Apply a per-gait `fn` over the batch axes of `gait`, at most `CHUNK` gaits at a time.

    Each chunk is evaluated whole (`rows`, or `jax.vmap(fn)`) and the chunks are looped over
    (`lax.map`): the intermediates of one chunk (about 30 arrays of `CHUNK x N`) stay in
    cache, which is faster on the CPU than one vmap over a large batch (`benchmarks/`).

    Under reverse-mode differentiation each chunk is rematerialised (`jax.checkpoint`): the
    backward pass recomputes the chunk's forward pass rather than reading back residuals
    stored for the whole batch (about 300 arrays of `N` values per gait), so the gradient
    also stays in cache and its memory is `O(CHUNK N)` instead of `O(batch N)`. A batch of
    one chunk is evaluated alone and keeps its residuals, which are bounded by the chunk
    already: its gradient skips the recomputation (`benchmarks/bench_gradient.py`, batch
    256). The forward pass is unchanged.

    With several devices the flattened batch is split over them first (`_sharding`); each
    device loops over the chunks of its own slice. `rows`, if given, evaluates a whole chunk
    in place of `jax.vmap(fn)` (`_rows_period`); `fn` is then used for a
    single gait (no batch axes).
    """
    return over_batch(fn, gait, gait.batch_shape, CHUNK, remat=True, split=True, rows=rows)


def _all(s: PeriodSummary):
    return s


def _net(s: PeriodSummary):
    return s.net


def _net_and_error(s: PeriodSummary):
    return s.net, s.error


def _mean(s: PeriodSummary):
    return s.mean


def _evaluate_summary(gait: Gait, robot: Robot, nodes: int, mode: str, select, refine: bool = False):
    summary, diag = _summary(gait, robot, nodes, mode, refine)
    return select(summary), diag


_STATICS = ("nodes", "mode", "select", "refine")
_evaluate = stored_jit(_evaluate_summary, static_argnames=_STATICS)
# The same program for eager calls of fewer than `CHUNK` rows (a single gait, a report's
# certification): compiling is then most of its cost, so it is compiled quickly
# (trijax/_compile.py); its numbers differ from `_evaluate`'s by rounding.
_evaluate_few = stored_jit(_evaluate_summary, static_argnames=_STATICS, cpu_options=QUICK_CPU_COMPILE)


# The same program for the parts of a large eager batch, one per host thread (`_streams`).
_evaluate_serial = stored_jit(_evaluate_summary, static_argnames=_STATICS, cpu_options=SERIAL_CPU)


def _eager_kernel(rows: int):
    """The compiled kernel for an eager call of `rows` rows (1 for a single gait)."""
    return _evaluate_few if rows < CHUNK else _evaluate


def _run(gait: Gait, robot: Robot, nodes, check: bool, validate: bool, select, refine):
    """The public entry points' one path: validation, the kernel (refined where its
    estimate asks for it), the run-time guard."""
    traced = is_traced(gait, robot)
    refine = checks.flag("refine", refine, optional=True)
    refine = (nodes is None and not traced) if refine is None else refine
    eager = not traced and jax.process_count() == 1
    nodes = _prepare(gait, robot, nodes)
    certify = checks.flag("validate", validate) and not traced
    mode = mode_for(check, gait, robot)
    kernel = kernel_mode(mode)
    if certify and not eager:
        validate_gait(local_part(gait), robot)  # under jax.distributed: this process's gaits
    if eager:
        # The kernel dispatched first and the gaits certified on the host while it runs
        # (JAX returns before the program finishes): an invalid gait raises the certified
        # validation's error before any result is read. The kernel's own guard makes it
        # safe to run on any gait.
        pending = _eager(gait, robot, nodes, kernel, _all if refine else select)
        if certify:
            validate_gait(gait, robot)
        pending = pending()  # the result (the parts of a batch split over host threads waited for)
    if refine and eager:
        # Concrete gaits are refined row by row on the host: the finer program is compiled
        # only when some gait needs it, and only those gaits pay for it. The whole summary
        # (one program for every entry point: the estimate is most of what `select` drops).
        summary, diag = _refine_rows(gait, robot, nodes, kernel, *pending)
        out = select(summary)
    elif eager:
        out, diag = pending  # `refine` is false here
    else:
        out, diag = _evaluate(gait, robot, nodes, kernel, select, refine)
    if mode == "flag":
        raise_invalid(local_part(gait), robot, jax.tree_util.tree_map(local_part, diag), nodes)
    return out


def bucket(size: int) -> int:
    """The rows an eager batch of `size` gaits is evaluated as (`_eager`): the next power of
    two up to `CHUNK`, so that batches of nearby sizes share one compiled program (at most
    9), for at most twice the work where compiling a program dwarfs running it. Larger
    batches keep their size: there the run time counts, and chunks padded to round sizes
    ran slower per gait (README, "Many gaits")."""
    return 1 << max(size - 1, 0).bit_length() if size <= CHUNK else size


def _eager(gait: Gait, robot: Robot, nodes: int, mode: str, select):
    """`_evaluate` of a concrete batch, flattened and padded to `bucket(size)` rows with
    copies of its last gait (valid wherever the batch is: the guard's verdict on the real
    rows is unchanged), on the host, so that no eager array operation compiles either; the
    padding is dropped from every output. Batches of a bucket's size, and batches placed
    anywhere but on the default device alone, are evaluated as they are (and where they are).
    A batch large enough to split over host threads (`_streams.parts_for`) is. Returns a
    function that returns the result (dispatched, not waited for: the caller validates
    meanwhile)."""
    batch = gait.batch_shape
    size = int(np.prod(batch)) if batch else 0
    placed = all(on_default_device(x) for x in jax.tree_util.tree_leaves(gait))
    parts = parts_for(size) if placed and size > CHUNK else 1
    if parts > 1:  # one part per host thread (`_streams`), the same numbers
        flat = flatten_batch(jax.tree_util.tree_map(np.asarray, gait), len(batch))
        finish = split_rows(_evaluate_serial, flat, robot, nodes, mode, select, parts=parts, wait=False)
        return lambda: jax.tree_util.tree_map(lambda y: to_device(y.reshape(batch + y.shape[1:])), finish())
    if not batch or bucket(size) == size or not placed:
        out = _eager_kernel(max(size, 1))(gait, robot, nodes, mode, select)
        return lambda: out
    flat = flatten_batch(jax.tree_util.tree_map(np.asarray, gait), len(batch))
    out = _eager_kernel(bucket(size))(pad_rows(flat, bucket(size)), robot, nodes, mode, select)
    out = jax.tree_util.tree_map(lambda y: to_device(np.asarray(y)[:size].reshape(batch + y.shape[1:])), out)
    return lambda: out


def _refine_rows(gait: Gait, robot: Robot, nodes: int, mode: str, summary: PeriodSummary, diag):
    """`summary` and `diag`, with the rows that `needs_more_nodes` evaluated again on
    `REFINE_FACTOR * nodes` nodes (those rows padded to a power of two, so that few
    programs are compiled)."""
    flagged = needs_more_nodes(np.asarray(summary.net), np.asarray(summary.error), xp=np)
    if not flagged.any():
        return summary, diag
    finer = REFINE_FACTOR * nodes
    batch = gait.batch_shape
    if not batch:
        return _eager_kernel(1)(gait, robot, finer, mode, _all)
    rows = np.flatnonzero(flagged.reshape(-1))
    padded = np.concatenate([rows, np.full((1 << (len(rows) - 1).bit_length()) - len(rows), rows[-1])])
    # Rows gathered and put back on the host: eager indexing compiles a program per shape.
    sub = jax.tree_util.tree_map(lambda x: to_device(np.asarray(x)[padded]),
                                 flatten_batch(jax.tree_util.tree_map(np.asarray, gait), len(batch)))
    fine = _eager_kernel(len(padded))(sub, robot, finer, mode, _all)

    def put(x, y):
        flat = np.array(x).reshape((-1,) + x.shape[len(batch):])
        flat[rows] = np.asarray(y)[: len(rows)]
        return jax.device_put(flat.reshape(x.shape), x.sharding) if x.committed else to_device(flat.reshape(x.shape))

    return jax.tree_util.tree_map(put, (summary, diag), fine)


def _prepare(gait: Gait, robot: Robot, nodes) -> int:
    require_float64()  # x64 switched off after the gait was built would compute in float32
    if not isinstance(gait, Gait):
        raise ValueError(f"expected a trijax.Gait, got {type(gait).__name__}")
    if not isinstance(robot, Robot):
        raise ValueError(f"expected a trijax.Robot, got {type(robot).__name__}")
    return check_nodes(nodes, gait.harmonics)


def period_summary(
    gait: Gait, robot: Robot, *, nodes: int | None = None, check: bool = True, validate: bool = True,
    refine: bool | None = None,
) -> PeriodSummary:
    """Net motion, its error estimate, mean power `<P>`, the mean orientation and the exact
    mean motion of a gait, from one quadrature (module docstring).

    - `nodes`: quadrature nodes (a multiple of 4, default `default_nodes(H)`); the map
      converges spectrally in it, and `error = |net(N) - net(N/2)|` estimates its error
      conservatively.
    - `refine` (default: called eagerly without `nodes`): where `error` of the translation
      exceeds `REFINE_RTOL` (3e-7) of the translation, or that of the rotation the same
      fraction of the rotation (each also 1e-13), evaluate the gait again on
      `REFINE_FACTOR` (8) times the nodes; every field, `error` included, is then that
      evaluation's. Slow convergence comes near degenerate triangles, and at large
      amplitude in the translation of a gait that turns much more than it translates;
      refined, every gait measured (README, "Per-period map": random gaits up to
      amplitude 0.4, gaits near contact and down to 1.2 times the least triangle margin
      `trijax.validate` accepts) is accurate to 1e-9 in each component. Called eagerly,
      only those gaits are evaluated again, by a second program compiled when first
      needed. Under `jit`/`vmap`/`grad` refinement is not the default: the program would
      hold both node counts, about twice the compile time (forward and gradient), and the
      fixed default misses 1e-9 only in those cases, where its `error` says so.
      `refine=True` there evaluates again the flagged gaits of each chunk (`CHUNK` gaits),
      `REFINE_ROWS` at a time (`_refine_flagged`); under a caller's `vmap` of single gaits,
      the whole vmapped batch when one of them is flagged.
    - `validate`: called eagerly, certify the gait over the whole period
      (`trijax.validate`, a `ValueError` naming the problem) before any result is
      returned; on the host, while the compiled kernel runs. Traced values cannot be
      validated when tracing; `validate=False` skips it for gaits known to be valid.
    - `check`: the sides at the nodes and the result are checked at run time, and an invalid
      gait raises instead of returning numbers: called eagerly, a `ValueError` naming the
      gait's batch index (and, from `trijax.validate`, the side and the time); under
      `jit`/`vmap`/`grad`, `jax.errors.JaxRuntimeError` naming the row, the side and the
      time (a quadrature node), from every field (`_guard`). `check=False` instead gives
      NaN in every output of an invalid gait's row, for masked sweeps.

    Called eagerly on a batch of at least `2 * _streams.MIN_ROWS_PER_STREAM` gaits, the
    batch is split over one host thread per core (`_streams`; `TRIJAX_STREAMS=1` turns it
    off): the same numbers to rounding.
    """
    return _run(gait, robot, nodes, check, validate, _all, refine)


def net_motion(
    gait: Gait, robot: Robot, *, nodes: int | None = None, check: bool = True, validate: bool = True,
    refine: bool | None = None,
) -> Motion:
    """Rigid motion `(dX, dY, dtheta)` of the robot over one period of `gait`.

    The robot starts at `X = 0`, `theta = 0` at `tau = 0`; the result is in that starting
    frame (x-axis from the centroid to sphere 1 at `tau = 0`). Batched gaits give
    `(..., 3)`. `nodes`, `refine`, `validate`, `check` as for `period_summary`, of which
    this is the `net` field.
    """
    return _run(gait, robot, nodes, check, validate, _net, refine)


def net_motion_and_error(
    gait: Gait, robot: Robot, *, nodes: int | None = None, check: bool = True, validate: bool = True,
    refine: bool | None = None,
):
    """`(net_motion, error)` where `error = |net(N) - net(N/2)|` componentwise (`N` the
    nodes of the returned result: `REFINE_FACTOR` times more where it was refined).

    For a spectrally converging quadrature this bounds the error of the `N/2`-node result and
    therefore, very conservatively, of the returned `N`-node result.
    """
    return _run(gait, robot, nodes, check, validate, _net_and_error, refine)


def mean_motion(
    gait: Gait, robot: Robot, *, nodes: int | None = None, check: bool = True, validate: bool = True,
    refine: bool | None = None,
) -> MeanMotion:
    """Exact mean twist, circle centre and radius of `gait` (see `trijax.MeanMotion`);
    arguments as for `period_summary`."""
    return _run(gait, robot, nodes, check, validate, _mean, refine)
