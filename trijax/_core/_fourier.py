"""Trigonometric polynomials: the one place where a gait's Fourier sums are evaluated.

A side of a gait, and every constraint on the shape, is a real trigonometric polynomial of
the fast time `tau` (the seed's eq. constraints, `eps * tilde` folded in):

    p(tau) = c_0 + sum_{n=1..H} a_n cos(n tau) + b_n sin(n tau),
    p'(tau) = sum_n n (b_n cos(n tau) - a_n sin(n tau)).

Coefficients are stored with the harmonic axis last (`cos`, `sin` of shape `(..., H)`).

**Certified bounds.** With the harmonic amplitudes `|p_n| = sqrt(a_n^2 + b_n^2)`,
`|p''| <= M2 = sum_n n^2 |p_n|`, and between two grid points `h` apart `p` stays within
`h^2 M2 / 8` of the chord (the error of linear interpolation). So

- `grid min - h^2 M2 / 8 >= t` proves `p >= t` for every `tau` (`certified_minimum`);
- `grid max |p| + h^2 M2 / 8` bounds `max |p|` from above (`peak_bound`);
- without a grid, `|p - c_0| <= B = sum_n |p_n|`, so `c_0 - B >= t` proves `p >= t`
  (`certified_by_amplitude`): no evaluation at all for a gait whose oscillation is small against
  its margin, as most are.

Functions here take an array namespace `xp` where they serve both the host (numpy, for
validation) and traced code (jax.numpy, for the optimiser's parametrisation).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._precision import on_host, xp_of

# Certification refines the grid by doubling up to this many points; a minimum within
# about h^2 M2 / 8 ~ 1e-8 of its threshold stays uncertified (and is refused).
MAX_NODES = 1 << 16


def harmonics_range(harmonics: int, xp=np):
    return xp.arange(1, harmonics + 1, dtype=xp.float64)


@functools.lru_cache(maxsize=64)
def grid(harmonics: int, nodes: int):
    """`(tau, cos(n tau), sin(n tau))` on `nodes` equispaced points (numpy constants),
    the basis arrays of shape `(nodes, H)`."""
    tau = 2.0 * np.pi * np.arange(nodes) / nodes
    arg = np.outer(tau, np.arange(1, harmonics + 1))
    return tau, np.cos(arg), np.sin(arg)


def on_grid(const, cos, sin, nodes: int, *, summed: bool = False):
    """`p` on the `nodes` points of `grid`: shape `(..., nodes)` for `const` `(...)` (or a
    scalar) and `cos`/`sin` `(..., H)`. numpy in, numpy out; jax arrays (traced or not) in,
    jax arrays out.

    The values are matrix products of the basis. `summed=True` (jax) writes the sum over the
    harmonics out instead, so that a reduction over the grid fuses with it into one kernel:
    the faster form for a few hundred gaits at a time (`is_valid`'s chunks), the slower for
    a large batch at once, whose fused reduction XLA hands to a library kernel (README,
    "Sampling and masks")."""
    _, c, s = grid(cos.shape[-1], nodes)
    if not summed:
        if isinstance(cos, np.ndarray) and cos.ndim > 2:  # one 2-D product: numpy's stacked ones are slower
            h = cos.shape[-1]
            waves = (cos.reshape(-1, h) @ c.T + np.asarray(sin).reshape(-1, h) @ s.T).reshape(cos.shape[:-1] + (nodes,))
        else:
            waves = cos @ c.T + sin @ s.T
        return const[..., None] + waves if np.ndim(const) else const + waves
    out = (const[..., None] if jnp.ndim(const) else const) + np.zeros(nodes)
    for h in range(cos.shape[-1]):
        out = out + cos[..., h, None] * c[:, h] + sin[..., h, None] * s[:, h]
    return out


def basis(tau, harmonics: int):
    """`cos(n tau)`, `sin(n tau)` for `n = 1..H`: arrays of shape `tau.shape + (H,)`."""
    tau = jnp.asarray(tau, dtype=jnp.float64)
    arg = tau[..., None] * harmonics_range(harmonics, jnp)
    return jnp.cos(arg), jnp.sin(arg)


def values(const, cos, sin, tau):
    """`p(tau)` for coefficients `const` `(...)`, `cos`/`sin` `(..., H)` at times `tau` `(N,)`:
    shape `(..., N)`."""
    c, s = basis(tau, cos.shape[-1])
    return const[..., None] + jnp.einsum("nh,...h->...n", c, cos) + jnp.einsum("nh,...h->...n", s, sin)


def derivatives(cos, sin, tau):
    """`p'(tau)`: shape `(..., N)`."""
    c, s = basis(tau, cos.shape[-1])
    n = harmonics_range(cos.shape[-1], jnp)
    return jnp.einsum("nh,...h->...n", c * n, sin) - jnp.einsum("nh,...h->...n", s * n, cos)


@functools.partial(jax.custom_jvp, nondiff_argnums=(3,))
def at_nodes(mean, cos, sin, nodes: int):
    """Sides and side rates of a gait (`mean` `(..., 3)`, `cos`/`sin` `(..., 3, H)`) at `nodes`
    equispaced times: two 3-tuples of `(..., N)` arrays (the *component layout*).

    The harmonic sum is written out (H terms, the basis a compile-time constant) rather than
    a matrix product: with the node axis last it fuses with the constraint solve into one
    elementwise kernel. Its derivative (`_at_nodes_jvp`, the same linear map) is written as
    matrix products instead, so that reverse mode's transpose, the sums over the nodes
    `a_bar_n = sum_k s_bar(tau_k) cos(n tau_k) + ...`, is two matrix products per side (its
    cotangent and its rate's) rather than reductions along the node axis.
    """
    _, cb, sb = grid(cos.shape[-1], nodes)
    sides, rates = [], []
    for i in range(3):
        s = mean[..., i, None] + np.zeros(nodes)
        r = jnp.zeros_like(s)
        for h in range(cos.shape[-1]):
            a, b = cos[..., i, h, None], sin[..., i, h, None]
            s = s + a * cb[:, h] + b * sb[:, h]
            r = r + (h + 1) * (b * cb[:, h] - a * sb[:, h])
        sides.append(s)
        rates.append(r)
    return tuple(sides), tuple(rates)


@functools.lru_cache(maxsize=64)
def _node_matrices(harmonics: int, nodes: int):
    """`([cos(n tau_k); sin(n tau_k)], [-n sin(n tau_k); n cos(n tau_k)])`, `(2H, N)` each: a
    side is `[a, b] @ S`, its rate `[a, b] @ R`."""
    _, cb, sb = grid(harmonics, nodes)
    n = harmonics_range(harmonics)[:, None]
    return np.concatenate([cb.T, sb.T]), np.concatenate([-(n * sb.T), n * cb.T])


@at_nodes.defjvp
def _at_nodes_jvp(nodes, primals, tangents):
    mean, cos, sin = primals
    dmean, dcos, dsin = tangents
    out = at_nodes(mean, cos, sin, nodes)
    side, rate = _node_matrices(cos.shape[-1], nodes)
    # Two products per side, of its `2H` coefficients: their transposes read each side's and
    # rate's cotangent once. Stacking the six node-sized tangents into one product instead
    # made XLA fuse the stacking of their cotangents with the twist adjoint that produces
    # them, recomputing that adjoint for every element (README, "Where the time goes").
    ab = [jnp.concatenate([dcos[..., i, :], dsin[..., i, :]], axis=-1) for i in range(3)]
    ds = tuple(dmean[..., i, None] + ab[i] @ side for i in range(3))
    dr = tuple(ab[i] @ rate for i in range(3))
    return out, (ds, dr)


def at_time(mean, cos, sin, tau):
    """Sides and side rates at one time `tau` for coefficients laid out *batch last*
    (`mean` `(3, ...)`, `cos`/`sin` `(3, H, ...)`): two 3-tuples of `(...)` arrays.

    The layout of the batched integrator: `cos(n tau)` is evaluated once for the whole batch
    and the batch is the fast axis of every product."""
    harmonics = cos.shape[1]
    n = harmonics_range(harmonics, jnp)
    c, s = jnp.cos(n * tau), jnp.sin(n * tau)
    sides, rates = [], []
    for i in range(3):
        side, rate = mean[i], jnp.zeros_like(mean[i])
        for h in range(harmonics):
            side = side + cos[i, h] * c[h] + sin[i, h] * s[h]
            rate = rate + n[h] * (sin[i, h] * c[h] - cos[i, h] * s[h])
        sides.append(side)
        rates.append(rate)
    return tuple(sides), tuple(rates)


def curvature_bound(cos, sin, xp=np):
    """`M2 = sum_n n^2 |p_n| >= max |p''|` (last axis: harmonics)."""
    n = harmonics_range(cos.shape[-1], xp)
    # The tiny offset keeps the square root differentiable at zero amplitude.
    return xp.sum(n**2 * xp.sqrt(cos * cos + sin * sin + 1e-300), axis=-1)


def interpolation_slack(cos, sin, nodes: int, xp=np):
    """`h^2 M2 / 8` for a grid of `nodes` points: how far `p` may dip between grid points."""
    return (2.0 * np.pi / nodes) ** 2 * curvature_bound(cos, sin, xp) / 8.0


def amplitude_bound(cos, sin, xp=np):
    """`B = sum_n |p_n| >= max_tau |p(tau) - c_0|` (last axis: harmonics). The sum is
    written out: XLA's CPU code reduces a short last axis several times slower than it adds
    its slices (`benchmarks/bench_surrogate.py`), and so does numpy (`validate`'s profile)."""
    size = xp.hypot if xp is not np else (lambda c, s: np.sqrt(c * c + s * s))  # numpy's hypot is slower
    return sum(size(cos[..., h], sin[..., h]) for h in range(cos.shape[-1]))


def certified_by_amplitude(const, cos, sin, threshold=0.0, xp=np):
    """True where `const - amplitude_bound >= threshold` proves `p >= threshold` for every
    `tau` (`const` `(...)`, `cos`/`sin` `(..., H)`); False proves nothing. The bound is asked
    to hold by `1e-12` of the polynomial's scale more, against its own rounding."""
    bound = amplitude_bound(cos, sin, xp)
    return const - bound - threshold >= 1e-12 * (xp.abs(const) + bound + xp.abs(threshold))


def peak_bound(cos, sin, nodes: int, xp=np):
    """Certified upper bound of `max_tau |sum_n a_n cos(n tau) + b_n sin(n tau)|`: the grid
    maximum plus `interpolation_slack` (last axis harmonics)."""
    return xp.max(xp.abs(on_grid(0.0, cos, sin, nodes)), axis=-1) + interpolation_slack(cos, sin, nodes, xp)


def peak(cos, sin, samples: int = 4096, xp=np):
    """Sampled `max_tau |sum_n a_n cos(n tau) + b_n sin(n tau)|` on `samples` points; below
    the true peak by at most `interpolation_slack(samples)`."""
    return xp.max(xp.abs(on_grid(0.0, cos, sin, samples)), axis=-1)


def certified_minimum(const, cos, sin, threshold=0.0, start_nodes=None, first=None):
    """Certify `p(tau) >= threshold` for every `tau` (module docstring), on the host.

    Arrays `const` `(B,)`, `cos`/`sin` `(B, H)`. Returns `(ok, grid_min, argmin_tau)`: `ok` is
    False where a grid point violates the bound, or where the bound could not be certified
    at `MAX_NODES` points (a minimum within ~1e-8 of the threshold). `first`: `p` on the
    starting grid, `(B, start_nodes)`, where the caller has it already (`validate` derives
    the triangle inequalities' values from the sides' instead of evaluating them again).
    """
    const, cos, sin = (np.asarray(x, np.float64) for x in (const, cos, sin))
    b, h = cos.shape
    ok = np.zeros(b, dtype=bool)
    pending = np.ones(b, dtype=bool)
    gmin = np.full(b, np.inf)
    gtau = np.zeros(b)
    n = start_nodes or default_grid(h)
    start = n
    while pending.any() and n <= MAX_NODES:
        idx = np.nonzero(pending)[0]
        tau = grid(h, n)[0]
        if n == start and first is not None:
            vals = np.asarray(first, np.float64)[idx]
        else:
            vals = on_grid(const[idx], cos[idx], sin[idx], n)
        j = np.argmin(vals, axis=-1)
        mn = vals[np.arange(idx.size), j]
        gmin[idx], gtau[idx] = mn, tau[j]
        proven = mn - interpolation_slack(cos[idx], sin[idx], n) >= threshold
        violated = mn < threshold
        ok[idx[proven]] = True
        pending[idx[proven | violated]] = False
        n *= 2
    return ok, gmin, gtau


def default_grid(harmonics: int) -> int:
    """The starting grid of the certified checks: `max(256, 32 H)` points."""
    return int(max(256, 32 * harmonics))


def pad_harmonics(coefficients, harmonics: int):
    """Coefficients `(..., H)` padded with zeros to `harmonics >= H` harmonics."""
    extra = harmonics - coefficients.shape[-1]
    if extra < 0:
        raise ValueError(f"cannot pad {coefficients.shape[-1]} harmonics down to {harmonics}")
    if not extra and isinstance(coefficients, jax.Array):
        return coefficients
    pad = [(0, 0)] * (coefficients.ndim - 1) + [(0, extra)]
    return on_host(lambda a: xp_of(a).pad(a, pad), coefficients)


def signed_areas(cos, sin, pairs):
    """`W[..., j, i] = (1/2) sum_n n (a_jn b_in - b_jn a_in)` (`rate_averages`) for each
    `(j, i)` of `pairs`, a list of `(...)` arrays.

    The sum over the `H` harmonics is written out: an `einsum` over the short last axis is
    a reduction that XLA's CPU code ran several times slower than the same products in
    one elementwise kernel (`benchmarks/bench_surrogate.py`)."""
    out = []
    for j, i in pairs:
        total = 0.0
        for h in range(cos.shape[-1]):
            total = total + (h + 1) * (cos[..., j, h] * sin[..., i, h] - sin[..., j, h] * cos[..., i, h])
        out.append(0.5 * total)
    return out


@jax.jit  # one program where it is called eagerly (`trijax.averages`)
def rate_averages(cos, sin):
    """`W[..., j, i] = <p_j p_i'>` over a period for the rows `j, i` of `cos`/`sin`
    (`(..., R, H)`), from the coefficients alone: `W = (1/2) sum_n n (a_jn b_in - b_jn a_in)`.
    Antisymmetric (the entries above the diagonal by `signed_areas`, the others their
    negatives and zeros); the signed areas that drive net motion at second order."""
    rows = cos.shape[-2]
    pairs = [(j, i) for j in range(rows) for i in range(j + 1, rows)]
    upper = dict(zip(pairs, signed_areas(cos, sin, pairs)))
    zero = jnp.zeros(jnp.broadcast_shapes(cos.shape[:-2], sin.shape[:-2]), jnp.result_type(cos, sin))
    return jnp.stack([jnp.stack([upper[j, i] if j < i else (-upper[i, j] if j > i else zero)
                                 for i in range(rows)], axis=-1) for j in range(rows)], axis=-2)
