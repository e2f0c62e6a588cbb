"""Hydrodynamic models of the three spheres: one class per model.

Units (`CONVENTIONS.md`): forces in `6 pi eta R L omega`, so an isolated sphere has unit
self-mobility. Every model here couples two spheres at separation `r` (same unit as `R`)
through a pair block

    B(r) = alpha(r) I + beta(r) r r^T / r^2,

and is either a **mobility law** (`u = M f` with `M = I + B_offdiag`, `f` the forces on
the fluid) or a **resistance law** (`F = -R u` with `R = I - B_offdiag`):

| class          | alias            | law        | alpha                           | beta                          |
|----------------|------------------|------------|---------------------------------|-------------------------------|
| `Stokes`       | `"stokes"`       | mobility   | 0                               | 0                             |
| `Oseen`        | `"oseen"`        | mobility   | 3R/(4r)                         | 3R/(4r)                       |
| `RPY`          | `"rpy"`          | mobility   | 3R/(4r) (1 + 2R^2/(3r^2))       | 3R/(4r) (1 - 2R^2/r^2)        |
| `OseenLinear`  | `"oseen-linear"` | resistance | 3R/(4r)                         | 3R/(4r)                       |

`OseenLinear` is the seed's eq. (forces-Stokes), `F_nu = -v_nu + delta Pi_nu` with
`Pi_nu = sum_mu S^(nu mu) v_mu`, `S^(12) = (l^2 I + l l^T)/l^3`, exactly as printed
(`delta S = 3R/(4r)(I + r r/r^2)` in units of `L`): first order in `delta`. `Oseen` is the
point-force mobility inverted exactly (all orders in `delta`); `RPY` the Rotne-Prager-
Yamakawa mobility of equal non-overlapping spheres (`r >= 2R`).

**Adding a model** is one subclass, in any file: set `name` (its alias, registered for
`Robot(model=...)`), `resistance` (the law), `always_definite` (whether its matrix is
positive definite for every non-overlapping configuration, by a theorem) and implement
`pair(r, radius) -> (alpha, beta)`. The constraint solve, the per-period map, the theory,
the optimiser and validation then work with it unchanged.

**Rotational blocks** (sphere spin, `trijax._core._spin`). With torques in units of
`6 pi eta R L^2 omega` and angular velocities in `omega`, the planar grand mobility maps the
forces `f_nu` and the `z`-torques `t_nu` on the fluid to the sphere velocities and spins,

    u_nu = f_nu + sum_mu B(r) f_mu + sum_mu c_rt(r) t_mu J n,
    w_nu = c_self t_nu + sum_mu c_rr(r) t_mu + sum_mu c_rt(r) (f_mu x n),

with `n = (x_nu - x_mu)/r`, `J n = z x n = (-n_y, n_x)` and `a x b = a_x b_y - a_y b_x`.
Dimensional forms (lengths in `L`): the self rotational mobility `1/(8 pi eta R^3)` gives
`c_self = 6 pi eta R L^2 / (8 pi eta R^3) = 3 / (4 R^2)`. Half the vorticity of a
Stokeslet `f` is `f x x / (8 pi eta |x|^3)`, so the rotation-translation coupling is
`mu^rt = (1/(8 pi eta r^2)) eps . n` and `c_rt = 6 pi eta R / (8 pi eta r^2) = 3R/(4 r^2)`;
the velocity of a rotlet `t x x / (8 pi eta |x|^3)` gives the transposed block, as the
reciprocal theorem demands (the grand matrix is symmetric). The rotation-rotation coupling
`-(1/(16 pi eta r^3)) (I - 3 n n)` has the `zz` entry `-1/(16 pi eta r^3)` for `n` in the
plane, so `c_rr = -3R/(8 r^3)`. These are exact for RPY spheres with `r >= 2R` (the Faxen
corrections of these blocks vanish) and the point-force level of `Oseen`; they are the
default `rotation_blocks` of every model, `Stokes` has none (`c_rt = c_rr = 0`). In-plane
forces give only `z`-spins and `z`-torques only in-plane velocities, so this 9x9 block is
the whole planar problem (`grand_mobility_matrix`). The seed's first-order `OseenLinear`
has no rotational block: the rotational drag `(4/3) R^2 = (64/27) delta^2` is beyond its
order, at which all spin modes agree, and `Robot` refuses a resistance law with a spin mode
other than `"free"`.

**Definiteness.** The solve needs `M` (or `R`) symmetric positive definite. With the
spectral norm `b(r) = max(|alpha|, |alpha + beta|)` of a pair block, block Gershgorin gives
`lambda_min >= 1 - max_nu sum_(mu != nu) b(r_nu_mu)`, so

    b(r_a) + b(r_b) < 1 at both sides r_a, r_b of every sphere

certifies definiteness from lower bounds of the two sides alone (`certifies_definite`);
`trijax.validate` uses it with the certified minima of the sides over the period and falls
back to sampled eigenvalues only where the bound is inconclusive.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._registry import instance, register
from .._typing import Array, Float, Positions
from ._linalg import reciprocal
from ._shapes import check_positions

# The spheres joined by each side, in the order (k, l, m): k = x1 - x3, l = x2 - x1,
# m = x3 - x2 (tail, head).
SIDE_ENDS = ((2, 0), (0, 1), (1, 2))

_REGISTRY: dict[str, type] = {}


class HydroModel(eqx.Module):
    """Abstract hydrodynamic interaction of the three equal spheres (module docstring).

    Subclasses are registered under their `name`, so `Robot(radius, model=name)` finds them.
    A model has no array fields: its class is the static structure of a `Robot`.
    """

    name: ClassVar[str]
    resistance: ClassVar[bool] = False  # True: a resistance law F = -(I - B) u
    always_definite: ClassVar[bool] = False  # SPD for every non-overlapping configuration

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        register(_REGISTRY, cls, "a hydrodynamic model")

    @abc.abstractmethod
    def pair(self, r, radius) -> tuple[Array, Array]:
        """`(alpha, beta)` of the pair block at centre separation `r` for sphere radius `radius`."""

    def rotation_blocks(self, r, radius) -> tuple[Array, Array, Array]:
        """`(c_self, c_rt, c_rr)`: the self rotational mobility `3/(4R^2)`, the
        rotation-translation coupling `3R/(4r^2)` and the rotation-rotation coupling
        `-3R/(8r^3)` at separation `r` (module docstring; the RPY/Oseen-level forms)."""
        inv = reciprocal(r)  # one division per side, shared with the geometry's 1/r
        return 0.75 / radius**2, 0.75 * radius * inv * inv, -0.375 * radius * inv * inv * inv

    def block_norm(self, r, radius):
        """Spectral norm `max(|alpha|, |alpha + beta|)` of the pair block."""
        alpha, beta = self.pair(r, radius)
        return jnp.maximum(jnp.abs(alpha), jnp.abs(alpha + beta))

    def certifies_definite(self, lower_sides, radius, xp=np):
        """True where sides bounded below by `lower_sides` (`(..., 3)`) give a positive
        definite matrix by block Gershgorin (module docstring); False means inconclusive.
        `xp`: numpy on the host, `jax.numpy` under tracing.

        Assumes the block norm decreases with the separation (true of every model here);
        a model for which it does not must override this method."""
        if self.always_definite:
            return xp.ones(lower_sides.shape[:-1], dtype=bool)
        positive = lower_sides > 0  # a non-positive lower bound proves nothing
        b = self.block_norm(jnp.asarray(xp.where(positive, lower_sides, 1.0)), radius)
        b = xp.where(positive, xp.asarray(b), xp.inf)
        k, l, m = b[..., 0], b[..., 1], b[..., 2]
        # Sphere 1 touches sides k, l; sphere 2 sides l, m; sphere 3 sides m, k.
        return (k + l < 1.0) & (l + m < 1.0) & (m + k < 1.0)

    def __repr__(self):
        return f"{type(self).__name__}()"


class Stokes(HydroModel):
    """No interactions: each sphere feels only its own Stokes drag `-v`."""

    name: ClassVar[str] = "stokes"
    always_definite: ClassVar[bool] = True

    def pair(self, r, radius):
        z = jnp.zeros_like(r)
        return z, z

    def rotation_blocks(self, r, radius):
        z = jnp.zeros_like(r)
        return 0.75 / radius**2 + z, z, z


class Oseen(HydroModel):
    """The point-force (Oseen) mobility, `alpha = beta = 3R/(4r)`, inverted exactly. Not
    positive definite for every configuration (no theorem): validation checks it."""

    name: ClassVar[str] = "oseen"

    def pair(self, r, radius):
        g = 0.75 * radius * reciprocal(r)  # one division per side, shared with the geometry's 1/r
        return g, g


class RPY(HydroModel):
    """Rotne-Prager-Yamakawa mobility of equal spheres, the `r >= 2R` form: positive
    definite for every configuration without overlap."""

    name: ClassVar[str] = "rpy"
    always_definite: ClassVar[bool] = True

    def pair(self, r, radius):
        s = radius * reciprocal(r)  # one division per side, shared with the geometry's 1/r
        g, q = 0.75 * s, s * s
        return g * (1.0 + 2.0 * q / 3.0), g * (1.0 - 2.0 * q)


class OseenLinear(HydroModel):
    """The seed's first-order resistance, eq. (forces-Stokes): `F = -(I - B) u` with the
    Oseen pair block. Indefinite when spheres come close (validation refuses such gaits)."""

    name: ClassVar[str] = "oseen-linear"
    resistance: ClassVar[bool] = True

    def pair(self, r, radius):
        g = 0.75 * radius * reciprocal(r)  # one division per side, shared with the geometry's 1/r
        return g, g


# The built-in aliases (those of CONVENTIONS.md, what the command line offers); every
# registered alias, user subclasses included, is `registered_models()`.
MODELS = ("stokes", "oseen-linear", "oseen", "rpy")


def as_model(model) -> HydroModel:
    """A model instance from an instance, a subclass or a registered alias (`MODELS`)."""
    return instance(_REGISTRY, model, HydroModel, "hydrodynamic model", "trijax.HydroModel")


def registered_models() -> tuple[str, ...]:
    """The aliases of every registered model (the built-ins and any user subclasses)."""
    return tuple(_REGISTRY)


def interaction_matrix(positions: Positions, radius, model: HydroModel) -> Float[Array, "... 6 6"]:
    """Dense 6x6 matrix `I + B_offdiag` (mobility law) or `I - B_offdiag` (resistance law).
    Ordering `(x1, y1, x2, y2, x3, y3)`; `model` a `HydroModel` or its alias.

    The three pairs in one call of `model.pair` and the blocks put together by
    concatenation: few operations, so that an eager call (validation's definiteness check,
    one gait at a time) costs little dispatch."""
    model = as_model(model)
    sign = -1.0 if model.resistance else 1.0
    a, b = (np.array(ends) for ends in zip(*SIDE_ENDS))
    d = positions[..., b, :] - positions[..., a, :]  # (..., 3, 2), side by side
    r = jnp.sqrt(jnp.sum(d * d, axis=-1))
    alpha, beta = model.pair(r, radius)
    e = d / r[..., None]
    eye = jnp.eye(2)
    blocks = sign * (alpha[..., None, None] * eye + beta[..., None, None] * e[..., :, None] * e[..., None, :])
    grid = [[jnp.broadcast_to(eye, blocks.shape[:-3] + (2, 2))] * 3 for _ in range(3)]
    for side, (i, j) in enumerate(SIDE_ENDS):
        grid[i][j] = grid[j][i] = blocks[..., side, :, :]
    return jnp.concatenate([jnp.concatenate(row, axis=-1) for row in grid], axis=-2)


def mobility_matrix(positions: Positions, robot, *, validate: bool = True) -> Float[Array, "... 6 6"]:
    """Planar 6x6 mobility `v = M f` of `robot`'s spheres at `positions` (`f = -F`, the forces
    the spheres exert on the fluid).
    `validate`: called eagerly, check the positions first (`_shapes`)."""
    positions = check_positions(positions, robot, "mobility_matrix", values=validate)
    return _mobility_matrix(positions, robot)


@jax.jit  # one program per shape for eager callers
def _mobility_matrix(positions: Positions, robot) -> Float[Array, "... 6 6"]:
    m = interaction_matrix(positions, robot.radius, robot.model)
    return jnp.linalg.inv(m) if robot.model.resistance else m


def resistance_matrix(positions: Positions, robot, *, validate: bool = True) -> Float[Array, "... 6 6"]:
    """Planar 6x6 resistance `F = -R v` (fluid forces on the spheres) of `robot`'s spheres.
    `validate`: called eagerly, check the positions first (`_shapes`)."""
    positions = check_positions(positions, robot, "resistance_matrix", values=validate)
    return _resistance_matrix(positions, robot)


@jax.jit  # one program per shape for eager callers
def _resistance_matrix(positions: Positions, robot) -> Float[Array, "... 6 6"]:
    m = interaction_matrix(positions, robot.radius, robot.model)
    return m if robot.model.resistance else jnp.linalg.inv(m)


def grand_mobility_matrix(positions: Positions, robot, *, validate: bool = True) -> Float[Array, "... 9 9"]:
    """Dense planar 9x9 grand mobility `(u, w) = M (f, t)` of `robot`'s spheres at
    `positions`: ordering `(x1, y1, x2, y2, x3, y3, w1, w2, w3)` (module docstring,
    "Rotational blocks"). A mobility-law model only; the spin solve applies the same blocks
    element by element, this dense form is for inspection and checks.
    `validate`: called eagerly, check the positions first (`_shapes`)."""
    positions = check_positions(positions, robot, "grand_mobility_matrix", values=validate)
    return _grand_mobility_matrix(positions, robot)


@jax.jit  # one program per shape for eager callers
def _grand_mobility_matrix(positions: Positions, robot) -> Float[Array, "... 9 9"]:
    model = robot.model
    if model.resistance:
        raise ValueError(f"the {model.name!r} model is a resistance law with no rotational block")
    out = jnp.zeros(positions.shape[:-2] + (9, 9))
    out = out.at[..., :6, :6].set(interaction_matrix(positions, robot.radius, model))
    for nu in range(3):
        for mu in range(3):
            if nu == mu:
                c_self, _, _ = model.rotation_blocks(jnp.ones(positions.shape[:-2]), robot.radius)
                out = out.at[..., 6 + nu, 6 + nu].set(c_self)
                continue
            d = positions[..., nu, :] - positions[..., mu, :]
            r = jnp.linalg.norm(d, axis=-1)
            n = d / r[..., None]
            _, c_rt, c_rr = model.rotation_blocks(r, robot.radius)
            out = out.at[..., 6 + nu, 6 + mu].set(c_rr)
            # w_nu from f_mu: c_rt (f_mu x n) = c_rt (n_y f_x - n_x f_y); u_nu from t_mu: c_rt J n.
            out = out.at[..., 6 + nu, 2 * mu].set(c_rt * n[..., 1])
            out = out.at[..., 6 + nu, 2 * mu + 1].set(-c_rt * n[..., 0])
            out = out.at[..., 2 * nu, 6 + mu].set(-c_rt * n[..., 1])
            out = out.at[..., 2 * nu + 1, 6 + mu].set(c_rt * n[..., 0])
    return out
