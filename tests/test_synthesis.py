"""Closed-loop linearisation, stability certificate and auto gains (derive/synthesis/).
Cross-checks: the assembled M against CasADi's Jacobians of the step, the one-period map
against a nonlinear integration (scipy), and the certificate against the compiled harness."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate

from derive.functions import build_functions
from derive.params import ParamsError, load, parse
from derive.synthesis.closed_loop import ClosedLoopModel, GainSet, Mismatch
from derive.synthesis.release import handoff, held_state, propagate, transient
from derive.synthesis.resolve import resolve
from validate.experiments import runner
from validate.experiments.scenarios import SCENARIOS
from validate.loop.plant import PlantConfig

from .conftest import PARAMS, ROOT, variant_doc, write_params


@pytest.fixture(scope="module")
def model():
    p = load(PARAMS / "paper.toml")
    return ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})


def test_assembled_matrix_equals_casadi_jacobian(model, rng):
    for _ in range(10):
        th = rng.uniform(-0.1, 0.1, 2)
        g = GainSet(*rng.uniform([50, 500, 0, 20], [2000, 2e4, 5e4, 200]))
        mis = Mismatch(*rng.uniform(0.8, 1.2, 2))
        for col in model.column_candidates(th):
            a, b = model.matrix(th, g, col, mis), model.matrix_casadi(th, g, col, mis)
            assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))


def test_stacked_matrices_are_the_matrices_one_at_a_time(model, rng):
    """ClosedLoopModel.matrices (the radius' one pass over every case) gives, case by case, what matrix()
    gives for that case alone: the same numbers, bit for bit."""
    g = GainSet(268.8, 3486.0, 39617.0, 102.3)
    cases = [
        (th, col, Mismatch(*rng.uniform(0.8, 1.2, 2)))
        for th in [np.zeros(2), *rng.uniform(-0.1, 0.1, (6, 2))]
        for col in model.column_candidates(th)
    ]
    stacked = model.matrices(cases, g)
    assert stacked.shape[0] == len(cases) > 7  # θ = 0: every column a candidate
    for k, (th, col, mis) in enumerate(cases):
        assert np.array_equal(stacked[k], model.matrix(th, g, col, mis))


def test_current_mode_rest_state_depends_on_kps_and_not_on_c1_with_integral_action():
    """The linearisation's cache key (closed_loop.linear_plant): in current mode the equilibrium moves with
    k_ps (the motor's load current is a force error) but, with integral action, not with C1's k_p, k_i, k_d
    or k_omega. Each case solved by a fresh model, so no cache entry is shared."""
    p = load(PARAMS / "paper_simulation.toml")
    assert p.control.output == "current"
    fns = {s.name: s.function for s in build_functions(p)}
    th, mis = np.array([0.06, -0.04]), Mismatch(1.2, 0.8)

    def rest(g: GainSet):
        m = ClosedLoopModel(p, fns)
        x, u, e, *_ = m.linear_plant(th, g, m.column_candidates(th)[0], mis)
        return x, u, e

    base = rest(GainSet(19.0, 3000.0, 3e4, 100.0, 0.01))
    other_c1 = rest(GainSet(19.0, 800.0, 5e3, 20.0, 0.0))
    other_kps = rest(GainSet(40.0, 3000.0, 3e4, 100.0, 0.01))
    for a, b in zip(base, other_c1, strict=True):
        assert np.allclose(a, b, rtol=1e-10, atol=1e-12)
    assert not np.allclose(base[0], other_kps[0], rtol=1e-10, atol=1e-12)
    assert np.array_equal(base[2], np.zeros(2))  # e* = 0 with integral action
    shared = ClosedLoopModel(p, fns)  # one model, its cache: the k_ps change is not served stale
    col = shared.column_candidates(th)[0]
    shared.linear_plant(th, GainSet(19.0, 3000.0, 3e4, 100.0, 0.01), col, mis)
    assert np.allclose(
        shared.linear_plant(th, GainSet(40.0, 3000.0, 3e4, 100.0, 0.01), col, mis)[0],
        other_kps[0],
        rtol=1e-10,
        atol=1e-12,
    )


def test_one_period_map_matches_nonlinear_integration(model):
    """x_{k+1} from scipy's RK45 on the nonlinear plant with the held command, against M's plant rows."""
    th, g = np.array([0.05, -0.03]), GainSet(268.8, 3486.0, 39617.0, 102.3)
    col = model.column_candidates(th)[0]
    x0, v, e, *_ = model.linear_plant(th, g, col, Mismatch())
    M = model.matrix(th, g, col)
    d = np.zeros(M.shape[0])
    d[0], d[4] = 1e-6, 1e-4  # joint roll and one motor angle, small
    mvec = model.plant_vector(Mismatch())
    z = model._state(g, x0, v, e)
    c = np.array(model._ctrl(x0 + d[: model.nx], z, g.vector(), th, np.eye(3)[col], mvec)[0]).ravel()

    def f(t, x):
        return np.array(model._plant(x, c, mvec)[0]).ravel()

    sol = scipy.integrate.solve_ivp(
        f, (0, model.dt), x0 + d[: model.nx], rtol=1e-12, atol=1e-14, method="Radau"
    )
    got = sol.y[:, -1] - x0
    want = (M @ d)[: model.nx]
    assert np.allclose(got, want, rtol=1e-3, atol=1e-3 * np.max(np.abs(want)))


def test_certificate_tells_the_truth_about_printed_and_auto_gains(model):
    printed = load(PARAMS / "paper.toml").control
    g = GainSet(printed.kps, printed.tracking.kp, printed.tracking.ki, printed.tracking.kd)
    assert model.spectral_radius(np.zeros(2), g) > 1  # the harness diverges with them
    cert = json.loads((ROOT / "generated" / "stability.json").read_text())
    assert cert["holds"] and cert["spectral_radius_max"] < 1 and cert["robust"]["holds"]
    assert cert["gains"]["source"] == "auto"
    assert len(cert["points"]) == 2 * (25 - len(cert["grid"]["excluded_outside_stroke_window"]))


def test_auto_gains_hold_the_harness_and_plant_variants(tmp_path):
    """The compiled loop with the auto gains of paper_auto.toml on `both`, against the nominal plant,
    a plant whose drive is a first-order speed lag at the declared bandwidth instead of the PI, and
    plants with K_L 20 % off and no Coulomb friction (plants the synthesis never saw)."""
    pf = PARAMS / "paper_auto.toml"
    r = runner.run(SCENARIOS["both"], pf)
    assert r.metrics["faults"] == 0 and max(r.metrics["max_abs_error_deg"]) <= 0.3
    for key in ("both", "startup_offset"):
        lag = runner.run(SCENARIOS[key], pf, plant=PlantConfig(r.params, drive_first_order=True)).metrics
        assert lag["faults"] == 0 and all(s is not None for s in lag["tracking_switch_s"])
        if key == "both":
            assert max(lag["max_abs_error_deg"]) <= 0.6
            assert lag["max_abs_error_deg"] != r.metrics["max_abs_error_deg"]  # it is another plant
    base = runner.variant(PARAMS / "paper.toml", {}, "plant_base", tmp_path)
    for k in (0.8, 1.2):
        plant = runner.variant(
            base,
            {"string.stiffness": 1000.0 * k, "motor.coulomb_friction": 0.0},
            f"plant_kl{int(k * 100)}",
            tmp_path,
        )
        m = runner.run(SCENARIOS["both"], pf, plant_params_file=plant).metrics
        assert m["faults"] == 0 and max(m["max_abs_error_deg"]) <= 0.6, (k, m["max_abs_error_deg"])


def test_auto_beside_explicit_gains_is_one_line_error(tmp_path):
    doc = variant_doc(**{"control.gains": "auto"})
    with pytest.raises(
        ParamsError,
        match=r"control.gains = 'auto': expected no explicit gains beside it \(remove control.kps",
    ):
        parse(doc, "x.toml")
    f = write_params(tmp_path / "bad.toml", doc)
    proc = subprocess.run(
        [sys.executable, "-m", "derive", "generate", "--params", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "control.kps" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_resolution_is_deterministic_and_cached():
    p = load(PARAMS / "paper_auto.toml")
    a = resolve(p)  # from the cache generate filled
    b = resolve(p, cache=None)  # searched again
    assert a.control == b.control and a.control.resolved


def test_drive_table_reaches_the_plant_and_the_linearisation():
    """[drive] is one source: the harness's plant PI and the synthesis's linearisation both read it."""
    import math

    doc = variant_doc(**{"drive.velocity_bandwidth_hz": 50.0, "drive.integral_corner_hz": 5.0})
    p = parse(doc, "drive.toml")
    kp, ki = PlantConfig(p).drive_gains()
    assert math.isclose(kp, 2 * math.pi * 50.0 * p.motor.inertia / p.motor.torque_constant)
    assert math.isclose(ki, 2 * math.pi * 5.0 * kp)
    assert PlantConfig(load(PARAMS / "paper.toml")).drive_gains()[0] > kp  # the default is 100 Hz
    fns = {s.name: s.function for s in build_functions(p)}
    slow, fast = ClosedLoopModel(p, fns), ClosedLoopModel(load(PARAMS / "paper.toml"), fns)
    g = GainSet(268.8, 3486.0, 39617.0, 102.3)
    assert not np.allclose(slow.matrix(np.zeros(2), g, 0), fast.matrix(np.zeros(2), g, 0))
    with pytest.raises(ParamsError, match=r"drive.velocity_bandwidth_hz = 0"):
        parse(variant_doc(**{"drive.velocity_bandwidth_hz": 0}), "x.toml")


def test_tune_pins_the_synthesized_gains(tmp_path):
    """derive tune on the printed-gains file: a manual-gains copy whose numbers are the auto gains of the
    same hardware (paper_auto.toml), with the certificate as comments; every other key unchanged."""
    out = tmp_path / "pinned.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "derive", "tune", "--params", str(PARAMS / "paper.toml"), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    pinned, auto, printed = load(out), resolve(load(PARAMS / "paper_auto.toml")), load(PARAMS / "paper.toml")
    assert pinned.control.gains == "manual"
    assert (pinned.control.kps, pinned.control.windup, pinned.control.tracking) == (
        auto.control.kps,
        auto.control.windup,
        auto.control.tracking,
    )
    assert pinned.control.kps != printed.control.kps
    assert (pinned.geometry, pinned.string, pinned.motor, pinned.limits) == (
        printed.geometry,
        printed.string,
        printed.motor,
        printed.limits,
    )
    assert "stability: holds" in out.read_text().splitlines()[1]


def test_current_mode_auto_gains_hold_sim_current_and_plant_variants(tmp_path):
    """Current mode (the paper's simulation configuration): the auto gains hold `sim_current` within
    0.3 deg fault-free, the startup from unwound strings with the joint off its setpoint, and plants
    with K_L 20 % off and no Coulomb friction within 0.6 deg. The clamped release (criterion 4) is
    checked against the harness: gains stable in the small that it rejects are lost at startup."""
    from derive.synthesis.criteria import Evaluator, SynthesisConfig, gain_sets
    from derive.synthesis.operating import grid

    pf = runner.auto_params_file(PARAMS / "paper_simulation.toml", tmp_path)
    sc, start = SCENARIOS["sim_current"], SCENARIOS["startup_offset"]
    r = runner.run(sc, pf)
    assert r.metrics["faults"] == 0 and max(r.metrics["max_abs_error_deg"]) <= 0.3, r.metrics[
        "max_abs_error_deg"
    ]
    c = r.params.control
    assert c.kw > 0
    m = runner.run(start, pf).metrics
    assert m["faults"] == 0 and all(s is not None for s in m["tracking_switch_s"])
    for k in (0.8, 1.2):
        plant = runner.variant(
            PARAMS / "paper_simulation.toml",
            {"string.stiffness": 1000.0 * k, "motor.coulomb_friction": 0.0},
            f"sim_plant_kl{int(k * 100)}",
            tmp_path,
        )
        m = runner.run(sc, pf, plant_params_file=plant).metrics
        assert m["faults"] == 0 and max(m["max_abs_error_deg"]) <= 0.6, (k, m["max_abs_error_deg"])
    cfg = SynthesisConfig()
    model = ClosedLoopModel(r.params, {s.name: s.function for s in build_functions(r.params)})
    points = grid(model, cfg)
    ev = Evaluator(model, points, cfg)
    assert ev.large_signal_ok(*gain_sets(r.params, c.kps, c.tracking.kd / 3, cfg))
    windup, tracking = gain_sets(r.params, 40.0, 34.0, cfg)  # stable in the small, lost in the large
    assert max(model.spectral_radius(th, g) for th in points for g in (windup, tracking)) < 1
    assert not ev.large_signal_ok(windup, tracking)
    ov = {
        "TSA_KPS": tracking.kps,
        "TSA_KW": tracking.kw,
        **{
            f"TSA_{name}_{k.upper()}": getattr(g, k)
            for name, g in (("TRACKING", tracking), ("WINDUP", windup))
            for k in ("kp", "ki", "kd")
        },
    }
    lost = runner.run(start, pf, overrides=ov).metrics
    assert lost["faults"] != 0 or max(lost["max_abs_error_deg"]) > 5


def test_kinematic_motor_rate_is_the_rate_that_holds_the_tensions():
    """The cascade's current-mode motor_rate, -(J_Λ θ̇)/h, against finite differences: moving the joint
    at θ̇ and the motors at that rate leaves K_L (λ(θ) − l_s(θ_s)) unchanged to first order."""
    from derive.functions.common import ModelSX
    from derive.functions.controller import build as build_controller

    p = load(PARAMS / "paper_simulation.toml")
    fns = {s.name: s.function for s in build_functions(p)}
    cascade = {s.name: s.function for s in build_controller(ModelSX.build(p))}["triad_cascade"]
    lam, ls = fns["triad_lambda"], fns["tsa_string_length"]
    th, thd, ts = np.array([0.08, -0.05]), np.array([0.7, -0.4]), np.array([40.0, 55.0, 70.0])
    out = cascade(th, thd, np.zeros(2), ts, p.string.f_min, np.zeros(2))
    rate = np.array(out[4]).ravel()
    dt = 1e-7

    def tension(t):
        return np.array(lam(th + thd * t)).ravel() - np.array([float(ls(a)) for a in ts + rate * t])

    assert np.max(np.abs(tension(dt) - tension(-dt))) / (2 * dt) < 1e-6 * np.max(
        np.abs(np.array(lam(th)).ravel())
    )
    assert np.all(np.abs(rate) > 1)  # the joint's motion does ask for motor motion
    assert cascade.n_out() == 5
    assert {s.name: s.function for s in build_controller(ModelSX.build(load(PARAMS / "paper.toml")))}[
        "triad_cascade"
    ].n_out() == 4  # velocity mode: no rate reference, no cost


def test_current_mode_linearisation_with_the_rate_term_equals_casadi(rng):
    p = load(PARAMS / "paper_simulation.toml")
    m = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    for _ in range(4):
        th = rng.uniform(-0.1, 0.1, 2)
        g = GainSet(*rng.uniform([1, 100, 10, 10, 1e-3], [10, 2000, 2e4, 100, 1e-2]))
        mis = Mismatch(*rng.uniform(0.8, 1.2, 2))
        for col in m.column_candidates(th):
            a, b = m.matrix(th, g, col, mis), m.matrix_casadi(th, g, col, mis)
            assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))


def test_clamped_release_equals_the_linear_one_below_the_clamp(model):
    """The clamp changes nothing while the commands stay inside it, and bounds what the plant gets."""
    g = GainSet(268.8, 3486.0, 39617.0, 102.3)
    off = np.full(2, 0.005)
    c, dev = transient(model, np.zeros(2), g, 0, off, 200)
    c2, dev2 = transient(model, np.zeros(2), g, 0, off, 200, limit=1e9)
    assert np.array_equal(c, c2) and np.array_equal(dev, dev2)
    _, dev3 = transient(model, np.zeros(2), g, 0, off, 200, limit=0.5 * np.max(np.abs(c)))
    assert not np.allclose(dev, dev3)


@pytest.fixture(scope="module")
def current_model():
    p = load(PARAMS / "paper_simulation.toml")
    return ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})


@pytest.mark.parametrize("steps", [1, 49, 50, 51, 237])
def test_clamped_release_equals_stepping_period_by_period(current_model, steps):
    """transient(limit=L) in current mode: stepping X⁺ = M X + B (sat(c* + c) − c* − c) one period at a
    time, written here on its own from the model's pieces, gives the same commands and deviations, with
    the clamp acting early, late and never (propagate steps blocks of periods by powers of M)."""
    m = current_model
    th = np.zeros(2)
    g = GainSet(8.0, 1500.0, 12000.0, 70.0, 5e-3)
    M, K = m.matrix(th, g, 0), m.command_rows(th, g, 0)
    x, v, e, _, Bd, *_ = m.linear_plant(th, g, 0, Mismatch())
    z = m._state(g, x, v, e)
    c_star = np.array(m._ctrl(x, z, g.vector(), th, np.eye(3)[0], m.plant_vector(Mismatch()))[0]).ravel()
    B = np.zeros((M.shape[0], 3))
    B[: m.nx] = Bd
    offset = np.full(2, 0.005)
    free, _ = transient(m, th, g, 0, offset, steps)
    peak = np.max(np.abs(c_star + free))
    for limit in (1e9, 0.5 * peak, 0.999 * peak):
        X = np.zeros(M.shape[0])
        X[0:2], X[m.nx + 2 : m.nx + 4] = offset, -offset
        ref_c, ref_dev = [], []
        for _ in range(steps):
            c = K @ X
            ref_c.append(c)
            ref_dev.append(X[0:2])
            X = M @ X + B @ (np.clip(c_star + c, -limit, limit) - c_star - c)
        c, dev = transient(m, th, g, 0, offset, steps, limit=limit)
        assert np.max(np.abs(c - np.array(ref_c))) <= 1e-9 * np.max(np.abs(ref_c))
        assert np.max(np.abs(dev - np.array(ref_dev))) <= 1e-9 * np.max(np.abs(ref_dev))


def test_handoff_steps_the_loop_of_each_periods_gains_from_the_held_state(current_model):
    """release.handoff with one gain set for both modes (the switch then changes nothing): period k's map is
    the model's own M at C1's k_p, k_i scaled by k/n, built here for every period from the model (at k = 0
    with s = 1e-9 for 0, whose loop drops the integral's states), from the held state, with the current
    clamp acting and not; from period n on the unscaled loop's."""
    m, th, n, steps = current_model, np.zeros(2), 12, 60
    g = GainSet(8.0, 1500.0, 12000.0, 70.0, 5e-3)
    offset = np.array([0.03, -0.02])
    c_star = m.equilibrium_command(th, g, 0)
    X0 = held_state(m, th, g, 0, offset, m.matrix(th, g, 0).shape[0])
    B = np.zeros((X0.size, 3))
    B[: m.nx] = m.linear_plant(th, g, 0, Mismatch())[4]
    peak = None
    for limit in (1e9, None):  # unclamped, then clamped at half the unclamped run's largest command
        limit = limit or 0.5 * peak
        X, ref, cmd = X0.copy(), [], []
        for k in range(steps):
            s = max(k / n, 1e-9) if k < n else 1.0
            gk = GainSet(g.kps, s * g.kp, s * g.ki, g.kd, g.kw)
            c = m.command_rows(th, gk, 0) @ X
            ref.append(X[0:2])
            cmd.append(c_star + c)
            X = m.matrix(th, gk, 0) @ X + B @ (np.clip(c_star + c, -limit, limit) - c_star - c)
        dev = handoff(m, th, g, g, 0, offset, steps, limit, n)
        assert np.max(np.abs(dev - np.array(ref))) <= 1e-6 * np.max(np.abs(ref))
        assert limit == 1e9 or np.max(np.abs(cmd)) > limit  # the clamp acted in the second run
        peak = np.max(np.abs(cmd))


def test_handoff_switches_to_the_tracking_set_at_the_first_zero_crossing(current_model):
    """With a faster tracking set, release.handoff is the one-set hand-off up to the period its error first
    crosses zero and differs after it."""
    m, th, n, steps = current_model, np.zeros(2), 30, 400
    w = GainSet(8.0, 375.0, 1500.0, 35.0, 5e-3)
    t = GainSet(8.0, 1500.0, 12000.0, 70.0, 5e-3)
    off = np.array([0.03, -0.02])
    free, _ = transient(m, th, w, 0, off, steps)
    for limit in (1e9, 0.3 * np.max(np.abs(m.equilibrium_command(th, w, 0) + free))):
        same = handoff(m, th, w, w, 0, off, steps, limit, n)
        switched = handoff(m, th, w, t, 0, off, steps, limit, n)
        cross = next(k for k in range(1, steps) if np.any(same[k] * same[k - 1] <= 0))
        assert np.array_equal(switched[: cross + 1], same[: cross + 1])
        assert not np.allclose(switched[cross + 1 :], same[cross + 1 :])


@pytest.mark.parametrize("limit, first", [(np.inf, None), (4.0, 49), (8.0, 75), (12.0, 99)])
def test_blocked_release_is_stepping_exactly_where_the_clamp_first_acts_late(limit, first):
    """propagate against stepping, in exact arithmetic: M shifts a 120-state vector by one place per period
    (a signed permutation), K reads it at places 49, 75 and 99, so a command first exceeds the clamp at
    period 49 (a block's last row), 75 (inside the second block) or 99 (its last row), and the clamp's
    correction B re-enters the vector to come round again. Integers throughout: equal bit for bit."""
    n, steps = 120, 237
    M = np.roll(np.eye(n), 1, axis=0)
    M[0, n - 1] = -1.0
    K = np.zeros((3, n))
    K[0, 49], K[1, 75], K[2, 99] = 1.0, -2.0, 3.0
    B = np.zeros((n, 3))
    B[3, 0], B[10, 1], B[30, 2] = 1.0, 2.0, -1.0
    c_star = np.array([0.0, 1.0, -1.0])
    X0 = np.zeros(n)
    X0[0] = 5.0
    X, ref_c, ref_dev = X0.copy(), [], []
    for _ in range(steps):
        c = K @ X
        ref_c.append(c)
        ref_dev.append(X[0:2])
        X = M @ X + B @ (np.clip(c_star + c, -limit, limit) - c_star - c)
    c, dev = propagate(M, K, X0, steps, (np.asarray(B), c_star, limit))
    acted = np.any(np.abs(c_star + np.array(ref_c)) > limit, axis=1)
    assert (int(np.argmax(acted)) if acted.any() else None) == first
    assert np.array_equal(c, np.array(ref_c)) and np.array_equal(dev, np.array(ref_dev))


def test_certificate_of_the_printed_gains_does_not_hold():
    """params/paper.toml (Table II's gains as printed): its certificate must say "does not hold", its
    worst spectral radius above 1 (the README's 1.0174), and `holds` must agree with its own points in
    both directions (generated/stability.json, the auto gains, is the file where it holds)."""
    p, out = runner.bundle_for(PARAMS / "paper.toml")
    printed = json.loads((out / "stability.json").read_text())
    auto = json.loads((ROOT / "generated" / "stability.json").read_text())
    assert printed["holds"] is False and printed["spectral_radius_max"] > 1
    assert printed["spectral_radius_max"] == pytest.approx(1.0174, abs=5e-4)
    for cert in (printed, auto):
        radii = [r["spectral_radius"] for r in cert["points"]]
        assert cert["holds"] == all(r is not None and r < 1 for r in radii)
        assert max(radii) == pytest.approx(cert["spectral_radius_max"], rel=1e-12)
    assert auto["holds"] is True
    # independently of the certificate module: the linearisation at the worst point, recomputed
    model = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    worst = max(printed["points"], key=lambda r: r["spectral_radius"])
    g = getattr(p.control, worst["gain_set"])
    rho = model.spectral_radius(
        np.array(worst["theta"]), GainSet(p.control.kps, g.kp, g.ki, g.kd, p.control.kw)
    )
    assert rho > 1 and rho == pytest.approx(printed["spectral_radius_max"], rel=1e-6)


def test_fallback_holds_a_design_the_two_parameter_search_refused():
    """tests/fixtures/zoo/current_top_heavy.toml (issue 27): refused by the search over (k_ps, ω) with C1's
    triple pole and ζ_m = 0.7 at every windup ratio, held by the fallback (C1's ζ and ζ_m searched). The gains
    are a fallback configuration's (k_d/ω = k_p/ω² = 1 + 2ζ with ζ of FALLBACK_C1_DAMPING, k_ω the rate gain
    of a ζ_m of FALLBACK_MOTOR_DAMPING), and the certificate of exactly those numbers, the k_ω the bundle gets
    included, holds nominally and under the ±20 % mismatch. (tests/test_targets.py runs `both` on it in the
    harness.)"""
    from derive.synthesis.certificate import certify
    from derive.synthesis.criteria import rate_gain
    from derive.synthesis.tuning import FALLBACK_C1_DAMPING, FALLBACK_MOTOR_DAMPING

    p = resolve(load(ROOT / "tests" / "fixtures" / "zoo" / "current_top_heavy.toml"))
    c = p.control
    omega = c.tracking.ki ** (1 / 3)
    zeta = (c.tracking.kd / omega - 1) / 2
    assert any(abs(zeta - z) < 1e-6 for z in FALLBACK_C1_DAMPING), zeta
    assert c.tracking.kp / omega**2 == pytest.approx(1 + 2 * zeta, rel=1e-9)
    assert c.windup == c.tracking  # the fallback's windup ratio is 1
    assert any(abs(c.kw - round(rate_gain(p, c.kps, z), 9)) < 1e-12 for z in FALLBACK_MOTOR_DAMPING), c.kw
    cert = certify(p, {s.name: s.function for s in build_functions(p)})
    assert cert["holds"] and cert["robust"]["holds"] and cert["robust"]["spectral_radius_max"] < 1
    assert cert["gains"]["kw"] == c.kw


def test_saturation_gain_is_the_clipped_noises_small_signal_gain():
    """criteria.saturation_gain against a Monte Carlo of the saturation itself: the slope of E[clip(m + x)] in
    the mean m, x Gaussian (common draws on both sides of m = 0), for symmetric and offset limits."""
    from derive.synthesis.criteria import saturation_gain

    x = np.random.default_rng(7).standard_normal(2_000_000)
    for sigma, lo, hi in ((1.0, -1.0, 1.0), (2.0, -0.5, 3.0), (0.3, -1.0, 0.2), (5.0, -1.0, 1.0)):
        dm = 1e-2
        slope = (np.mean(np.clip(sigma * x + dm, lo, hi)) - np.mean(np.clip(sigma * x - dm, lo, hi))) / (
            2 * dm
        )
        assert saturation_gain(sigma, lo, hi) == pytest.approx(slope, abs=3e-3), (sigma, lo, hi)
    assert saturation_gain(1e-9, -1.0, 1.0) == 1.0 and saturation_gain(1e9, -1.0, 1.0) < 1e-8
    assert saturation_gain(1.0, -1.0, 1.0) > saturation_gain(2.0, -1.0, 1.0)


def test_a_drive_at_its_noise_gain_is_a_slower_drive(tmp_path):
    """Mismatch.drive = N (the drive's current gain times N) gives the closed loop of the same joint with a
    drive N times slower ([drive] velocity_bandwidth_hz x N: k_pd and k_id both scale by N): the same matrix
    up to the drive integral's scale (ξ' = N ξ, a similarity), so the same eigenvalues, to rounding; two
    routes to the same loop, one through the Jacobians, one through the parameter file."""
    slow = write_params(tmp_path / "slow.toml", variant_doc(**{"drive.velocity_bandwidth_hz": 100.0 * 0.3}))
    p, q = load(PARAMS / "paper.toml"), load(slow)
    assert p.drive.velocity_bandwidth_hz == 100.0
    fns = {s.name: s.function for s in build_functions(p)}
    a, b = ClosedLoopModel(p, fns), ClosedLoopModel(q, fns)
    g = GainSet(p.control.kps, p.control.tracking.kp, p.control.tracking.ki, p.control.tracking.kd)
    for th in (np.zeros(2), np.array([0.1, -0.05])):
        for col in a.column_candidates(th):
            m_n, m_slow = a.matrix(th, g, col, Mismatch(drive=0.3)), b.matrix(th, g, col, Mismatch())
            scale = np.ones(len(m_n))
            scale[10:13] = 0.3  # the drive integrals xi (velocity mode)
            assert np.allclose(
                scale[:, None] * m_n / scale[None, :], m_slow, rtol=1e-9, atol=1e-12 * np.max(np.abs(m_slow))
            )
            eig = np.sort_complex(np.linalg.eigvals(m_n))
            assert np.allclose(eig, np.sort_complex(np.linalg.eigvals(m_slow)), rtol=1e-8, atol=1e-10)
            assert not np.allclose(
                eig, np.sort_complex(np.linalg.eigvals(a.matrix(th, g, col, Mismatch()))), rtol=1e-6
            )


def test_the_refusal_says_where_the_second_tier_stops():
    """A refusal whose holding gains lie beyond the second tier (refusal.refusal with beyond_noise's finding
    at 17 x) says no gains are admitted beyond 10 x; one whose second-tier gains lose the loop with the drive
    at its noise-equivalent gain says so with N and the radius."""
    from derive.params import Gains
    from derive.synthesis.criteria import SynthesisConfig
    from derive.synthesis.loop_types import AutoGains
    from derive.synthesis.refusal import refusal

    p, cfg = load(PARAMS / "paper.toml"), SynthesisConfig()
    g = Gains(100.0, 100.0, 10.0)
    auto = AutoGains(10.0, 0.0, g, g, 5.0, 1.02, 1, "", ((10.0, 5.0, 1.02, "", 0.5, 0.7, 1.0),))
    far = refusal(
        p,
        auto,
        cfg,
        "at theta = (0, 0) rad",
        noisy=(17.0, (500.0, 4.0, 0.999, "noise", 1.0, 0.7, 3.0), 0.999, True),
    )
    assert "17 x the" in far and "beyond 10 x it no gains are admitted" in far and "\n" not in far, far
    near = refusal(
        p,
        auto,
        cfg,
        "",
        noisy=(4.0, (300.0, 4.0, 0.999, "noise", 1.0, 0.7, 3.0), 0.999, True),
        saturated=(auto, 0.25, 1.0012),
    )
    assert "beyond 10 x" not in near and "noise-equivalent gain 0.25" in near and "1.0012" in near, near
    # every first-tier candidate rejected by the noise bound: the line says what the second tier found, or
    # that nothing within 10 x was stable
    noisy_only = AutoGains(
        10.0, 0.0, g, g, 5.0, math.inf, 1, "", ((10.0, 5.0, math.inf, "noise", 0.5, 0.7, 1.0),)
    )
    none = refusal(p, noisy_only, cfg)
    assert "none within 10 x it is stable" in none and "sensors.angle_noise" in none, none
    some = refusal(p, noisy_only, cfg, saturated=(auto, 0.25, 1.0012))
    assert "noise-equivalent gain 0.25" in some and "is stable" not in some and "\n" not in some, some
    # a candidate stable in the small within the bound's second tier, without beyond_noise's finding
    unsat = refusal(p, auto, cfg, "", saturated=(auto, 0.3, 1.004))
    assert "noise-equivalent gain 0.3" in unsat and "1.004" in unsat, unsat


def test_a_quieter_angle_sensor_admits_gains_the_imu_admits_only_in_the_second_tier(tmp_path):
    """tests/fixtures/zoo/encoder_angle.toml (zoo seed 1 sample 12, velocity mode): with the default
    joint-angle sensor (sensors.angle_noise = 0.5 mrad) no gain set within the noise bound holds the ±20 %
    mismatch; the second tier admits gains whose command noise is beyond the bound (at most 10 x) and whose
    loop holds with the drive at its noise-equivalent gain N < 1, and in the harness, with the noisy IMU on
    the joint angle and 5 mN on the load cells, `both` runs fault-free within 0.5 deg. Declared as a 0.1 mrad
    encoder it gets first-tier gains (noise within the bound) that track `both` within 0.5 deg under that
    encoder's noise."""
    import dataclasses

    from derive.synthesis.certificate import certify
    from validate.experiments.scenarios import FORCE_NOISE, NOISY_IMU, SensorOptions

    pf = ROOT / "tests" / "fixtures" / "zoo" / "encoder_angle.toml"
    doc = load(pf).raw
    imu = write_params(tmp_path / "imu.toml", {**doc, "name": "encoder_angle_imu", "sensors": {}})
    for path, sensors, tier_two in (
        (imu, dataclasses.replace(NOISY_IMU, force_noise=FORCE_NOISE), True),
        (pf, SensorOptions(angle_noise=1e-4, force_noise=FORCE_NOISE, seed=5), False),
    ):
        p = resolve(load(path))
        noise = certify(p, {s.name: s.function for s in build_functions(p)})["command_noise"]
        if tier_two:
            assert 1 < noise["ratio"] <= 10 and noise["drive_noise_gain"] < 1, noise
            assert noise["saturated_drive"]["holds"], noise
        else:
            assert p.sensors.angle_noise == 1e-4 and noise["ratio"] <= 1 and "saturated_drive" not in noise, (
                noise
            )
        m = runner.run(
            dataclasses.replace(SCENARIOS["both"], sensors=sensors), path
        ).metrics  # the same gains, cached
        assert m["faults"] == 0 and runner.worst_error(m) <= 0.5, (path.name, m)


def test_the_pretension_floor_survives_the_results_rounding_and_is_named_in_a_refusal():
    """The coarse k_ps grid starts at the pretension floor rounded up to the 4 digits the result is rounded
    to, so that the rounded result never falls below the floor (weak_current_drive's 1.686301 A/N would round
    down to 1.686); a refusal says what the floor excluded, and when it excluded everything says only that."""
    from derive.synthesis.tuning import _ceil_digits, _noting_pretension

    rng = np.random.default_rng(3)
    for x in [1.686301, 1.687, 0.1, 1e-3 * 1.0000001, *10.0 ** rng.uniform(-4, 4, 200)]:
        up = _ceil_digits(x)
        assert up >= x and float(f"{up:.4g}") == up and up <= x * (1 + 1e-3)
    assert _ceil_digits(1.686301) == 1.687
    stalled = (1.2, 10.0, math.inf, "pretension", 0.5, 0.7, 1.0)
    other = (3.0, 10.0, 1.002, "", 0.5, 0.7, 1.0)
    assert _noting_pretension("x", [other]) == "x"
    mixed = _noting_pretension("x", [stalled, other])
    assert mixed.startswith("x; gain sets with k_ps up to 1.2 A/N were not admitted")
    alone = _noting_pretension("x", [stalled])
    assert alone.startswith("no k_ps the search tries (up to 1.2 A/N) finishes the pretension")
