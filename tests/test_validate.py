"""Validation harness: short-horizon scenarios and physics checks that could fail."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from validate.experiments import fmin_study, runner
from validate.experiments.scenarios import SCENARIOS
from validate.experiments.waveforms import chirp_cycle_samples, smooth_moves, trapezoid_segment
from validate.loop.plant import PlantConfig
from validate.loop.sil import ClosedLoop, load_python_model

from .conftest import PARAMS, ROOT

TUNED = {"kp": 3000.0, "ki": 0.0, "kd": 50.0}


@pytest.fixture(scope="module")
def tuned_file(tmp_path_factory):
    return runner.tuned_params_file(PARAMS / "paper.toml", TUNED, tmp_path_factory.mktemp("tuned"))


def _loop(params_file, plant_changes=None, tmp=None, **cfg):
    p, out = runner.bundle_for(params_file)
    return p, out, ClosedLoop(out, out, PlantConfig(p, **cfg))


def _faulted_setpoints(n):
    """A NaN setpoint on the first step latches the non-finite fault: motors off from then on."""
    q = np.zeros((n, 2))
    q[0, 0] = math.nan
    return q, np.zeros((n, 2)), np.zeros((n, 2))


@pytest.mark.parametrize("key", list(SCENARIOS))
def test_short_scenarios_run_finite(key):
    r = runner.run(SCENARIOS[key], short=True)
    m = r.metrics
    assert m["finite"] and np.all(np.isfinite(r.log.data))
    # the log covers the simulated time it reports, one row per control period
    assert m["sim_time_s"] > 0 and len(r.log.data) == round(m["sim_time_s"] * r.params.control.rate)
    assert m["substeps"] >= 1
    assert len(m["max_abs_error_deg"]) == 2 and len(m["rms_error_deg"]) == 2


def test_tuned_gains_hold_both_axes(tuned_file):
    r = runner.run(SCENARIOS["both"], tuned_file)
    assert r.metrics["faults"] == 0
    assert max(r.metrics["max_abs_error_deg"]) < 5.0
    # ... while the paper's tracking gains do not hold this model (a finding the report states).
    paper = runner.run(SCENARIOS["both"])
    assert not runner.holds(paper.metrics)


@pytest.mark.parametrize("key", ["startup", "startup_offset"])
def test_startup_pretensions_then_tracks(key):
    """From unwound strings the bundle winds every string to f_min first (no C1, no motor-angle
    floor meanwhile), then windup, then tracking on both axes: fault-free, tensions >= f_min."""
    r = runner.run(SCENARIOS[key], runner.ROOT / "params" / "paper_auto.toml")
    m, log = r.metrics, r.log
    assert m["faults"] == 0 and all(s is not None for s in m["tracking_switch_s"])
    tracking = (log["tracking0"] > 0) & (log["tracking1"] > 0)
    first = int(np.argmax(tracking))
    assert first > 100  # the pretension took a while (unwound strings)
    assert np.all(log["tau0"][: first // 2] == 0)  # C1..C3 did not run while winding
    assert np.all(log.stack("f", 3)[first:] >= 0.9 * r.params.string.f_min)
    assert np.all(log.stack("motor_angle", 3)[first:] > r.params.limits.motor_angle_min)


def test_sil_equals_python_reference_driven_loop(tuned_file):
    """The same compiled plant driven by the Python reference controller (through a callback)."""
    sc = SCENARIOS["both"]
    a = runner.run(sc, tuned_file, short=True)
    b = runner.run(sc, tuned_file, short=True, python_controller=True)
    assert a.log.data.shape == b.log.data.shape
    # The reference sets no observer fields: the loop logs zeros for them, not stack leftovers
    # (CI once saw 6.9e-310 and -1.7e11 there).
    for name in ("external_torque_estimate0", "external_torque_estimate1", "contact"):
        assert not b.log[name].any(), name
    # Same algebra evaluated by CasADi's VM and by its generated C: equal to rounding.
    assert np.allclose(a.log.data, b.log.data, rtol=1e-9, atol=1e-12)


def test_passive_joint_conserves_energy(tmp_path):
    """Motors off, strings slack (long l_u), no gravity: kinetic energy 1/2 thetadot' D thetadot is
    conserved."""
    pf = runner.variant(
        PARAMS / "paper.toml",
        {"string.unwound_length": 0.06, "follower.gravity": [0.0, 0.0, 0.0]},
        "passive",
        tmp_path,
    )
    p, out, loop = _loop(pf)
    loop.reset(theta=(0.1, -0.1), theta_dot=(1.0, 0.6))
    log, _ = loop.run(*_faulted_setpoints(2000))
    assert np.all(log.stack("f", 3) == 0.0)  # slack
    mass = load_python_model(out).load("triad_mass")
    th, thd = log.stack("theta", 2), log.stack("theta_dot", 2)
    energy = np.array([0.5 * v @ np.array(mass(x)) @ v for x, v in zip(th, thd, strict=True)])
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-3, drift
    assert np.ptp(th[:, 0]) > 0.5  # it really moved


def test_static_equilibrium_under_gravity_holds_still(tmp_path):
    """Tensions from the allocation of tau = G (u = 0, thetadot = 0), motors held by their drives:
    the joint stays where it is, although gravity pulls on it (mass_plus100: rho_3 = 49 mm)."""
    p, out, loop = _loop(PARAMS / "mass_plus100.toml")
    py = load_python_model(out)
    theta0 = np.array([0.08, -0.05])
    tau, F, _ = py.load("triad_controller_model")(theta0, [0.0, 0.0], [0.0, 0.0])
    F = np.array(F)
    col = int(np.argmin(F.sum(axis=0) + 1e9 * (F.min(axis=0) < p.string.f_min - 1e-9)))
    f = F[:, col]
    assert np.allclose(-np.array(py.load("triad_jacobian")(theta0)) @ f, np.array(tau).ravel(), atol=1e-12)
    assert np.linalg.norm(np.array(tau)) > 1e-3  # gravity torque is not negligible
    lam = np.array(py.load("triad_lambda")(theta0)).ravel()
    ls = lam - f / p.string.stiffness
    theta_s = np.sqrt(p.string.unwound_length**2 - ls**2) / p.string.radius
    loop.reset(theta=theta0, theta_s=theta_s)
    log, _ = loop.run(*_faulted_setpoints(1000))
    drift = np.abs(log.stack("theta", 2) - theta0).max()
    assert drift < 2e-4, drift
    # Without the tensions it falls: the check can fail.
    loop.reset(theta=theta0, theta_s=np.zeros(3))
    log, _ = loop.run(*_faulted_setpoints(300))
    assert np.abs(log.stack("theta", 2) - theta0).max() > 1e-2


def test_slack_string_pulls_nothing():
    """triad_plant: a string shorter than its unwound length (lambda < l_s) has zero tension and
    contributes no torque: theta_ddot equals the forward dynamics with that tension zero."""
    p, out = runner.bundle_for(PARAMS / "paper.toml")
    py = load_python_model(out)
    plant, fwd, lam_f = py.load("triad_plant"), py.load("triad_forward_dynamics"), py.load("triad_lambda")
    theta = np.array([0.15, 0.0])
    lam = np.array(lam_f(theta)).ravel()
    slack = int(np.argmin(lam))
    assert lam[slack] < p.string.unwound_length
    theta_s = np.full(3, 80.0)
    theta_s[slack] = 0.0  # unwound: l_s = l_u > lambda
    acc, force, h, _ = plant(theta, [0.3, -0.2], theta_s, [1.0, 1.0, 1.0])
    force = np.array(force).ravel()
    assert force[slack] == 0.0 and np.all(np.delete(force, slack) > 0)
    expected = np.array(fwd(theta, [0.3, -0.2], force)).ravel()
    assert np.allclose(np.array(acc).ravel(), expected, rtol=1e-12)
    f2 = force.copy()
    f2[slack] = 1.0
    assert not np.allclose(np.array(fwd(theta, [0.3, -0.2], f2)).ravel(), expected)


def test_trajectories_are_consistent():
    """qd and qdd are the derivatives of q (finite differences) for both trajectory generators."""
    q, qd, qdd = smooth_moves([(0, 0), (0.1, -0.1), (0, 0)], 1000.0)
    assert np.allclose(np.gradient(q[:, 0], 1e-3), qd[:, 0], atol=2e-4)
    assert np.allclose(np.gradient(qd[:, 0], 1e-3), qdd[:, 0], atol=2e-3)
    q1, v1, a1 = trapezoid_segment(0.0, 0.2, 0.05, 0.04125, 1000.0)
    assert (
        abs(q1[-1] - 0.2) < 1e-9
        and np.max(np.abs(v1)) <= 0.05 + 1e-12
        and np.max(np.abs(a1)) <= 0.04125 + 1e-12
    )
    assert len(chirp_cycle_samples(1000.0)) == 4


def test_fmin_sweep_stop_rule_and_slope_sign(tuned_file, tmp_path):
    sweep = fmin_study.fmin_sweep(tuned_file, tmp_path, values=(3.0, 3.5), duration=30.0)
    up = [r for r in sweep["rows"] if r["direction"] == "upper"]
    assert all(r["stopped_by_rule"] and r["smallest_motor_angle_rad"] <= 2 * math.pi for r in up)
    assert sweep["upper_slope_deg_per_N"] > 0 and sweep["lower_slope_deg_per_N"] < 0


def test_cli_rejects_unknown_scenario(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "validate", "run", "--scenario", "nope", "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "--scenario = 'nope'" in proc.stderr


def test_sensor_noise_quantization_and_smoothing():
    """Off by default; when on, the measured angle is quantized / noisy, and the causal
    Savitzky-Golay (window 11, order 1) reduces the noise."""
    from validate.loop.plant import SensorOptions

    p, out = runner.bundle_for(PARAMS / "paper.toml")

    def measured(sensors):
        loop = ClosedLoop(out, out, PlantConfig(p, sensors=sensors))
        loop.reset(theta=(0.05, 0.0), theta_dot=(0.0, 0.0))
        log, _ = loop.run(*_faulted_setpoints(400))
        # theta_meas is sampled at the start of a period, theta logged at its end.
        return log.stack("theta_meas", 2)[1:, 0], log.stack("theta", 2)[:-1, 0]

    ideal, true = measured(SensorOptions())
    assert np.array_equal(ideal, true)
    quant, true = measured(SensorOptions(angle_quantum=0.01))
    assert np.allclose(quant / 0.01, np.round(quant / 0.01)) and not np.array_equal(quant, true)
    noisy, true = measured(SensorOptions(angle_noise=0.005, seed=7))
    smooth, true_s = measured(SensorOptions(angle_noise=0.005, seed=7, smoothing=True))
    assert 0.003 < np.std(noisy - true) < 0.007
    assert np.std((smooth - true_s)[20:]) < 0.6 * np.std(noisy - true)


def test_noisy_imu_needs_a_larger_stuck_change(tuned_file, tmp_path):
    """Documented interplay: IMU noise moves the load-cell check's model tension by K_L |J| noise.
    With the default stuck_change (5 mN) a noisy, quantized angle sensor trips bit 5 on a healthy
    run; with 0.05 N (the both_noisy_imu scenario's setting) it does not, and tracking is unchanged."""
    sc = SCENARIOS["both_noisy_imu"]
    strict = runner.run(replace(sc, param_changes=()), tuned_file, short=True).metrics
    assert strict["faults"] == 1 << 5
    relaxed = runner.run(sc, tuned_file).metrics
    assert relaxed["faults"] == 0 and max(relaxed["max_abs_error_deg"]) < 5.0


def test_a_top_heavy_follower_held_until_its_strings_carry_it_starts_fault_free():
    """startup_supported on a follower that gravity pulls over (the tilted-gravity zoo fixture): the hand
    lets go once the bundle's pretension has ended, its strings at its targets, so the release is at rest
    (a pretension to f_min each let such followers fall and fault)."""
    r = runner.run(
        SCENARIOS["startup_supported"], runner.ROOT / "tests" / "fixtures" / "zoo" / "tilted_gravity.toml"
    )
    m, log = r.metrics, r.log
    assert m["faults"] == 0, m
    off = np.degrees(np.linalg.norm(log.stack("theta", 2) - log.stack("q", 2), axis=1))
    held = np.degrees(np.linalg.norm(SCENARIOS["startup_supported"].initial_theta))
    assert off.max() < held + 0.1, (off.max(), held)  # it did not fall: never farther off than it was held
    assert off[log["t"] > log["t"][-1] - 0.25].max() < 0.05  # and went to its setpoint


def test_a_run_faulted_before_the_settle_time_has_no_max_error():
    """A string that breaks half-way through the settle time: the error after it was never measured, so
    measure() says None (not 0), the run does not hold, and every consumer shows it as not available: the
    summary table, the report's rows and first screen, the zoo's goals and the feedforward summary."""
    from validate.commands import summary_table
    from validate.experiments import zoo
    from validate.experiments.faults import STRING_BREAK
    from validate.loop.plant import Event
    from validate.report import page
    from validate.report.glance import MISSED, verdicts

    sc = SCENARIOS["both"]
    p, _ = runner.bundle_for(PARAMS / "paper_auto.toml")
    k = int(0.5 * sc.settle * p.control.rate)
    m = runner.run(
        sc, PARAMS / "paper_auto.toml", plant=PlantConfig(p, events=(Event(STRING_BREAK, 0, k, -1, 0.0),))
    ).metrics
    assert m["faults"] and m["first_fault_s"] < sc.settle and m["error_samples"] == 0
    assert m["max_abs_error_deg"] is None and m["rms_error_deg"] is None and runner.worst_error(m) is None
    assert not runner.holds(m)
    row = summary_table({"scenarios": {"both": {**m, "holds": runner.holds(m)}}}).splitlines()[1]
    assert row.split()[:2] == ["both", "n/a"], row
    assert (
        "n/a" in page._mass_row("both", m, sc)["sim"] and "fault" in page._tracking_row("both", m, sc)["note"]
    )
    card = {v.capability: v for v in verdicts({"scenarios": {"both": m}}, None, {}, 1.8)}["Tracking"]
    assert card.status == MISSED and "n/a" in card.headline
    assert "both: no error measured after the settle time" in zoo.missed_goals(
        {"holds": True, "both": {"max_error_deg": None, "faults": 0}}
    )
    # a startup that never leaves its pretension is fault-free, and still not held
    stalled = {"max_error_deg": 1.72, "final_error_deg": 1.72, "faults": 0, "first_fault_s": None}
    assert "1.72 deg off at the end" in zoo.missed_goals({"holds": True, "startup_supported": stalled})
    settled = {**stalled, "final_error_deg": 0.02}
    assert zoo.missed_goals({"holds": True, "startup_supported": settled}) == ""
