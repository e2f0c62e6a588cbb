"""A library of motion primitives of one family, and the baseline "turn, swim, turn".

Every primitive is a member of one `Family` (all pass through its base shape at
`tau = 0`), so any sequence of primitives is an exact product of their per-period maps.
Each is built in two steps: a start at a fraction of the family's amplitude bound (for the
straight primitives the full model's optimal straight stroke, `straight_stroke`; for the
others the cheapest stroke of the small-amplitude theory for the wanted twist,
`StrokeModel.stroke`, closed form); then `match_motion` on the full model makes its exact
per-period map what the primitive promises (straight: `dy = dtheta = 0`; turn: a circle of
the chosen radius; rotor: no translation of the centroid). The primitives:

- `fastest`: the fastest first-harmonic straight stroke along the body x-axis, every side
  at most 0.95 of the bound (`straight_stroke(objective="speed")`: with `eps = 0.15`, RPY,
  `delta = 0.1` it swims `2.46e-3 L` per period, ten times the sideways primitive,
  `experiments/README.md`);
- `efficient`: the first-harmonic straight stroke of the largest speed per mean power,
  `dx / (2 pi <P>)`, under the same bound (`straight_stroke(objective="efficiency")`; in a
  family of more harmonics, higher ones could do better at this amplitude, as
  `experiments/README.md` finding 7 measured without the family constraint); speed per power grows
  with the amplitude (measured), so it too lies on the bound, a little slower than the
  fastest and a little more efficient;
- `left`, `right`: circles of radius `turn_radius` (counter-clockwise, clockwise);
- `rotor+`, `rotor-`: rotation in place (about the centroid at the period starts);
- `sideways`: straight along the body y-axis.

The theory's cheapest straight stroke, moved into the family, is far from both straight
optima at large amplitude (at 0.95 of the bound it swims only `1.2e-4 L` per period, and
at 0.35 of the bound its speed per power is 0.42 of the efficient primitive's), which is
why the straight primitives are optimised on the full model instead.

**Baseline** (`baseline`): to go from `start` to `target`, turn in place (a rotor) to
face the target, swim straight (`fastest` or `efficient`), turn in place to the target
heading; each leg takes whole periods of one matched gait (the rotor or straight stroke
rescaled so that the leg's whole periods land exactly), so the baseline reaches the
target exactly.
"""

from __future__ import annotations

import math
import os

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import _checks as checks
from .._core._gait import Gait
from .._core._period import period_summary
from .._core._se2 import PERIOD, compose, exp as se2_exp, inverse, wrap_angle
from .._io._gaitfile import save_gait
from .._precision import as_float64
from .._typing import Array, Float, Motion
from ._family import Chain, Family, chain, members
from ._stroke import StrokeModel, match_motion, straight_stroke

PRIMITIVES = ("fastest", "efficient", "left", "right", "rotor+", "rotor-", "sideways")


class Library(eqx.Module):
    """Primitives of one family (module docstring): `cos`, `sin` `(P, 3, H)`, their exact
    per-period maps `nets` `(P, 3)` and mean powers `power` `(P,)`; `names` (structure)."""

    family: Family
    cos: Float[Array, "P 3 H"]
    sin: Float[Array, "P 3 H"]
    nets: Motion
    power: Float[Array, "P"]
    residual: Float[Array, "P"]  # largest miss of match_motion (the promise kept to it)
    names: tuple = eqx.field(static=True)
    turn_radius: float = eqx.field(static=True)

    def index(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"no primitive {name!r}; the library has {self.names}")
        return self.names.index(name)

    def coefficients(self, name: str):
        i = self.index(name)
        return self.cos[i], self.sin[i]

    def gait(self, name: str) -> Gait:
        return self.family.gait(*self.coefficients(name))

    def describe(self) -> list[dict]:
        """One row per primitive: net motion, mean speed, Omega, power, efficiency, amplitude."""
        rows = []
        for i, name in enumerate(self.names):
            net = np.asarray(self.nets[i])
            speed = math.hypot(net[0], net[1]) / PERIOD
            rows.append(dict(primitive=name, dx=net[0], dy=net[1], dtheta=net[2], speed=speed,
                             omega=net[2] / PERIOD, power=float(self.power[i]),
                             speed_per_power=speed / float(self.power[i]),
                             omega_per_power=abs(net[2]) / PERIOD / float(self.power[i]),
                             relative_amplitude=float(self.family.relative_amplitude(self.cos[i], self.sin[i])),
                             match_residual=float(self.residual[i])))
        return rows

    def save(self, folder, robot=None) -> list[str]:
        """Each primitive as `<folder>/<name>.json` (`trijax.save_gait`, with its per-period
        motion and power in the provenance) and the lot as `<folder>/library.npz`."""
        if not isinstance(folder, (str, os.PathLike)):
            raise ValueError(f"Library.save needs a folder's path, got {type(folder).__name__}")
        os.makedirs(folder, exist_ok=True)
        robot = self.family.robot if robot is None else robot
        paths = []
        common = {"family_base": np.asarray(self.family.base).tolist(), "family_eps": float(self.family.eps)}
        for i, name in enumerate(self.names):
            prov = dict(common, primitive=name, net_motion=np.asarray(self.nets[i]).tolist(),
                        mean_power=float(self.power[i]), made_by="trijax.build_library")
            paths.append(save_gait(os.path.join(folder, f"{name.replace('+', 'p').replace('-', 'm')}.json"),
                                   self.gait(name), robot, provenance=prov))
        paths.append(save_gait(os.path.join(folder, "library.npz"), self.family.gait(self.cos, self.sin), robot,
                               provenance=dict(common, primitives=list(self.names))))
        return paths


def build_library(family: Family, *, turn_radius: float = 0.05, model: StrokeModel | None = None) -> Library:
    """The primitives of `family` (module docstring); `turn_radius` in units of `L`."""
    if not isinstance(family, Family):
        raise ValueError(f"build_library needs a trijax.Family, got {type(family).__name__}")
    checks.number("turn_radius", turn_radius, "> 0", hint="units of L")
    model = StrokeModel(family) if model is None else model
    r = float(turn_radius)
    # (name, theory twist direction, fraction of the bound)
    spec = [("fastest", (1.0, 0.0, 0.0), 0.95), ("efficient", (1.0, 0.0, 0.0), 0.95),
            ("left", (1.0, 0.0, 1.0 / r), 0.7), ("right", (1.0, 0.0, -1.0 / r), 0.7),
            ("rotor+", (0.0, 0.0, 1.0), 0.7), ("rotor-", (0.0, 0.0, -1.0), 0.7), ("sideways", (0.0, 1.0, 0.0), 0.7)]
    # A wanted twist far beyond the bound: the stroke is the one of that direction, scaled
    # to the fraction of the bound.
    twists = jnp.asarray([d for _, d, _ in spec]) * 10.0
    limits = jnp.asarray([f for _, _, f in spec])[:, None]
    cos0, sin0, _ = model.stroke(twists, limits)
    # The straight ones: not the theory's cheapest stroke (slow and wasteful at large
    # amplitude) but the full model's optimal straight strokes (`straight_stroke`).
    for i, objective in ((0, "speed"), (1, "efficiency")):
        c, s, _ = straight_stroke(family, objective, limit=spec[i][2])
        cos0, sin0 = cos0.at[i].set(c), sin0.at[i].set(s)
    first = period_summary(family.gait(cos0, sin0), family.robot, validate=True).net
    cos, sin, res = [], [], []
    for i, (name, d, _) in enumerate(spec):
        net = np.asarray(first[i])
        speed = math.hypot(net[0], net[1])
        if name in ("fastest", "efficient"):
            target = jnp.array([speed, 0.0, 0.0])
        elif name == "sideways":
            target = jnp.array([0.0, speed, 0.0])
        elif name.startswith("rotor"):
            target = jnp.array([0.0, 0.0, net[2]])
        else:  # a circle of radius r, at the stroke's speed
            target = se2_exp(jnp.array([speed, 0.0, math.copysign(speed / r, d[2])]))
        c, s, miss = match_motion(family, cos0[i], sin0[i], target)
        cos.append(c), sin.append(s), res.append(miss)
    cos, sin = jnp.stack(cos), jnp.stack(sin)
    summ = period_summary(family.gait(cos, sin), family.robot, validate=True)
    return Library(family=family, cos=cos, sin=sin, nets=summ.net, power=summ.mean_power,
                   residual=jnp.asarray(res), names=tuple(n for n, _, _ in spec), turn_radius=r)


class Sequence(eqx.Module):
    """A sequence of whole periods of members: coefficients `(N, 3, H)` and its `Chain`."""

    cos: Float[Array, "N 3 H"]
    sin: Float[Array, "N 3 H"]
    chain: Chain
    legs: tuple = eqx.field(static=True, default=())  # (name, periods) of each leg, for reports

    @property
    def periods(self) -> int:
        return int(self.cos.shape[0])

    @property
    def energy(self):
        return jnp.sum(self.chain.energy)

    @property
    def duration(self):
        return PERIOD * self.cos.shape[0]


# The longest sequence `baseline` builds (its coefficients are held period by period: about
# 100 bytes per period and harmonic).
MAX_PERIODS = 10**5


def _leg(library: Library, name: str, target_net, amount: float, per_period: float, periods: int):
    """`(cos, sin)` `(periods, 3, H)`: whole periods of `name` rescaled so that `periods` of
    them move `amount` in total (motion ~ amplitude^2), matched exactly on the full model."""
    c, s = library.coefficients(name)
    f = math.sqrt(abs(amount) / periods / abs(per_period))
    c, s, miss = match_motion(library.family, f * c, f * s, jnp.asarray(target_net) / periods)
    if miss > 1e-10:
        raise ValueError(f"baseline: the {name} leg cannot be done in {periods} periods within the family's "
                         f"amplitude bound (miss {miss:.2e}); allow more periods")
    return jnp.broadcast_to(c, (periods,) + c.shape), jnp.broadcast_to(s, (periods,) + s.shape)


def baseline(library: Library, start, target, *, straight: str = "fastest", periods: int | None = None) -> Sequence:
    """Turn in place to face the target, swim straight, turn to the target heading (module
    docstring). `start`, `target`: poses `(x, y, theta)`.

    Each leg takes the fewest whole periods of its primitive (rescaled to land exactly).
    With `periods` (an integer), the sequence has exactly that many periods: if that is
    more than the fewest, idle periods (the base shape held: no motion, no energy) follow;
    if fewer, the two turns are done faster, their periods shared in proportion to their
    angles, their strokes scaled up towards the amplitude bound (a `ValueError` when the
    bound does not allow it). A plan of `periods` periods takes it as a start (`tj.plan`'s
    `init`): from the constant-twist arc alone, a large turn in few periods converges to
    wide loops that cost more (`experiments/README.md` section 12)."""
    if not isinstance(library, Library):
        raise ValueError(f"baseline needs a trijax.Library (tj.build_library), got {type(library).__name__}")
    start = _pose(start, "start")
    target = _pose(target, "target")
    if straight not in ("fastest", "efficient"):
        raise ValueError(f"straight must be 'fastest' or 'efficient', got {straight!r}")
    checks.integer("periods", periods, optional=True)
    if periods is not None and periods > MAX_PERIODS:
        raise ValueError(f"baseline: periods must be at most {MAX_PERIODS}, got {periods}")
    rel = np.asarray(compose(inverse(start), target))  # target in the start frame
    dist = math.hypot(rel[0], rel[1])
    phi = math.atan2(rel[1], rel[0]) if dist > 0 else 0.0
    turn2 = float(wrap_angle(float(rel[2]) - phi))
    legs = []  # (name, amount, net, per period of the primitive, fewest periods)
    for name, amount, net in (
            ("rotor+" if phi > 0 else "rotor-", phi, (0.0, 0.0, phi)),
            (straight, dist, (dist, 0.0, 0.0)),
            ("rotor+" if turn2 > 0 else "rotor-", turn2, (0.0, 0.0, turn2))):
        if abs(amount) < 1e-14:
            continue
        prim = np.asarray(library.nets[library.index(name)])
        per = prim[0] if name == straight else prim[2]
        need = abs(amount) / abs(per)
        if not need <= MAX_PERIODS:  # a sequence holds every period's coefficients
            raise ValueError(f"baseline: the {name} leg ({'distance' if name == straight else 'angle'} "
                             f"{abs(amount):.4g}) takes {need:.3g} periods of its primitive, more than "
                             f"{MAX_PERIODS}: choose a nearer target")
        legs.append((name, amount, net, per, max(1, math.ceil(need - 1e-12))))
    counts = [leg[4] for leg in legs]
    if sum(counts) > MAX_PERIODS:
        raise ValueError(f"baseline: its legs take {sum(counts)} periods, more than {MAX_PERIODS}: "
                         "choose a nearer target")
    idle = 0 if legs else 1  # at the target already: one idle period (or `periods` of them)
    if periods is not None:
        fewest = sum(counts)
        if periods >= fewest:
            idle = periods - fewest
        else:
            turns = [k for k, leg in enumerate(legs) if leg[0] != straight]
            budget = periods - sum(counts[k] for k in range(len(legs)) if k not in turns)
            if budget < len(turns) or not turns:
                raise ValueError(f"baseline: {periods} periods are too few for its {len(legs)} legs (the "
                                 f"straight leg alone takes {fewest - sum(counts[k] for k in turns)}); allow more")
            angles = np.array([abs(legs[k][1]) for k in turns])
            share = np.maximum(1, np.floor(budget * angles / angles.sum()).astype(int))
            share[int(np.argmax(angles))] += budget - int(share.sum())
            for k, n in zip(turns, share):
                counts[k] = int(n)
    parts = [_leg(library, name, net, amount, per, n) for (name, amount, net, per, _), n in zip(legs, counts)]
    if idle:
        zero = jnp.zeros((idle,) + library.cos.shape[1:])
        parts.append((zero, zero))
    cos = jnp.concatenate([p[0] for p in parts])
    sin = jnp.concatenate([p[1] for p in parts])
    named = tuple((leg[0], n) for leg, n in zip(legs, counts)) + ((("idle", idle),) if idle else ())
    return Sequence(cos=cos, sin=sin, chain=chain(library.family, cos, sin, start), legs=named)


def coefficients_of(sequence, what: str, harmonics: int | None = None):
    """`(cos, sin)` `(N, 3, H)` of a `Sequence` or of a pair `(cos, sin)`, or a `ValueError`
    naming `what` (unpacking anything else was a `TypeError`)."""
    if isinstance(sequence, Sequence):
        return sequence.cos, sequence.sin
    if isinstance(sequence, (str, bytes)) or not hasattr(sequence, "__len__") or len(sequence) != 2:
        raise ValueError(f"{what} must be a trijax Sequence or a pair (cos, sin) of (N, 3, H) arrays, "
                         f"got {type(sequence).__name__}")
    return members(*sequence, what, harmonics)


def _pose(pose, name):
    pose = as_float64(pose, name)
    if pose.shape != (3,):
        raise ValueError(f"{name} must be a pose (x, y, theta), got shape {pose.shape}")
    checks.values(None, None, **{name: pose})  # when concrete
    return pose
