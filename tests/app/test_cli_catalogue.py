"""Every flag of every subcommand with bad values: a one-line error naming the flag, never
a traceback (issue 11, item 3); genuine bugs keep their traceback and ask to be reported.

All in-process (`trijax._app._cli.main`): every case is refused before anything is
compiled or written, so the whole catalogue costs about a second."""

import json
import os

import numpy as np

import trijax as tj
from trijax._app import _cli
from trijax._app._cli import build_parser, main

NAN_INF_TEXT = ["nan", "inf", "-inf", "text", ""]
HUGE_INT = str(10**30)


def catalogue(tmp):
    """`(subcommand, argv after it, the flag the message must name)`."""
    a_file = os.path.join(tmp, "a_file")
    with open(a_file, "w") as f:
        f.write("not a folder, not a gait")
    not_json = os.path.join(tmp, "bad.json")
    with open(not_json, "w") as f:
        f.write("{ not json")
    no_gait = os.path.join(tmp, "nogait.json")
    with open(no_gait, "w") as f:
        json.dump({"hello": 1}, f)
    gait2 = tj.save_gait(os.path.join(tmp, "g2.json"), tj.generic_gait(0.1).with_harmonics(2), tj.Robot(0.1, "rpy"))
    batch = tj.save_gait(os.path.join(tmp, "batch.npz"), tj.stack_gaits([tj.generic_gait(0.1)] * 2))
    configs = {}
    for name, text in {"missing_key": '{"strats": 4}', "bad_value": '{"starts": 0}', "bad_type": '{"zero_rotation": 1}',
                       "a_list": "[1, 2]", "bad_choice": '{"model": "navier"}', "bad_bool": '{"starts": true}',
                       "broken": "{", "bad_mean": '{"mean": [1, 1]}', "toml.toml": "starts = = 3"}.items():
        path = os.path.join(tmp, name if name.endswith(".toml") else name + ".json")
        with open(path, "w") as f:
            f.write(text)
        configs[name] = path
    unwritable = "/proc/trijax-no/out"
    cases = []

    def add(cmd, flag, values, extra=(), name=None):
        for v in values:
            cases.append((cmd, [*extra, f"{flag}={v}" if v == "" or v.startswith("-") else flag,
                                *([] if v == "" or v.startswith("-") else [v])], name or flag))

    # global
    cases.append((None, ["--no-compile-cache=1", "simulate"], "--no-compile-cache"))
    # simulate
    S = "simulate"
    add(S, "--gait", [os.path.join(tmp, "missing.json"), tmp, a_file, not_json, no_gait, batch])
    add(S, "--eps", ["0", "-0.1", "1", "1.5", "1e300", *NAN_INF_TEXT])
    add(S, "--model", ["navier", ""])
    add(S, "--spin", ["glued", ""])
    add(S, "--rods", ["m,m,k", "k,l", "x,y,z", ""])
    cases.append((S, ["--spin", "body", "--rods", "k,l,m"], "--rods"))
    add(S, "--radius", ["0", "-1", "1e300", *NAN_INF_TEXT])
    add(S, "--delta", ["0", "-1", "1e300", *NAN_INF_TEXT])
    add(S, "--periods", ["0", "-5", "1.5", "text", "nan", HUGE_INT, "10000000"])
    add(S, "--nodes", ["0", "-8", "10", "4", "text", "nan", HUGE_INT])
    add(S, "--out", [a_file, unwritable])
    add(S, "--units", ["um,Hz", "10um", "30Hz", "10parsec,30Hz", "-1um,30Hz", "nanum,30Hz", "10um,30Hz,10um", "text",
                       "R=10um,L=1mm,f=3Hz"])
    cases.append((S, ["--no-plot=1"], "--no-plot"))
    cases.append((S, ["--radius", "0.1", "--delta", "0.1"], "--delta"))
    # optimize
    O = "optimize"
    add(O, "--objective", ["fastest", ""])
    add(O, "--direction", ["90", "-7", *NAN_INF_TEXT])
    cases.append((O, ["--direction", "1.0"], "--direction"))  # not speed-along
    for flag in ("--zero-rotation", "--no-translation", "--free-mean", "--resume", "--no-plot", "--quiet"):
        cases.append((O, [f"{flag}=1"], flag))
    cases.append((O, ["--no-translation"], "--no-translation"))  # contradicts the moving objective
    add(O, "--target-omega", ["1e9", *NAN_INF_TEXT])
    cases.append((O, ["--zero-rotation", "--target-omega", "0.01"], "--target-omega"))
    add(O, "--target-radius", ["0", "1e300", *NAN_INF_TEXT])
    add(O, "--min-speed", ["0", "-1", "1e9", *NAN_INF_TEXT])
    add(O, "--tol", ["0", "-1", "2", *NAN_INF_TEXT])
    add(O, "--model", ["navier"])
    add(O, "--spin", ["glued"])
    add(O, "--rods", ["m,m,k"])
    add(O, "--radius", ["0", "-1", "1e300", "0.6", *NAN_INF_TEXT])
    add(O, "--delta", ["0", "-1", "1e300", "0.45", *NAN_INF_TEXT])
    add(O, "--units", ["um,Hz", "10um", "0um,30Hz"])
    add(O, "--eps-max", ["0", "-0.1", "1", "0.5", "1e300", *NAN_INF_TEXT])
    add(O, "--harmonics", ["0", "-1", "1.5", "text", "nan", "100000", HUGE_INT])
    add(O, "--mean", ["1,1", "a,b,c", "1,1,-1", "1,1,nan", "1,1,1e300", "1,1,0", "1,1,1.9", ""])
    add(O, "--gap", ["-1", "1e300", "0.9", *NAN_INF_TEXT])
    add(O, "--margin", ["-0.1", "1", "0.9", *NAN_INF_TEXT])
    for flag in ("--starts", "--steps", "--patience", "--al-every", "--checkpoint-every", "--refine-top"):
        add(O, flag, ["0", "-1", "1.5", "text", "nan", HUGE_INT])
    add(O, "--starts", ["1000000000"])  # out-of-memory sized: refused with an estimate
    add(O, "--steps", ["2000000000"])
    add(O, "--refine-steps", ["-1", "1.5", "text", HUGE_INT])
    add(O, "--seed", ["-1", "1.5", "text", str(2**64)])
    add(O, "--nodes", ["0", "10", "4", "text", HUGE_INT])
    add(O, "--optimizer", ["sgd"])
    add(O, "--evaluator", ["oracle"])
    cases.append((O, ["--evaluator", "seed", "--mean", "1,1,1.2"], "--evaluator"))
    for flag in ("--lr", "--learning-rate", "--init-scale", "--gtol", "--mu0", "--mu-max"):
        add(O, flag, ["0", "-1", "1e301", *NAN_INF_TEXT])
    add(O, "--ftol", ["0", "1.5", "nan"])
    add(O, "--mu-growth", ["0.5", "nan", "text"])
    cases.append((O, ["--mu-max", "1"], "--mu-max"))  # below mu0
    cases.append((O, ["--warm-start=1"], "--warm-start"))
    cases.append((O, ["--no-warm-start=1"], "--warm-start"))
    add(O, "--init", [os.path.join(tmp, "missing.json"), tmp, a_file, not_json, no_gait, batch])
    cases.append((O, ["--init", gait2, "--harmonics", "1"], "--harmonics"))
    cases.append((O, ["--init", gait2, "--free-mean"], "--init"))
    add(O, "--config", [os.path.join(tmp, "missing.json"), tmp, *configs.values()])
    add(O, "--out", [a_file, unwritable])
    # navigate (--target is required: every case gives one)
    N, T = "navigate", ["--target", "0.001,0"]
    cases.append((N, [], "--target"))  # missing
    add(N, "--target", ["1,2,3,4", "1", "a,b", "1,nan", "1,inf,0", ""], extra=())
    add(N, "--start", ["0,0", "a,b,c", "0,0,nan", ""], extra=T)
    add(N, "--periods", ["0", "-1", "1.5", "text", HUGE_INT], extra=T)
    add(N, "--objective", ["fastest", ""], extra=T)
    add(N, "--base", ["1,1", "1,1,-1", "a,b,c"], extra=T)
    add(N, "--eps", ["0", "-0.1", "0.5", "0.4", *NAN_INF_TEXT], extra=T)  # 0.4: beyond the valid triangles
    add(N, "--turn-radius", ["0", "-1", *NAN_INF_TEXT], extra=T)
    add(N, "--model", ["navier"], extra=T)
    add(N, "--spin", ["glued"], extra=T)
    add(N, "--rods", ["k,l"], extra=T)
    cases.append((N, [*T, "--spin", "free", "--rods", "k,l,m"], "--rods"))
    add(N, "--radius", ["0", "-1", *NAN_INF_TEXT], extra=T)
    add(N, "--delta", ["0", "-1", *NAN_INF_TEXT], extra=T)
    add(N, "--units", ["um,Hz", "10um"], extra=T)
    cases.append((N, [*T, "--units", "L=100um,f=30Hz"], "--units"))  # without --feedback
    for flag in ("--starts", "--steps", "--feedback", "--seed"):
        add(N, flag, ["-1", "1.5", "text", HUGE_INT], extra=T)
    add(N, "--starts", ["0"], extra=T)
    add(N, "--steps", ["0"], extra=T)
    cases.append((N, [*T, "--starts", "4096", "--periods", "100000"], "--periods"))  # refused with an estimate
    for flag in ("--lr", "--learning-rate", "--tol-position", "--tol-angle"):
        add(N, flag, ["0", "-1", *NAN_INF_TEXT], extra=T)
    add(N, "--out", [a_file, unwritable], extra=T)
    for flag in ("--no-plot", "--no-animation", "--quiet"):
        cases.append((N, [*T, f"{flag}=1"], flag))
    return cases


def every_flag():
    parser = build_parser()
    flags = {(None, o) for a in parser._actions for o in a.option_strings if o not in ("-h", "--help")}
    sub = next(a for a in parser._actions if a.choices and "simulate" in a.choices)
    for name, p in sub.choices.items():
        flags |= {(name, o) for a in p._actions for o in a.option_strings if o not in ("-h", "--help")}
    return flags


def run(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
    return code, capsys.readouterr()


def test_every_flag_with_bad_values_is_one_line_naming_it(tmp_path, capsys):
    cases = catalogue(str(tmp_path))
    covered = {(cmd, flag) for cmd, _, flag in cases}
    covered |= {("optimize", "--no-warm-start")}  # the same action as --warm-start
    missing = every_flag() - covered
    assert not missing, f"flags without a bad-value case: {sorted(map(str, missing))}"
    bad = []
    for cmd, args, flag in cases:
        out = str(tmp_path / "out")
        argv = ["--no-compile-cache"] + ([cmd] if cmd else []) + list(args)
        if cmd and "--out" not in args:
            argv += ["--out", out]
        code, cap = run(argv, capsys)
        lines = [line for line in cap.err.splitlines() if line.strip()]
        if not (code == 2 and len(lines) == 1 and flag in lines[0] and "Traceback" not in cap.err
                and not cap.out and not os.path.exists(out)):
            bad.append((argv[1:], code, cap.err[-300:], cap.out[-200:]))
    assert not bad, f"{len(bad)} of {len(cases)} cases misbehaved, e.g. {bad[:5]}"
    assert len(cases) > 250


def test_memory_refusal_states_an_estimate(tmp_path, capsys):
    code, cap = run(["--no-compile-cache", "optimize", "--starts", "1000000000", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "--starts" in cap.err and "GB of memory (estimate)" in cap.err
    code, cap = run(["--no-compile-cache", "simulate", "--periods", "10000000", "--out", str(tmp_path / "s")], capsys)
    assert code == 2 and "--periods" in cap.err and "GB of memory (estimate)" in cap.err


def test_a_bug_keeps_its_traceback_and_asks_for_a_report(tmp_path, capsys, monkeypatch):
    def broken(args):
        return 1 / 0

    monkeypatch.setattr(_cli, "_simulate_gait", broken)
    code, cap = run(["--no-compile-cache", "simulate", "--out", str(tmp_path)], capsys)
    assert code == 70
    assert "Traceback" in cap.err and "ZeroDivisionError" in cap.err and "please report" in cap.err


def test_defaults_have_one_source():
    """The command line's defaults are the API's: OptimizeConfig's fields and the keyword
    defaults of Problem and GaitSpace."""
    import inspect

    defaults = _cli._api_defaults()
    config = tj.OptimizeConfig()
    for name in ("starts", "steps", "learning_rate", "refine_top", "seed", "gtol", "nodes"):
        assert defaults[name] == getattr(config, name)
    assert defaults["tol"] == inspect.signature(tj.Problem.__init__).parameters["tol"].default
    assert defaults["eps_max"] == inspect.signature(tj.GaitSpace.__init__).parameters["eps_max"].default
    args = build_parser().parse_args(["optimize"])
    _cli._resolve(args, None)
    assert args.starts == config.starts and args.learning_rate == config.learning_rate
    assert args.objective == tj.Problem().objective.name and list(args.mean) == [1.0, 1.0, 1.0]


def test_config_file_round_trip_and_precedence(tmp_path):
    """A written config.json (JSON, and the same as TOML) gives back the same options; flags
    override the file, the file overrides an --init file, which overrides the defaults."""
    parser = build_parser()
    opt = next(a for a in parser._actions if a.choices and "optimize" in a.choices).choices["optimize"]
    first = parser.parse_args(["optimize", "--starts", "7", "--lr", "0.01", "--zero-rotation", "--mean", "1,1.1,0.9",
                               "--no-warm-start", "--units", "10um,30Hz", "--model", "oseen"])
    _cli._resolve(first, opt)
    record = _cli._options_record(first)
    (tmp_path / "config.json").write_text(json.dumps(record))
    toml = "\n".join(f"{k} = {json.dumps(v)}" for k, v in record.items())
    (tmp_path / "config.toml").write_text(toml)
    for name in ("config.json", "config.toml"):
        again = parser.parse_args(["optimize", "--config", str(tmp_path / name)])
        _cli._resolve(again, opt)
        assert _cli._options_record(again) == record
    over = parser.parse_args(["optimize", "--config", str(tmp_path / "config.json"), "--starts", "9"])
    _cli._resolve(over, opt)
    assert over.starts == 9 and over.learning_rate == 0.01 and over.warm_start is False
    gait = tj.generic_gait(0.1).with_harmonics(3)
    path = tj.save_gait(tmp_path / "g.json", tj.Gait((1.0, 1.2, 1.1), gait.cos, gait.sin), tj.Robot(0.05, "stokes"))
    init = parser.parse_args(["optimize", "--init", str(path)])
    init_gait, init_robot = _cli._resolve(init, opt)
    assert init.harmonics == 3 and init.mean == [1.0, 1.2, 1.1] and init_robot.model.name == "stokes"
    assert np.array_equal(init_gait.cos, gait.cos) and np.array_equal(init_gait.sin, gait.sin)  # the file's gait
    assert _cli._make_robot(init, fallback=init_robot) is init_robot
    both = parser.parse_args(["optimize", "--init", str(path), "--config", str(tmp_path / "config.json"),
                              "--harmonics", "4"])
    _cli._resolve(both, opt)
    assert both.harmonics == 4 and both.mean == [1.0, 1.1, 0.9]  # flag > config > init


def test_init_gait_is_start_zero_exactly():
    """The warm start reproduces the file's gait exactly inside the amplitude box, and the
    same shape at 98% of it outside (the inverse of the space's map, checked through it)."""
    from trijax._optim._optimize import _init_coef

    robot = tj.Robot(0.1, "rpy")
    space = tj.GaitSpace(robot, harmonics=3, eps_max=0.2)
    gait = tj.generic_gait(0.12).with_harmonics(2)
    back = space.gait({"coef": _init_coef(space, gait)})
    np.testing.assert_allclose(back.cos[..., :2], gait.cos, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(back.sin[..., 2], 0.0, atol=1e-15)
    big = tj.generic_gait(0.35)  # outside eps_max = 0.2
    shrunk = space.gait({"coef": _init_coef(space, big)})
    c, s = np.asarray(big.cos), np.asarray(big.sin)
    coef = np.concatenate([c, s], -1)
    back = np.concatenate([np.asarray(shrunk.cos)[..., : big.harmonics], np.asarray(shrunk.sin)[..., : big.harmonics]], -1)
    finite = np.abs(coef) > 1e-9
    ratio = back[finite] / coef[finite]
    assert np.ptp(ratio) < 1e-12 and 0 < ratio[0] < 0.2 / 0.35 + 1e-12  # the same shape, scaled down
    assert float(shrunk.amplitude()) < 0.2
    # Gaits of the space itself up against the edge: at these raw scales the largest side's
    # `tanh` is the double just below 1 (or 1), where `arctanh` was infinite; exact, or 98%.
    raw = _init_coef(space, gait)
    for scale in (20.0, 25.85, 25.95, 26.75, 26.9, 40.0):
        edge = space.gait({"coef": raw * scale})
        coef = np.asarray(_init_coef(space, edge))
        assert np.all(np.isfinite(coef)), scale
        rel = float(np.max(np.asarray(space.amplitude_bound(edge.cos, edge.sin) / (0.2 * edge.mean))))
        back = space.gait({"coef": coef})
        if rel < 1:
            np.testing.assert_allclose(back.cos, edge.cos, rtol=1e-12, atol=1e-15)
        else:
            assert float(back.amplitude()) < 0.2
