"""Sphere spin modes: the rotational blocks, the constrained solve against an independent
dense 9x9 grand-mobility route, balances, symmetry, and one cheap call of every entry point.

The dense route here builds the grand mobility from the textbook dimensional formulas in
numpy (not from trijax's blocks) and solves the 12x12 saddle-point system
`M F - K xi = U_s`, `K^T F = 0` with `numpy.linalg.solve`."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import trijax as tj
from helpers import padded

SIDE_ENDS = ((2, 0), (0, 1), (1, 2))
# A few proper triangles of various shapes, and shape rates.
SIDES = np.array([[1.0, 1.1, 0.9], [1.0, 1.0, 1.0], [0.7, 1.2, 0.9], [1.3, 0.8, 0.9]])
RATES = np.array([[0.3, -0.2, 0.5], [0.1, 0.4, -0.3], [-0.5, 0.2, 0.2], [0.2, 0.2, -0.6]])
RADIUS = 0.18
CASES = [("rpy", "body"), ("rpy", "mean"), ("rpy", "rod"), ("stokes", ("k", "l", "m"))]


def _spin(spin):
    """"mean": the spheres glued to the rods' mean orientation (`BodySpin(frame="mean")`)."""
    return tj.RodSpin(spin) if isinstance(spin, tuple) else tj.BodySpin(frame="mean") if spin == "mean" else spin


def dense_grand_mobility(rho, radius, model):
    """9x9 grand mobility from the dimensional formulas (eta = 1, then scaled to the seed's
    units: forces 6 pi R, torques 6 pi R (L = 1))."""
    m = np.zeros((9, 9))
    for i in range(3):
        m[2 * i:2 * i + 2, 2 * i:2 * i + 2] = np.eye(2) / (6 * np.pi * radius)
        m[6 + i, 6 + i] = 1 / (8 * np.pi * radius**3)
        for j in range(3):
            if i == j or model == "stokes":
                continue
            d = rho[i] - rho[j]
            r = np.linalg.norm(d)
            n = d / r
            if model == "rpy":
                tt = ((1 + 2 * radius**2 / (3 * r**2)) * np.eye(2) + (1 - 2 * radius**2 / r**2) * np.outer(n, n)) / (8 * np.pi * r)
            else:
                tt = (np.eye(2) + np.outer(n, n)) / (8 * np.pi * r)
            m[2 * i:2 * i + 2, 2 * j:2 * j + 2] = tt
            # Half the vorticity of a Stokeslet, w = f x n / (8 pi r^2); a rotlet's velocity t z x n / (8 pi r^2).
            m[6 + i, 2 * j:2 * j + 2] = np.array([n[1], -n[0]]) / (8 * np.pi * r**2)
            m[2 * i:2 * i + 2, 6 + j] = np.array([-n[1], n[0]]) / (8 * np.pi * r**2)
            m[6 + i, 6 + j] = -1 / (16 * np.pi * r**3)
    scale = np.concatenate([np.full(6, 6 * np.pi * radius), np.full(3, 6 * np.pi * radius)])
    return m * scale[None, :]


def dense_route(sides, rates, radius, model, spin):
    rho, rd = (np.asarray(x) for x in jax.jvp(tj.body_positions, (jnp.asarray(sides),), (jnp.asarray(rates),)))
    phidot = []
    for a, b in SIDE_ENDS:
        d, dd = rho[b] - rho[a], rd[b] - rd[a]
        phidot.append((d[0] * dd[1] - d[1] * dd[0]) / (d @ d))
    if spin == "body":
        wrel = np.zeros(3)
    elif spin == "mean":
        wrel = np.full(3, np.mean(phidot))
    else:
        rods = tj.RodSpin(spin if isinstance(spin, tuple) else ("l", "m", "k")).rods
        wrel = np.array([phidot[s] for s in rods])
    k = np.zeros((9, 3))
    for i in range(3):
        k[2 * i, 0] = k[2 * i + 1, 1] = 1.0
        k[2 * i, 2], k[2 * i + 1, 2] = -rho[i, 1], rho[i, 0]
        k[6 + i, 2] = 1.0
    m = dense_grand_mobility(rho, radius, model)
    a = np.block([[m, -k], [k.T, np.zeros((3, 3))]])
    x = np.linalg.solve(a, np.concatenate([rd.reshape(-1), wrel, np.zeros(3)]))
    f, xi = x[:9], x[9:]
    return xi, f, m @ f, m


@pytest.fixture(scope="module")
def solutions():
    out = {}
    for model, spin in CASES:
        out[model, spin] = tj.solve_shape(jnp.asarray(SIDES), jnp.asarray(RATES), tj.Robot(RADIUS, model, _spin(spin)))
    return out


def test_grand_mobility_is_the_textbook_one_symmetric_and_positive_definite():
    for model in ("rpy", "oseen", "stokes"):
        rho = np.asarray(tj.body_positions(jnp.asarray(SIDES)))
        mats = np.asarray(tj.grand_mobility_matrix(jnp.asarray(rho), tj.Robot(RADIUS, model)))
        for r, mat in zip(rho, mats):
            np.testing.assert_allclose(mat, dense_grand_mobility(r, RADIUS, model), rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose(mat, mat.T, atol=1e-15)
            assert np.linalg.eigvalsh(mat).min() > 0
    with pytest.raises(ValueError, match="no rotational block"):
        tj.grand_mobility_matrix(jnp.asarray(rho), tj.Robot(RADIUS, "oseen-linear"))


@pytest.mark.parametrize("model, spin", CASES)
def test_constrained_spin_matches_the_dense_grand_mobility_route(solutions, model, spin):
    sol = solutions[model, spin]
    for n in range(len(SIDES)):
        xi, f, u, _ = dense_route(SIDES[n], RATES[n], RADIUS, model, spin)
        np.testing.assert_allclose(np.asarray(sol.twist[n]), xi, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(np.asarray(sol.forces[n]).reshape(-1), -f[:6], rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(np.asarray(sol.torques[n]), -f[6:], rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(np.asarray(sol.spins[n]), u[6:], rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(float(sol.power[n]), f @ u, rtol=1e-11)


@pytest.mark.parametrize("model, spin", CASES)
def test_balances_rigidity_and_power(solutions, model, spin):
    sol = solutions[model, spin]
    rho, rd = (np.asarray(x) for x in jax.jvp(tj.body_positions, (jnp.asarray(SIDES),), (jnp.asarray(RATES),)))
    f, t, u, w = (np.asarray(x) for x in (sol.forces, sol.torques, sol.velocities, sol.spins))
    tw = np.asarray(sol.twist)
    np.testing.assert_allclose(f.sum(axis=1), 0.0, atol=1e-14)
    moment = rho[..., 0] * f[..., 1] - rho[..., 1] * f[..., 0] + t  # sum_nu rho_nu x F_nu + T_nu = 0
    np.testing.assert_allclose(moment.sum(axis=1), 0.0, atol=1e-14)
    assert np.abs(t).max() > 0  # the spheres do carry torques
    rigid = tw[:, None, :2] + tw[:, None, 2:3] * np.stack([-rho[..., 1], rho[..., 0]], -1) + rd
    np.testing.assert_allclose(u, rigid, atol=1e-13)
    if spin == "body":
        np.testing.assert_allclose(w, np.broadcast_to(tw[:, 2:3], w.shape), atol=1e-13)
    if spin == "mean":  # every sphere at the rate of the mean rod angle, the same for all three
        np.testing.assert_allclose(w, np.broadcast_to(w[:, :1], w.shape), atol=1e-13)
    power = -(np.einsum("nij,nij->n", f, u) + np.einsum("ni,ni->n", t, w))
    np.testing.assert_allclose(np.asarray(sol.power), power, rtol=1e-12)
    assert np.all(power > 0)


def test_free_spin_is_todays_solve_with_zero_torques_and_the_flows_spin():
    free = tj.solve_shape(jnp.asarray(SIDES), jnp.asarray(RATES), tj.Robot(RADIUS, "rpy", "free"))
    default = tj.solve_shape(jnp.asarray(SIDES), jnp.asarray(RATES), tj.Robot(RADIUS, "rpy"))
    for a, b in zip(jax.tree_util.tree_leaves(free), jax.tree_util.tree_leaves(default)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(free.torques), 0.0)
    rho = np.asarray(tj.body_positions(jnp.asarray(SIDES)))
    for n in range(len(SIDES)):
        # Independent: the 9x9 grand mobility with t = 0 and the spins left free is the
        # translational 6x6 problem; its spins are M_rt f.
        m = dense_grand_mobility(rho[n], RADIUS, "rpy")
        f = -np.asarray(free.forces[n]).reshape(-1)
        np.testing.assert_allclose(np.asarray(free.spins[n]), m[6:, :6] @ f, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.asarray(free.velocities[n]).reshape(-1), m[:6, :6] @ f, rtol=1e-12)


def test_relabelling_and_mirror_symmetry(solutions):
    robot = tj.Robot(RADIUS, "rpy", tj.RodSpin(("l", "m", "k")))
    sol = solutions["rpy", "rod"]
    # Cyclic relabelling 1 <- 2 <- 3: sides (k, l, m) -> (l, m, k); the default rods map to
    # themselves. The body frame follows sphere 1, so the twist is not invariant, but every
    # physical quantity is: power; torques, spins, speeds and force sizes of the spheres,
    # relabelled.
    cyc = tj.solve_shape(jnp.asarray(np.roll(SIDES, -1, 1)), jnp.asarray(np.roll(RATES, -1, 1)), robot)
    np.testing.assert_allclose(np.asarray(cyc.power), np.asarray(sol.power), rtol=1e-12)
    for name in ("torques", "spins"):
        np.testing.assert_allclose(np.asarray(getattr(cyc, name)), np.roll(np.asarray(getattr(sol, name)), -1, 1),
                                   rtol=1e-11, atol=1e-16)
    for name in ("velocities", "forces"):
        size = lambda x: np.linalg.norm(np.asarray(x), axis=-1)  # noqa: E731
        np.testing.assert_allclose(size(getattr(cyc, name)), np.roll(size(getattr(sol, name)), -1, 1), rtol=1e-11)
    # Mirror image relabelled counter-clockwise (1, 3, 2): sides (l, k, m), spheres 2 <-> 3;
    # body spin (the rods would map (l, m, k) -> (k, l, m)). Body x-axis kept:
    # (Vx, Vy, Omega) -> (Vx, -Vy, -Omega), torques change sign.
    body = solutions["rpy", "body"]
    swap = [1, 0, 2]
    mir = tj.solve_shape(jnp.asarray(SIDES[:, swap]), jnp.asarray(RATES[:, swap]), tj.Robot(RADIUS, "rpy", "body"))
    np.testing.assert_allclose(np.asarray(mir.power), np.asarray(body.power), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(mir.twist), np.asarray(body.twist) * np.array([1, -1, -1]), rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(np.asarray(mir.torques), -np.asarray(body.torques)[:, [0, 2, 1]], rtol=1e-11, atol=1e-16)


def test_bad_spin_settings_are_refused():
    with pytest.raises(ValueError, match="unknown spin mode 'glued'"):
        tj.Robot(0.1, "rpy", "glued")
    with pytest.raises(ValueError, match="sphere 1 can be fixed to rod 'k' or 'l', got 'm'"):
        tj.RodSpin(("m", "m", "k"))
    with pytest.raises(ValueError, match="one rod per sphere"):
        tj.RodSpin(("l", "m"))
    with pytest.raises(ValueError, match="first-order resistance law"):
        tj.Robot(0.1, "oseen-linear", "body")
    with pytest.raises(ValueError, match="free-spin spheres only"):
        tj.rigid_mobility(jnp.asarray(SIDES[0]), tj.Robot(0.1, "rpy", "body"))
    assert tj.Robot(0.1, "rpy", "rod").with_radius(0.2).spin == tj.RodSpin()


def test_gait_file_keeps_the_spin_mode(tmp_path):
    for spin in (tj.RodSpin(("k", "m", "m")), tj.BodySpin(frame="mean"), tj.BodySpin()):
        robot = tj.Robot(0.1, "rpy", spin)
        path = tj.save_gait(tmp_path / "g.json", tj.isosceles_gait(0.1), robot)
        back = tj.load_gait(path).robot
        assert back.spin == robot.spin and back.model == robot.model


@pytest.fixture(scope="module")
def gaits():
    """The seed's four gaits at eps = 0.1, and the same at eps = 0.01 (one batch shape: one
    compiled per-period kernel per spin mode)."""
    big = tj.stack_gaits([padded(f(0.1)) for f in tj.SEED_GAITS.values()])
    return big, tj.Gait(big.mean, 0.1 * big.cos, 0.1 * big.sin)


@pytest.fixture(scope="module")
def summaries(gaits):
    out = {}
    for spin in ("body", "rod"):
        robot = tj.Robot.from_delta(0.1, "rpy", spin=spin)
        out[spin] = [tj.period_summary(g, robot) for g in gaits]
    return out


def test_net_motion_and_simulate_with_body_spin(gaits, summaries):
    robot = tj.Robot.from_delta(0.1, "rpy", spin="body")
    s = summaries["body"][0]
    assert np.all(np.asarray(s.error) < 1e-10) and np.all(np.asarray(s.mean_power) > 0)
    # The mirror-symmetric isosceles gait: no rotation, no sideways motion.
    np.testing.assert_allclose(np.asarray(s.net[0, 1:]), 0.0, atol=1e-15)
    assert float(s.net[0, 0]) > 0
    # The trajectory (diffrax) closes on the per-period map after one period.
    g = jax.tree_util.tree_map(lambda x: x[3], gaits[0])
    traj = tj.simulate(g, robot, periods=1, samples_per_period=8)
    np.testing.assert_allclose(np.asarray(traj.poses[-1]), np.asarray(s.net[3]), atol=1e-9)


def test_body_spin_in_the_rods_mean_frame_is_the_same_for_every_labelling(gaits, summaries):
    """The body frame follows sphere 1 (CONVENTIONS.md), so with `"body"` spin relabelling the
    spheres changes the motion: the mirror-symmetric isosceles gait, which does not turn with
    sphere 1 on its axis, turns with sphere 2 or 3 there. Glued to the rods' mean orientation
    (`BodySpin(frame="mean")`), every labelling and the mirror image give the same motion
    (the rotation sign-flipped in the mirror), the same power, and no rotation for the
    isosceles gait."""
    big = gaits[0]
    mean = tj.Robot.from_delta(0.1, "rpy", spin=tj.BodySpin(frame="mean"))
    ref = tj.period_summary(big, mean)
    net, power = np.asarray(ref.net), np.asarray(ref.mean_power)
    size = lambda n: np.hypot(n[:, 0], n[:, 1])  # noqa: E731  (the body frame turns with the labels)
    scale = np.abs(net).max()
    for other, sign in ((big.relabelled(1), 1), (big.relabelled(2), 1), (big.mirrored(), -1)):
        s = tj.period_summary(other, mean)
        np.testing.assert_allclose(np.asarray(s.net)[:, 2], sign * net[:, 2], atol=1e-12 * scale)
        np.testing.assert_allclose(size(np.asarray(s.net)), size(net), atol=1e-12 * scale)
        np.testing.assert_allclose(np.asarray(s.mean_power), power, rtol=1e-12)
        assert abs(float(s.net[0, 2])) < 1e-14 * scale
    body = tj.Robot.from_delta(0.1, "rpy", spin="body")
    assert abs(float(summaries["body"][0].net[0, 2])) < 1e-14 * scale
    turned = np.asarray(tj.net_motion(big.relabelled(1), body))
    assert abs(turned[0, 2]) > 0.1 * abs(net[0, 0])  # not rounding: a rotation of the order of the motion
    assert not np.allclose(size(turned), size(np.asarray(summaries["body"][0].net)), rtol=1e-6)


def test_small_amplitude_theory_with_rod_spin(gaits, summaries):
    """Connection, curvature and metric for this mode: the theory is second order in the
    amplitude, so at eps = 0.01 it gives the per-period map and the power to ~1%."""
    robot = tj.Robot.from_delta(0.1, "rpy", spin="rod")
    s = summaries["rod"][1]
    th = tj.small_amplitude(gaits[1], robot)
    np.testing.assert_allclose(np.asarray(th.net), np.asarray(s.net), rtol=0.03, atol=3e-4 * np.abs(np.asarray(s.net)).max())
    np.testing.assert_allclose(np.asarray(th.mean_power), np.asarray(s.mean_power), rtol=1e-3)


def test_cli_refuses_a_constrained_spin_with_the_first_order_model(capsys):
    from trijax._app._cli import main

    assert main(["simulate", "--spin", "body", "--model", "oseen-linear"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--spin" in err and "first-order resistance law" in err


def test_cli_spin_names_build_the_robots_spin_modes():
    from trijax._app._cli import _make_robot, _structure_words, build_parser

    for name, spin in (("free", tj.FreeSpin()), ("body", tj.BodySpin()), ("body-mean", tj.BodySpin(frame="mean")),
                       ("rod", tj.RodSpin())):
        args = build_parser().parse_args(["simulate", "--spin", name])
        assert _make_robot(args).spin == spin, name
    for argv in (["--rods", "k,m,m"], ["--spin", "rod", "--rods", "k, m ,m"]):
        assert _make_robot(build_parser().parse_args(["simulate", *argv])).spin == tj.RodSpin(("k", "m", "m"))
    # The printed summaries name the spin mode where it is not the default.
    words = {"free": "", "body": ", spin body", "body-mean": ", spin body (rods' mean frame)",
             "rod": ", spin rod (rods l, m, k)"}
    for name, text in words.items():
        assert _structure_words(_make_robot(build_parser().parse_args(["simulate", "--spin", name]))) == text


def test_side_angle_rates_against_finite_differences():
    """The rod rates of `"rod"` spin (closed form in the solve) against central differences
    of the side angles of the body-frame geometry."""
    from trijax._core._solve import _side_angle_rates

    def angles(s):
        rho = np.asarray(tj.body_positions(jnp.asarray(s)))
        return np.unwrap([np.arctan2(*(rho[..., b, :] - rho[..., a, :])[..., ::-1].T) for a, b in SIDE_ENDS], axis=0)

    h = 1e-6
    fd = (angles(SIDES + h * RATES) - angles(SIDES - h * RATES)) / (2 * h)  # (side, shape)
    got = np.asarray(_side_angle_rates(tuple(SIDES.T), tuple(RATES.T)))
    np.testing.assert_allclose(got, fd, rtol=1e-7, atol=1e-9)


class _StrongRotlet(tj.Oseen):
    """Oseen with a rotlet coupling 40 times too strong: translationally definite, its grand
    mobility is not (unregistered: no `name` of its own)."""

    def rotation_blocks(self, r, radius):
        c_self, c_rt, c_rr = super().rotation_blocks(r, radius)
        return c_self, 40.0 * c_rt, c_rr


def test_validation_checks_the_grand_mobility_for_constrained_spins():
    gait = tj.isosceles_gait(0.1)
    robot = tj.Robot(0.2, _StrongRotlet(), "body")
    tj.validate(gait, robot.with_spin("free"))  # free spheres need only the translational block
    with pytest.raises(ValueError, match="grand mobility \\(spheres with spin 'body'\\) is not positive definite"):
        tj.validate(gait, robot)
    tj.validate(gait, tj.Robot(0.2, "oseen", "body"))
