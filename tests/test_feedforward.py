"""The model-based motor feedforward (derive/model/feedforward.py, TSA_FEEDFORWARD): off it is the
paper's cascade bit for bit; its generated functions against the model's other functions;
the C's rate against the functions; its guards; and the closed loop on an ideal plant."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from derive.generate import generate
from derive.model import plant_numbers as PN
from derive.model import symbols as S
from derive.model import tsa
from derive.params import ParamsError, load, parse
from validate.experiments import runner
from validate.experiments.scenarios import SCENARIOS
from validate.loop.binding import CController
from validate.loop.sil import load_python_model

from .conftest import PARAMS, ROOT, variant_doc, write_params

GEN = ROOT / "generated"
# generated/ is the bundle of paper_auto.toml (the paper's hardware, synthesized gains).
from derive.synthesis.resolve import resolve  # noqa: E402

P = resolve(load(PARAMS / "paper_auto.toml"))


@pytest.fixture(scope="module")
def py():
    return load_python_model(GEN)


@pytest.fixture(scope="module")
def no_deadband(tmp_path_factory):
    """A bundle without the deadband compensator, so that C4's command is k_ps (f - f_hat) + feedforward."""
    d = tmp_path_factory.mktemp("ff-nodeadband")
    p = load(
        write_params(d / "nodb.toml", variant_doc(**{"control.deadband": 0.0, "control.deadband_h": 0.0}))
    )
    generate(p, d / "gen")
    return p, d / "gen"


def test_params_key_defaults_off_and_rejects_non_bool():
    assert P.control.feedforward is False
    doc = variant_doc(**{"control.feedforward": True})
    assert parse(doc).control.feedforward is True
    with pytest.raises(ParamsError, match=r"control.feedforward = 'yes'.*true or false"):
        parse(variant_doc(**{"control.feedforward": "yes"}))


def test_transmission_at_length_equals_transmission_at_motor_angle():
    values = {S.l_u: 0.0418, S.r_s: 2e-4}
    h_len = sp_lambdify(tsa.transmission_at_length(S.l_s).subs(values), S.l_s)
    h_ang = sp_lambdify(tsa.transmission(S.theta_s).subs(values), S.theta_s)
    l_of = sp_lambdify(tsa.string_length(S.theta_s).subs(values), S.theta_s)
    for th in np.linspace(1.0, 150.0, 40):
        assert h_len(l_of(th)) == pytest.approx(h_ang(th), rel=1e-12)


def sp_lambdify(expr, sym):
    import sympy as sp

    return sp.lambdify(sym, expr, "math")


def test_feedforward_functions_match_the_model_at_the_setpoint(py, rng):
    """lambda(q) - F(tau(q, qd, qdd), q)[:, col] / K_L from the libm-trig model functions."""
    lam, tau_id, fm = (
        py.load("triad_lambda"),
        py.load("triad_inverse_dynamics"),
        py.load("triad_force_matrix"),
    )
    ffs = [py.load(f"triad_feedforward_col{i + 1}") for i in range(3)]
    for _ in range(50):
        q, qd, qdd = rng.uniform(-0.3, 0.3, 2), rng.normal(0, 0.5, 2), rng.normal(0, 2, 2)
        F = np.array(fm(q, np.array(tau_id(q, qd, qdd)).ravel())[0])
        lq = np.array(lam(q)).ravel()
        for col in range(3):
            length, h, force = (
                np.array(v).ravel() for v in ffs[col](q, qd, qdd, P.string.f_min, np.zeros(2))
            )
            np.testing.assert_allclose(force, F[:, col], rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(length, lq - F[:, col] / P.string.stiffness, rtol=0, atol=1e-12)
            wound = length < P.string.unwound_length
            assert np.all(h[~wound] == 0)  # past l_u: the guard
            theta_s = np.sqrt(P.string.unwound_length**2 - length[wound] ** 2) / P.string.radius
            h_ref = np.array([float(py.load("tsa_transmission")(t)) for t in theta_s])
            np.testing.assert_allclose(h[wound], h_ref, rtol=1e-9)


def _sequence(rng, steps):
    q0 = rng.uniform(-0.2, 0.2, 2)
    motor = rng.uniform(60.0, 100.0, 3)
    for k in range(steps):
        q = q0 + 0.05 * np.sin(0.01 * k + np.arange(2))
        motor = motor + rng.uniform(-0.2, 0.2, 3)
        yield (
            q,
            0.5 * np.cos(0.01 * k + np.arange(2)),
            rng.normal(0, 1, 2),
            q + rng.normal(0, 0.005, 2),
            rng.normal(0, 0.2, 2),
            rng.uniform(3.0 if k == 0 else 2.5, 8.0, 3),
            motor.copy(),
        )  # tensioned at k = 0


def test_off_is_the_paper_cascade_bit_for_bit(tmp_path, rng):
    """control.feedforward = true built with TSA_FEEDFORWARD=0, and the paper's bundle
    (feedforward off by default): identical outputs, bit for bit."""
    p = load(write_params(tmp_path / "on.toml", variant_doc(**{"control.feedforward": True})))
    generate(p, tmp_path / "gen")
    generate(load(PARAMS / "paper.toml"), tmp_path / "paper")
    paper = CController(tmp_path / "paper" / "c")
    forced_off = CController(tmp_path / "gen" / "c", overrides={"TSA_FEEDFORWARD": False})
    on = CController(tmp_path / "gen" / "c")
    assert (
        paper.lib.tsa_controller_size() == forced_off.lib.tsa_controller_size() < on.lib.tsa_controller_size()
    )
    differs = 0
    for x in _sequence(rng, 2000):
        a, b, c = paper.step(*x), forced_off.step(*x), on.step(*x)
        assert a.motor_command.tobytes() == b.motor_command.tobytes()
        assert (a.torque.tobytes(), a.force_setpoint.tobytes(), a.faults) == (
            b.torque.tobytes(),
            b.force_setpoint.tobytes(),
            b.faults,
        )
        differs += not np.array_equal(a.motor_command, c.motor_command)
    assert differs > 1900  # and the switch does something


def test_c_feedforward_rate_is_the_target_lengths_rate_over_h(no_deadband, rng):
    """Without the deadband, command(on) - command(off) = -(l_k - l_{k-1}) / (dt h(l_k)) for the
    column C3 selected, from the generated Python functions (until a clamp)."""
    p, out = no_deadband
    py = load_python_model(out)
    ffs = [py.load(f"triad_feedforward_col{i + 1}") for i in range(3)]
    on, off = CController(out / "c", overrides={"TSA_FEEDFORWARD": True}), CController(out / "c")
    prev = None
    checked = 0
    for x in _sequence(rng, 400):
        q, qd, qdd = x[:3]
        a, b = on.step(*x), off.step(*x)
        assert a.faults == b.faults == 0
        col = int(np.argmin(np.abs(a.force_setpoint - p.string.f_min)))  # column i holds string i at f_min
        assert a.force_setpoint[col] == p.string.f_min
        length, h, _ = (
            np.array(v).ravel()
            for v in ffs[col](
                np.clip(q, -PN.trig_range(p), PN.trig_range(p)), qd, qdd, p.string.f_min, np.zeros(2)
            )
        )
        if prev is not None and prev[0] == col:
            live = h > PN.h_min(p)  # below it the C gives no feedforward (its guard)
            expected = np.where(live, -(length - prev[1]) * p.control.rate / np.where(live, h, 1.0), 0.0)
            free = (np.abs(a.motor_command) < p.motor.max_velocity) & (
                np.abs(b.motor_command) < p.motor.max_velocity
            )
            np.testing.assert_allclose(
                (a.motor_command - b.motor_command)[free], expected[free], rtol=1e-9, atol=1e-9
            )
            checked += int(free.sum())
        prev = (col, length)
    assert checked > 250


def test_guard_keeps_outputs_finite_as_h_goes_to_zero(tmp_path):
    """Setpoints that put the target lengths at and past the unwound length (h -> 0), and hostile
    magnitudes: every output finite; a fault still latches and zeroes the commands."""
    p = load(write_params(tmp_path / "on.toml", variant_doc(**{"control.feedforward": True})))
    generate(p, tmp_path / "gen")
    py = load_python_model(tmp_path / "gen")
    f1 = py.load("triad_feedforward_col1")
    hs = []
    for roll in np.linspace(0.0, 0.8, 81):  # lambda of one string grows towards and past l_u
        length, h, _ = (
            np.array(v).ravel()
            for v in f1(np.array([roll, 0.0]), np.zeros(2), np.zeros(2), P.string.f_min, np.zeros(2))
        )
        assert np.all(np.isfinite(length)) and np.all(np.isfinite(h)) and np.all(h >= 0)
        hs.append(h)
    hs = np.array(hs)
    assert hs.min() == 0.0 and hs.max() > 0  # the sweep crosses l_u: the guard engages
    for qdd in (1e6, -1e6, 1e300):  # lengths far below zero: still finite
        _, h, _ = (
            np.array(v).ravel()
            for v in f1(np.zeros(2), np.zeros(2), np.array([qdd, qdd]), P.string.f_min, np.zeros(2))
        )
        assert np.all(np.isfinite(h)) and np.all(h >= 0) and np.any(h == 0)  # string 1 stays at f_min
    c = CController(tmp_path / "gen" / "c")
    motor = np.full(3, 80.0)
    for roll in np.concatenate([np.linspace(0.0, 0.8, 400), [1e30, -1e30, 3e8]]):
        r = c.step([roll, -roll], [1e6, -1e6], [1e9, 0.0], [0.0, 0.0], [0.0, 0.0], [3.0, 3.0, 3.0], motor)
        assert np.all(np.isfinite(r.motor_command)) and np.all(
            np.abs(r.motor_command) <= p.motor.max_velocity
        )
        assert r.faults == 0
    r = c.step([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [math.nan, 0.0], [0.0, 0.0], [3.0, 3.0, 3.0], motor)
    assert r.faults & 1 and not np.any(r.motor_command)


def test_ideal_plant_strings_follow_their_targets(py):
    """Exact parameters, perfect sensors: after the transient the plant's string lengths follow
    lambda(q) - f/K_L and the tensions their setpoints, far closer than without the feedforward."""
    sc = replace(SCENARIOS["both"], key="ff_ideal")
    pf = runner.tuned_params_file(
        PARAMS / "paper.toml", {"kp": 3000.0, "ki": 0.0, "kd": 50.0}, runner.CACHE / "tests"
    )
    lam = py.load("triad_lambda")
    length_err, force_err = {}, {}
    for on in (False, True):
        r = runner.run(sc, pf, short=True, overrides={"TSA_FEEDFORWARD": on})
        assert r.metrics["faults"] == 0
        log = r.log
        after = log["t"] > sc.settle + 0.5
        l_s = np.sqrt(P.string.unwound_length**2 - (log.stack("motor_angle", 3) * P.string.radius) ** 2)
        q = log.stack("q", 2)
        target = np.array([np.array(lam(qq)).ravel() for qq in q]) - log.stack("fs", 3) / P.string.stiffness
        length_err[on] = np.max(np.abs(l_s - target)[after])
        force_err[on] = np.max(np.abs(log.stack("fs", 3) - log.stack("f", 3))[after])
    assert force_err[True] < 0.1 * force_err[False]
    assert length_err[True] < 0.1 * length_err[False]
    assert force_err[True] < 0.05  # N, against f_min = 3 N


@pytest.mark.parametrize(
    "key, gains",
    [
        ("both", {"kp": 3000.0, "ki": 0.0, "kd": 50.0}),
        ("sim_current", {"kp": 1000.0, "ki": 350.0, "kd": 5.0}),  # current mode: the rate loop's torque
    ],
)
def test_feedforward_cuts_the_error_tenfold_on_an_ideal_plant_without_new_faults(key, gains):
    sc = SCENARIOS[key]
    pf = runner.tuned_params_file(ROOT / sc.params, gains, runner.CACHE / "tests")
    off, on = (
        runner.run(sc, pf, short=True, overrides={"TSA_FEEDFORWARD": v}).metrics for v in (False, True)
    )
    assert on["faults"] == 0 == off["faults"]
    assert max(on["max_abs_error_deg"]) * 10 <= max(off["max_abs_error_deg"])


def test_current_mode_feedforward_builds_strict_and_for_arm(tmp_path):
    import shutil
    import subprocess

    from derive.codegen.toolchain import ARM_FLAGS, STRICT_FLAGS

    p = load(
        write_params(
            tmp_path / "cur.toml",
            {
                **variant_doc(
                    **{
                        "control.output": "current",
                        "control.kps": 19.0,
                        "control.deadband": 0.0,
                        "control.deadband_h": 0.0,
                        "control.feedforward": True,
                    }
                )
            },
        )
    )
    for prec in ("double", "float"):
        from derive.codegen.config import CodegenConfig

        generate(p, tmp_path / prec, CodegenConfig(prec))
        c = tmp_path / prec / "c"
        subprocess.run(
            [
                "gcc",
                *STRICT_FLAGS.split(),
                "-Wconversion",
                "-c",
                str(c / "tsa_controller.c"),
                "-I",
                str(c),
                "-o",
                str(tmp_path / "x.o"),
            ],
            check=True,
        )
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip(
            "arm-none-eabi-gcc not installed (make deps installs it): the host builds passed, the ARM one "
            "did not run"
        )
    c = tmp_path / "float" / "c"
    subprocess.run(
        [
            "arm-none-eabi-gcc",
            *ARM_FLAGS.split(),
            *STRICT_FLAGS.split(),
            "-c",
            str(c / "tsa_controller.c"),
            "-I",
            str(c),
            "-o",
            str(tmp_path / "a.o"),
        ],
        check=True,
    )


@pytest.mark.parametrize(
    "base, changes",
    [
        ("paper.toml", {}),
        ("paper_simulation.toml", {}),  # current mode: the torque and the rate loop
        ("paper_simulation.toml", {"kw": 0.003}),  # and C4's rate damping, referred to the tension's rate
        ("paper.toml", {"soft_start": 0.1}),  # C1's spring fading in after the pretension
        ("paper_simulation.toml", {"soft_start": 0.05}),
    ],
)
def test_c_matches_the_python_reference_with_feedforward(tmp_path, rng, base, changes):
    import tomllib

    from validate.loop.reference import ReferenceController

    doc = tomllib.loads((PARAMS / base).read_text())
    doc["control"] |= {"feedforward": True, **changes}
    p = load(write_params(tmp_path / "ff.toml", doc))
    generate(p, tmp_path / "gen")
    c, ref = CController(tmp_path / "gen" / "c"), ReferenceController(p, load_python_model(tmp_path / "gen"))
    healthy = 0
    for _ in range(4):
        c.init()
        ref.init()
        for x in _sequence(rng, 500):
            a, b = c.step(*x), ref.step(*x)
            assert a.faults == b.faults
            np.testing.assert_allclose(a.motor_command, b.motor_command, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(a.force_setpoint, b.force_setpoint, rtol=1e-9, atol=1e-12)
            healthy += a.faults == 0 and bool(np.any(a.motor_command))
    assert healthy > 1500


def test_float_bundle_feedforward_in_closed_loop(tmp_path):
    """The float bundle (what a Cortex-M4F runs): the feedforward's backward differences of
    lengths near 0.04 m resolve to ~2e-9 m in float; still tenfold on the ideal plant."""
    from derive.codegen.config import CodegenConfig
    from validate.loop.plant import PlantConfig
    from validate.loop.sil import ClosedLoop

    sc = SCENARIOS["both"]
    pf = runner.tuned_params_file(
        PARAMS / "paper.toml", {"kp": 3000.0, "ki": 0.0, "kd": 50.0}, runner.CACHE / "tests"
    )
    p, dout = runner.bundle_for(pf)
    generate(p, tmp_path / "float", CodegenConfig("float"))
    lam = np.array(load_python_model(dout).load("triad_lambda")(np.zeros(2))).ravel()
    errors = {}
    for on in (False, True):
        loop = ClosedLoop(tmp_path / "float", dout, PlantConfig(p), {"TSA_FEEDFORWARD": on})
        assert loop.controller.precision == "float"
        loop.reset(theta=np.zeros(2), theta_s=runner.wound_motor_angles(p, lam))
        log, steps = loop.run(*sc.setpoints(p.control.rate, short=True))
        m = runner.measure(sc, p, log, steps, 1.0, loop.substeps, short=True)
        assert m["faults"] == 0
        errors[on] = max(m["max_abs_error_deg"])
    assert errors[True] * 10 <= errors[False]


@pytest.mark.parametrize("kw", [0.0, 0.003])
def test_current_mode_feedforward_adds_feedback_only_where_c4_has_no_rate_damping(tmp_path, rng, kw):
    """Current mode: with the synthesis' rate damping k_w > 0 in C4 the feedforward is a function of the
    setpoint alone (plant_numbers.rate_bandwidth = 0), so the certified loop is the one that runs: what
    it adds to the command does not depend on the encoder. With k_w = 0 (the paper's C4) it brings its
    own motor rate loop, which does."""
    doc = variant_doc(
        **{
            "control.output": "current",
            "control.kps": 19.0,
            "control.kw": kw,
            "control.deadband": 0.0,
            "control.deadband_h": 0.0,
            "control.feedforward": True,
            "motor.max_current": 1e3,  # no clamp: the commands compared are the linear sums
        }
    )
    p = load(write_params(tmp_path / "cur.toml", doc))
    generate(p, tmp_path / "gen")
    assert (PN.rate_bandwidth(p) == 0.0) == (kw > 0)
    on, off = (CController(tmp_path / "gen" / "c", overrides={"TSA_FEEDFORWARD": v}) for v in (True, False))
    seq = list(_sequence(rng, 300))
    moved = [(*x[:6], x[6] + rng.uniform(-0.05, 0.05, 3)) for x in seq]  # the encoders read otherwise
    added = []
    for run in (seq, moved):
        on.init()
        off.init()
        rows = []
        for x in run:
            a, b = on.step(*x), off.step(*x)
            assert a.faults == 0 == b.faults
            rows.append(np.array(a.motor_command) - np.array(b.motor_command))
        added.append(np.array(rows))
    assert np.any(np.abs(added[0]) > 1e-3)  # the feedforward is on
    gap = np.max(np.abs(added[0] - added[1]))
    if kw > 0:
        assert gap < 1e-9
    else:
        assert gap > 1e-3
