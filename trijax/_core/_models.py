"""Hydrodynamic interaction of the three spheres (planar 6x6 mobility / resistance).

Units (`CONVENTIONS.md`): forces in `6 pi eta R L omega`, so an isolated sphere has unit
self-mobility. Every model here has pair blocks of the form

    B(r) = alpha(r) I + beta(r) r r^T / r^2

between two spheres at separation `r` (same unit as the radius `R`):

- `"stokes"`:       alpha = beta = 0;
- `"oseen"`:        alpha = beta = 3R/(4r)  (the point-force Oseen tensor);
- `"rpy"`:          alpha = 3R/(4r) (1 + 2R^2/(3r^2)), beta = 3R/(4r) (1 - 2R^2/r^2), r >= 2R;
- `"oseen-linear"`: the seed's eq. (forces-Stokes), `F_nu = -v_nu + delta Pi_nu` with
  `Pi_nu = sum_mu S^(nu mu) v_mu`, `S^(12) = (l^2 I + l l^T)/l^3`: here `B` is the
  off-diagonal part of a *resistance* `I - B`, not of a mobility (`delta S = 3R/(4r)(I + r r/r^2)`
  when lengths are in units of `L`).

For `"stokes"`, `"oseen"` and `"rpy"` the blocks build the mobility `M = I + B_offdiag`;
for `"oseen-linear"` they build the resistance `I - B_offdiag`.
"""

from __future__ import annotations

import jax.numpy as jnp

from .._typing import Array, Float, Positions

# The spheres joined by each side, in the order (k, l, m): k = x1 - x3, l = x2 - x1,
# m = x3 - x2 (tail, head).
SIDE_ENDS = ((2, 0), (0, 1), (1, 2))

RESISTANCE_MODELS = ("oseen-linear",)


def pair_coefficients(r, radius, model: str):
    """`(alpha, beta)` of the pair block at separation `r`."""
    if model == "stokes":
        z = jnp.zeros_like(r)
        return z, z
    g = 0.75 * radius / r
    if model in ("oseen", "oseen-linear"):
        return g, g
    if model == "rpy":
        q = (radius / r) ** 2
        return g * (1.0 + 2.0 * q / 3.0), g * (1.0 - 2.0 * q)
    raise ValueError(f"unknown hydrodynamic model {model!r}")


def interaction_matrix(positions: Positions, radius, model: str) -> Float[Array, "... 6 6"]:
    """Dense 6x6 matrix `I + B_offdiag` (the mobility), or `I - B_offdiag` for a resistance
    model. Ordering: `(x1, y1, x2, y2, x3, y3)`."""
    sign = -1.0 if model in RESISTANCE_MODELS else 1.0
    batch = positions.shape[:-2]
    out = jnp.broadcast_to(jnp.eye(6), batch + (6, 6))
    for a, b in SIDE_ENDS:
        d = positions[..., b, :] - positions[..., a, :]
        r = jnp.linalg.norm(d, axis=-1)
        alpha, beta = pair_coefficients(r, radius, model)
        e = d / r[..., None]
        blk = sign * (alpha[..., None, None] * jnp.eye(2) + beta[..., None, None] * e[..., :, None] * e[..., None, :])
        out = out.at[..., 2 * a : 2 * a + 2, 2 * b : 2 * b + 2].set(blk)
        out = out.at[..., 2 * b : 2 * b + 2, 2 * a : 2 * a + 2].set(blk)
    return out


def mobility_matrix(positions: Positions, radius, model: str) -> Float[Array, "... 6 6"]:
    """Planar 6x6 mobility `v = M f` (`f = -F`, the forces the spheres exert on the fluid)."""
    m = interaction_matrix(positions, radius, model)
    return jnp.linalg.inv(m) if model in RESISTANCE_MODELS else m


def resistance_matrix(positions: Positions, radius, model: str) -> Float[Array, "... 6 6"]:
    """Planar 6x6 resistance `F = -R v` (fluid forces on the spheres)."""
    m = interaction_matrix(positions, radius, model)
    return m if model in RESISTANCE_MODELS else jnp.linalg.inv(m)
