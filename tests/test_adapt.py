"""Online adaptation (control.adapt; bundle README "Adaptation"): the C against the Python reference,
the estimate converging to the plant's base parameters, the fault bit, and the closed-loop goal."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from derive.constants import FAULT_BIT
from derive.model.regressor import base_parameters_of, prior_scale, prior_sigma
from derive.params import load
from derive.synthesis.resolve import resolve
from validate.experiments import runner
from validate.experiments.scenarios import SCENARIOS
from validate.loop.binding import CController

from .conftest import PARAMS, ROOT

GEN = ROOT / "generated"
P = resolve(load(PARAMS / "paper_auto.toml"))


def smooth_run(rng, steps, dt=1e-3):
    """A smooth, healthy input sequence: sinusoidal joint motion with its exact rate, tensions and motor
    angles varying smoothly (the adaptation's least squares sees data like a real run's)."""
    f = rng.uniform(0.3, 1.5, 2)
    ph = rng.uniform(0, 2 * np.pi, 5)
    amp = rng.uniform(0.05, 0.15, 2)
    for k in range(steps):
        t = k * dt
        theta = amp * np.sin(2 * np.pi * f * t + ph[:2])
        rate = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph[:2])
        force = 3.2 + 0.8 * np.sin(2 * np.pi * np.array([0.7, 0.9, 1.1]) * t + ph[2:])
        yield dict(
            q=theta + 0.002 * np.sin(2 * np.pi * 3.0 * t),
            qd=rate,
            qdd=-((2 * np.pi * f) ** 2) * theta,
            theta=theta,
            theta_dot=rate,
            force=force,
            motor_angle=78.0 + 5 * np.sin(2 * np.pi * 0.5 * t + ph[2:]),
        )


def _args(x):
    return (x["q"], x["qd"], x["qdd"], x["theta"], x["theta_dot"], x["force"], x["motor_angle"])


def test_c_matches_reference_with_adaptation_in_closed_loop():
    """The C bundle and the Python reference, each adapting while it drives the +300 g plant with the light
    follower's model (feedforward on): the same trajectory (the data are the plant's, so consistent)."""
    sc = replace(SCENARIOS["adapt_mass"], sensors=SCENARIOS["both"].sensors)  # noise-free: one trajectory
    q, qd, qdd = (a[:2500] for a in sc.setpoints(1000.0))
    c = runner.run(sc, setpoints=(q, qd, qdd))
    r = runner.run(sc, setpoints=(q, qd, qdd), python_controller=True)
    assert c.metrics["faults"] == r.metrics["faults"] == 0
    diff = np.max(np.abs(c.log.stack("theta", 2) - r.log.stack("theta", 2)))
    assert diff < 1e-9, diff
    # the adaptation is what holds this loop: without it the same bundle falls (test below)


def test_estimate_converges_to_the_plant_and_the_loop_holds():
    """Issue goals: the light follower's bundle with a 60-330 g [envelope] (mass_envelope: feedforward,
    adaptation; gains synthesized for that envelope, not for the plant) on the +300 g plant with noisy
    sensors: fault-free, <= 0.15 deg after 4 s, >= 3x better than the same bundle and gains without the
    adaptation (or that faults), and the estimate close to the plant's base parameters where the motion
    excites them."""
    on, off = runner.run(SCENARIOS["adapt_mass"]), runner.run(SCENARIOS["adapt_mass_fixed"])
    assert on.metrics["faults"] == 0 and on.metrics["max_error_after_deg"] <= 0.15
    assert off.metrics["faults"] != 0 or max(off.metrics["max_abs_error_deg"]) >= 3 * max(
        on.metrics["max_abs_error_deg"]
    )
    # the estimate the C ends with: the +300 g follower's first moment and the rolling and pitching inertias
    # about the pivot within 20 % (the motion barely excites the others)
    est, plant = (
        np.array(on.metrics["adapt_estimate"]),
        base_parameters_of(load(PARAMS / "mass_plus300.toml")),
    )
    for j in (2, 3, 4):
        assert abs(est[j] - plant[j]) <= 0.2 * abs(plant[j]), (j, est[j], plant[j])


@pytest.mark.parametrize("plant", ["mass_none", "mass_plus100", "mass_plus200"])
def test_the_envelope_bundle_holds_every_table_iv_plant_without_knowing_which(plant):
    """Issue goal (#27, envelope): the light follower's bundle with [envelope] mass = [0.06, 0.33], com_z =
    [0, 0.05] (params/mass_envelope.toml, adaptation on) on each Table IV plant it is not told about, noisy
    sensors: fault-free and <= 0.3 deg after 4 s (the +300 g plant: the full adapt_mass run above). The first
    7 s of the motion: by 4 s the estimate has converged, and the 3 s after show the error it then keeps."""
    sc = replace(SCENARIOS["adapt_mass"], plant=f"params/{plant}.toml")
    q, qd, qdd = (a[: int((sc.settle + 7.0) * 1000)] for a in sc.setpoints(1000.0))
    m = runner.run(sc, setpoints=(q, qd, qdd)).metrics
    assert m["faults"] == 0 and m["max_error_after_deg"] <= 0.3, m


def test_adaptation_fault_when_the_estimate_runs_away():
    """Measured torques far beyond what any follower within the bounds explains: the raw estimate leaves
    ADAPT_FAULT_RANGE sigma and the fault bit latches, motors stopped."""
    c = CController(GEN / "c", overrides={"TSA_ADAPT": True})
    c.init()
    bit = FAULT_BIT["adapt"]
    faulted = None
    for k in range(3000):
        t = k * 1e-3
        th = 0.1 * np.sin(2 * np.pi * 1.0 * t)
        theta = [th, -th]
        thd = [0.2 * np.pi * np.cos(2 * np.pi * t), -0.2 * np.pi * np.cos(2 * np.pi * t)]
        base = (
            np.array([3.0, 3.0, 3.0]) + 200.0 * np.array([1.0 + th, 1.0 - th, 1.0]) + 1e-3 * (-1) ** k
        )  # a live load cell
        r = c.step(theta, thd, [0.0, 0.0], theta, thd, base, [78.0, 78.0, 78.0])
        if r.faults:
            faulted = r
            break
    assert faulted is not None and faulted.faults & bit
    assert np.all(faulted.motor_command == 0)


def _cap_run(ctrl, trace: list | None = None) -> np.ndarray:
    """Both axes tracking, 5 s at rest (theta = 0, equal tensions: the data excite only the horizontal first
    moments, so forgetting inflates every other direction of P), then 2 s of a small motion with slightly
    uneven tensions; `trace` collects the reference's trace(P / sigma^2) after every period. The used
    estimate."""

    def step(th, thd, f):
        r = ctrl.step(list(th), list(thd), [0.0, 0.0], list(th), list(thd), list(f), [78.0, 78.0, 78.0])
        assert r.faults == 0, r.faults
        if trace is not None:
            trace.append(float(np.sum(np.diag(ctrl.adapt_P) / ctrl.pi_sigma**2)))
        return r

    ctrl.init()
    step([0.001, 0.001], [0.0, 0.0], [3.0, 3.0, 3.0])
    assert step([0.0, 0.0], [0.0, 0.0], [3.0, 3.0, 3.0]).tracking == (1, 1)
    for _ in range(5000):
        step([0.0, 0.0], [0.0, 0.0], [3.0, 3.0, 3.0])
    for k in range(2000):
        t = k * 1e-3
        shape = np.array([1.0, -0.5])
        step(
            0.02 * np.sin(2 * np.pi * t) * shape,
            0.04 * np.pi * np.cos(2 * np.pi * t) * shape,
            3.0 + 0.05 * np.sin(2 * np.pi * np.array([0.7, 0.9, 1.1]) * t),
        )
    return np.array(ctrl.adapt_estimate() if isinstance(ctrl, CController) else ctrl.adapt_pi)


def test_covariance_cap_is_reached_and_the_c_agrees_beyond_it():
    """Bundle README, "Adaptation": forgetting never lifts trace(P / sigma^2) above the prior's (9 for the
    nine base parameters; the prior P = diag(sigma^2)). At rest the forgetting runs into that cap: the
    reference's trace reaches 9 and never exceeds 9 / lambda (one period's forgetting past it); without the
    cap it grows past 11 in the same run. The C's estimate, after the motion that follows, equals the
    reference's (an uncapped C differs by ~0.04 sigma)."""
    from derive import constants as K
    from validate.loop.reference import ReferenceController
    from validate.loop.sil import load_python_model

    p = replace(P, control=replace(P.control, adapt=True))
    ref = ReferenceController(p, load_python_model(GEN))
    trace: list[float] = []
    want = _cap_run(ref, trace)
    prior = 9.0  # sum over the nine parameters of sigma_j^2 / sigma_j^2
    assert max(trace) >= prior and max(trace) <= prior / K.ADAPT_FORGETTING * (1 + 1e-12), max(trace)
    assert sum(t >= prior for t in trace) > 100  # held at the cap, not touched once
    got = _cap_run(CController(GEN / "c", overrides={"TSA_ADAPT": True}))
    assert np.max(np.abs(got - want) / ref.pi_sigma) < 1e-8
    assert np.max(np.abs(want - ref.pi_file) / ref.pi_sigma) > 1e-3  # the estimate did move


def test_the_fused_regression_is_the_regressor_and_the_measured_torque(rng):
    """triad_adapt_regression (what the estimator calls, sin/cos as polynomials) against triad_regressor and
    -J_Lambda f from triad_jacobian (libm's sin/cos), on the joint's range."""
    from derive.functions import build_by_kind

    fns = {s.name: s.function for specs in build_by_kind(P).values() for s in specs}
    fused, reg, jac = fns["triad_adapt_regression"], fns["triad_regressor"], fns["triad_jacobian"]
    for _ in range(30):
        th = rng.uniform(-P.limits.joint_angle, P.limits.joint_angle, 2)
        thd, thdd, f = rng.uniform(-3, 3, 2), rng.uniform(-40, 40, 2), rng.uniform(1, 20, 3)
        Y, y = (np.array(v) for v in fused(th, thd, thdd, f))
        assert np.allclose(Y, np.array(reg(th, thd, thdd)), rtol=1e-12, atol=1e-15)
        assert np.allclose(y.ravel(), -np.array(jac(th)) @ f, rtol=1e-12, atol=1e-15)


def test_in_place_holds_where_each_entry_is_read_before_it_is_written():
    """adaptation.in_place, the check that lets the bundle pass the state as both input and output of
    triad_adapt_rls: true for an entry-wise update, false for a swap (its second read comes after the first
    write of the same memory), and true for the generated step (P and pi_raw in place)."""
    import casadi as ca

    from derive.functions import adaptation, build_by_kind

    x = ca.SX.sym("x", 2)
    assert adaptation.in_place(ca.Function("scale", [x], [2 * x]), {0: 0})
    assert not adaptation.in_place(ca.Function("swap", [x], [ca.vertcat(x[1], x[0])]), {0: 0})
    fns = {s.name: s.function for specs in build_by_kind(P).values() for s in specs}
    assert adaptation.in_place(fns[adaptation.NAME], {0: 1, 3: 2, 4: 3})


def _sigmas(macros: dict) -> tuple[float, float]:
    """(sigma_h, sigma_J) the bundle's C uses: its TSA_ADAPT_SIGMA_H/J macros as given, else the joint's."""
    return tuple(macros.get(f"TSA_ADAPT_SIGMA_{k}", d) for k, d in zip("HJ", prior_scale(P), strict=True))


def _tuning(**macros: float) -> list[float]:
    """adaptation.TUNING's values computed here from the ADAPT_* constants, any of them given as its bundle
    macro's value (e.g. TSA_ADAPT_RANGE=3.0): what the bundle's C table must hold for those macros."""
    from derive import constants as K
    from derive.functions import adaptation

    v = {n: getattr(K, n) for n in ("ADAPT_RANGE", "ADAPT_FAULT_RANGE", "ADAPT_RATE", "ADAPT_P_LIMIT")}
    v |= {k.removeprefix("TSA_"): val for k, val in macros.items()}
    lam, st = K.ADAPT_FORGETTING, K.ADAPT_SIGMA_TAU
    sh, sj = _sigmas(macros)
    pl, step_time = v["ADAPT_P_LIMIT"], P.control.dt * K.ADAPT_EVERY
    t = {
        "noise": lam * st * st,
        "inv_forgetting": 1 / lam,
        "inv_var_h": 1 / sh**2,
        "inv_var_j": 1 / sj**2,
        "p_bound_hh": pl * sh * sh,
        "p_bound_hj": pl * sh * sj,
        "p_bound_jj": pl * sj * sj,
        "raw_h": K.ADAPT_RAW_LIMIT * sh,
        "raw_j": K.ADAPT_RAW_LIMIT * sj,
        "det_min": K.adapt_det_min(),
        "range_h": v["ADAPT_RANGE"] * sh,
        "range_j": v["ADAPT_RANGE"] * sj,
        "fault_h": v["ADAPT_FAULT_RANGE"] * sh,
        "fault_j": v["ADAPT_FAULT_RANGE"] * sj,
        "rate_h": v["ADAPT_RATE"] * sh * step_time,
        "rate_j": v["ADAPT_RATE"] * sj * step_time,
        "j_min": K.ADAPT_J_MIN,
    }
    return [t[n] for n in adaptation.TUNING]


def test_a_period_without_information_leaves_the_estimator_state_bit_for_bit(rng):
    """triad_adapt_rls where det S <= ADAPT_DET_MIN (the bundle's gate): the next covariance, raw estimate and
    estimate used are its inputs exactly and no fault, so the step in place needs no copy; above the gate they
    move as the least-squares update (written here with NumPy) and the rate limit say."""
    from derive import constants as K
    from derive.functions import adaptation, build_by_kind

    fn = {s.name: s.function for specs in build_by_kind(P).values() for s in specs}[adaptation.NAME]
    sigma = prior_sigma(P)
    A = rng.normal(size=(9, 9))
    cov = np.diag(sigma) @ (A @ A.T / 9 + np.eye(9)) @ np.diag(sigma) * 0.5
    Yf, yf = rng.normal(size=(2, 9)) * 0.01, rng.normal(size=2) * 1e-3
    Yf[0, 3] = Yf[1, 0] = 0.0  # Y_b's structural zeros (the low-pass keeps them)
    pi_raw = base_parameters_of(P) + 0.1 * sigma * rng.normal(size=9)
    lam, st = K.ADAPT_FORGETTING, K.ADAPT_SIGMA_TAU
    tuning = _tuning()
    pi_used = base_parameters_of(P) + 0.05 * sigma * rng.normal(size=9)

    def run(values):
        out = [np.array(v) for v in fn(cov, Yf, yf, pi_raw, pi_used, values)]
        return [v.ravel() if i != 1 else v for i, v in enumerate(out)]

    det, cov_next, raw_next, used_next, dpi, beyond = run(tuning)
    det_min = tuning[adaptation.TUNING.index("det_min")]
    assert det.item() > det_min and beyond.item() <= 0
    assert np.max(np.abs(cov_next - cov)) > 0 and np.max(np.abs(raw_next - pi_raw)) > 0
    # the reference's update (validate/loop/reference.py): K = P Yf^T S^-1, P - K Yf P, forgetting
    S = lam * st * st * np.eye(2) + Yf @ cov @ Yf.T
    gain = cov @ Yf.T @ np.linalg.inv(S)
    want = cov - gain @ Yf @ cov
    want = want / lam if np.sum(np.diag(want) / sigma**2) < 9.0 else want
    assert np.allclose(cov_next, want, rtol=1e-9, atol=1e-18)
    raw_want = pi_raw + gain @ (yf - Yf @ pi_raw)
    assert np.allclose(raw_next, raw_want, rtol=1e-9, atol=1e-15)
    # the estimate used: towards the raw one projected (pi_b +- ADAPT_RANGE sigma, inertias >= ADAPT_J_MIN)
    # by at most ADAPT_RATE sigma per estimator step's time (the reference's order)
    pi_file = base_parameters_of(P)
    target = pi_file + np.clip(raw_want - pi_file, -K.ADAPT_RANGE * sigma, K.ADAPT_RANGE * sigma)
    target[3:6] = np.maximum(target[3:6], K.ADAPT_J_MIN)
    limit = K.ADAPT_RATE * sigma * (P.control.dt * K.ADAPT_EVERY)
    step = np.clip(target - pi_used, -limit, limit)
    assert np.allclose(used_next, pi_used + step, rtol=1e-12, atol=1e-15) and np.max(np.abs(step)) > 0
    assert np.array_equal(dpi, used_next - base_parameters_of(P))
    tuning[adaptation.TUNING.index("det_min")] = 2 * det.item()  # the same data, below the gate
    det2, cov2, raw2, used2, _, beyond2 = run(tuning)
    assert det2.item() == det.item() and beyond2.item() <= 0
    assert np.array_equal(cov2, np.triu(cov) + np.triu(cov, 1).T) and np.array_equal(raw2, pi_raw)
    assert np.array_equal(used2, pi_used)


def test_the_bundle_passes_every_tuning_entry_the_generated_step_reads():
    """The bundle's table of ADAPT_* macros (tsa_controller.c) has one initializer per entry of
    adaptation.TUNING, in a table of that size: fewer would leave C's zeros where a bound belongs."""
    import re

    from derive.functions import adaptation

    text = (GEN / "c" / "tsa_controller.c").read_text()
    m = re.search(r"tsa_adapt_tuning\[(\d+)\] = \{(.*?)\};", text, re.S)
    assert m is not None
    entries = [
        e for e in re.sub(r"\([^()]*\)", "", re.sub(r"\([^()]*\)", "", m.group(2))).split(",") if e.strip()
    ]
    assert int(m.group(1)) == len(adaptation.TUNING) == len(entries), (m.group(1), len(entries))


ZOO = ROOT / "tests" / "fixtures" / "zoo"
ADAPT_ON = replace(SCENARIOS["both"], param_changes=(("control.adapt", True),))


def _adapt_run(fixture: Path, seconds: float, python_controller: bool = False):
    rate = load(fixture).control.rate
    q, qd, qdd = (a[: int(seconds * rate)] for a in ADAPT_ON.setpoints(rate))
    return runner.run(ADAPT_ON, fixture, setpoints=(q, qd, qdd), python_controller=python_controller)


def test_c_matches_reference_with_adaptation_on_another_joint():
    """triad_adapt_rls is generated per joint (the file's pi_b folded in, Y_b's zeros from the
    derivation). On a zoo design with l2 = 9 mm, a lateral centre of mass, gravity tilted 34 deg and a full
    inertia at 1267 Hz (the encoder_angle fixture, adaptation on, its own synthesized gains) the C bundle and
    the Python reference (the estimator in NumPy) agree in closed loop over 3 s of both, fault-free, and the
    C's estimate has moved off the file's pi_b."""
    c, r = _adapt_run(ZOO / "encoder_angle.toml", 3.0), _adapt_run(ZOO / "encoder_angle.toml", 3.0, True)
    assert c.metrics["faults"] == r.metrics["faults"] == 0
    diff = np.max(np.abs(c.log.stack("theta", 2) - r.log.stack("theta", 2)))
    assert diff < 1e-9, diff
    p = load(ZOO / "encoder_angle.toml")
    moved = np.abs(np.array(c.metrics["adapt_estimate"]) - base_parameters_of(p)) / prior_sigma(p)
    assert np.max(moved) > 1e-4, moved  # in prior standard deviations: far above rounding


def test_adaptation_holds_the_lateral_com_joint():
    """The lateral_com fixture (73 g, l2 = 2.3 mm, its centre of mass 5 mm off the axis, 572 Hz) with
    control.adapt = true, plant = model, noise-free: both for 3 s, fault-free, within 0.05 deg, and the
    estimate stays near the file's pi_b. With priors sized for the paper's payloads (0.05 kg m, "0.5 kg at
    10 cm", a hundred times this follower's) and 1 sigma per second its first moment ran off to four times
    the file's and the motors left their stroke at 1.36 s."""
    fixture = ZOO / "lateral_com.toml"
    m = _adapt_run(fixture, 3.0).metrics
    assert m["faults"] == 0
    assert runner.worst_error(m) < 0.05
    sigma_h = prior_scale(load(fixture))[0]
    drift = np.abs(np.array(m["adapt_estimate"][:3]) - base_parameters_of(load(fixture))[:3])
    assert np.max(drift) < 0.5 * sigma_h, drift


@pytest.mark.parametrize(
    "path",
    [PARAMS / "paper_auto.toml", PARAMS / "mass_envelope.toml", PARAMS / "mass_plus300.toml"]
    + sorted(ZOO.glob("*.toml")),
    ids=lambda p: p.stem,
)
def test_the_adaptation_priors_come_from_the_joint(path):
    """prior_scale's promises to a user: it scales with the payload (the follower's mass and inertia doubled
    double both sigmas); without an [envelope] a follower twice as heavy as the file's (its first moment and
    pivot inertia doubled: one sigma or less away) is inside the projection box; with one, every payload it
    declares sits inside the box and well inside the fault range."""
    from derive import constants as K
    from derive.model.regressor import envelope_bounds

    p = load(path)
    sigma_h, sigma_j = prior_scale(p)
    sigma = prior_sigma(p)
    if p.envelope is None:
        f = p.follower
        heavy = replace(
            p, follower=replace(f, mass=2 * f.mass, inertia=tuple(tuple(2 * v for v in r) for r in f.inertia))
        )
        assert np.allclose(prior_scale(heavy), (2 * sigma_h, 2 * sigma_j), rtol=1e-12)
        away = np.abs(base_parameters_of(heavy) - base_parameters_of(p)) / sigma
        assert np.all(away <= K.ADAPT_RANGE), away
    else:
        lo, hi = envelope_bounds(p, sigma, K.ADAPT_ENVELOPE_MARGIN)
        design = base_parameters_of(p.controller_view())
        reach = np.maximum(np.abs(lo - design), np.abs(hi - design)) / sigma
        assert np.all(reach <= K.ADAPT_RANGE), reach
        assert np.all(reach < K.ADAPT_FAULT_RANGE / 2), reach


PROBE = r"""
#include <stdio.h>
#include "tsa_controller.c"
int main(void) {
    tsa_controller c;
    tsa_measurement m = {{0.05, -0.08}, {0.4, 0.3}, {3.5, 4.2, 3.9}, {70.0, 75.0, 80.0}};
    uint32_t faults;
    int j;
    tsa_controller_init(&c);
    c.adapt_prev_rate[0] = 0.2; c.adapt_prev_rate[1] = 0.45;
    for (j = 0; j < 18; ++j) { c.adapt_Yf[j] = (j == 1 || j == 6) ? 0.0 : 0.01 * (double)((j % 5) - 2); }
    c.adapt_yf[0] = 2e-3; c.adapt_yf[1] = -1e-3;
    for (j = 0; j < 9; ++j) {  /* raw estimates between the projection and the fault range, the estimate */
        const double side = (j % 2) ? 1.0 : -1.0;    /* used just inside the projection range */
        const double sigma = (j < 3) ? TSA_ADAPT_SIGMA_H : TSA_ADAPT_SIGMA_J;
        c.adapt_pi_raw[j] = c.adapt_pi[j] + side * PROBE_RAW * sigma;
        c.adapt_pi[j] += side * PROBE_USED * sigma;
    }
    faults = tsa_adapt_rls(&c, &m);
    printf("%u\n", faults);
    for (j = 0; j < 81; ++j) { printf("%.17g\n", c.adapt_P[j]); }
    for (j = 0; j < 9; ++j) {
        printf("%.17g %.17g %.17g\n", c.adapt_pi_raw[j], c.adapt_pi[j], c.adapt_dpi[j]);
    }
    for (j = 0; j < 18; ++j) { printf("%.17g\n", c.adapt_Yf[j]); }
    return 0;
}
"""


def _probe(
    tmp_path, raw: float, used: float, *defines: str
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """PROBE built against the generated bundle with -DTSA_ADAPT=1 and ``defines``, its raw estimate ``raw``
    and its estimate used ``used`` sigma off the file's pi_b: (faults, P 9 x 9, [pi_raw, pi, dpi] 9 x 3, Yf)
    after one tsa_adapt_rls."""
    import subprocess

    (tmp_path / "probe.c").write_text(f"#define PROBE_RAW {raw!r}\n#define PROBE_USED {used!r}\n" + PROBE)
    exe = tmp_path / "probe"
    sources = [str(tmp_path / "probe.c"), str(GEN / "c" / "triad_model.c")]
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-DTSA_ADAPT=1",
            *defines,
            "-I",
            str(GEN / "c"),
            *sources,
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    estimates = np.array([[float(x) for x in line.split()] for line in lines[82:91]])
    P_c = np.array([float(x) for x in lines[1:82]]).reshape(9, 9)
    return int(lines[0]), P_c, estimates, np.array([float(x) for x in lines[91:109]])


@pytest.mark.parametrize(
    "macros",
    [
        {},
        {
            "TSA_ADAPT_RANGE": 3.0,
            "TSA_ADAPT_FAULT_RANGE": 7.0,
            "TSA_ADAPT_RATE": 2.0,
            "TSA_ADAPT_P_LIMIT": 4.0,
        },
        # priors 20x the joint's: the estimate used still reaches the projection's edge (its bound follows)
        {"TSA_ADAPT_SIGMA_H": 20 * prior_scale(P)[0], "TSA_ADAPT_SIGMA_J": 20 * prior_scale(P)[1]},
    ],
)
def test_the_c_estimator_step_equals_the_generated_function_with_the_tuning_its_macros_give(tmp_path, macros):
    """tsa_adapt_rls in the bundle's C (a probe that includes tsa_controller.c, a crafted state whose raw
    estimate lies between the projection range and the fault range) against triad_adapt_rls evaluated by
    CasADi with the tuning computed here from the same macros' values: the covariance, both estimates, dpi and
    the fault agree, with the defaults and with four macros overridden at compile time. A tuning entry the C
    table misplaces (RANGE for FAULT_RANGE, say) fails it."""
    from derive import constants as K
    from derive.functions import adaptation, build_by_kind

    rng_ = macros.get("TSA_ADAPT_RANGE", K.ADAPT_RANGE)
    # sigma: the raw estimate projected, not faulted
    raw = 0.5 * (rng_ + macros.get("TSA_ADAPT_FAULT_RANGE", K.ADAPT_FAULT_RANGE))
    used0 = rng_ - 1e-3  # sigma: one rate step from the projection's edge
    c_faults, c_P, c_est, c_Yf = _probe(
        tmp_path, raw, used0, *(f"-D{k}={val!r}" for k, val in macros.items())
    )
    # the same step here: the regression and the low-pass, then the generated step with the tuning
    fns = {s.name: s.function for specs in build_by_kind(P).values() for s in specs}
    sigma_h, sigma_j = _sigmas(macros)
    sigma, pi_file = np.array([sigma_h] * 3 + [sigma_j] * 6), base_parameters_of(P)
    accel = (np.array([0.4, 0.3]) - np.array([0.2, 0.45])) * (P.control.rate / K.ADAPT_EVERY)
    Y, y = (
        np.array(a) for a in fns["triad_adapt_regression"]([0.05, -0.08], [0.4, 0.3], accel, [3.5, 4.2, 3.9])
    )
    a = 1.0 - np.exp(-2.0 * np.pi * K.ADAPT_FILTER_HZ * P.control.dt * K.ADAPT_EVERY)
    Yf0 = np.array([0.0 if k in (1, 6) else 0.01 * ((k % 5) - 2) for k in range(18)]).reshape(9, 2).T
    Yf = Yf0 + a * (Y - Yf0)
    yf = np.array([2e-3, -1e-3]) + a * (y.ravel() - np.array([2e-3, -1e-3]))
    side = np.array([1.0 if j % 2 else -1.0 for j in range(9)])
    pi_raw, pi_used = pi_file + side * raw * sigma, pi_file + side * used0 * sigma
    out = fns[adaptation.NAME](np.diag(sigma**2), Yf, yf, pi_raw, pi_used, _tuning(**macros))
    det, P_next, raw_next, used, dpi, beyond = (np.array(o) for o in out)
    assert det.item() > K.adapt_det_min()
    assert np.allclose(c_Yf, Yf.T.ravel(), rtol=1e-13, atol=1e-16)
    assert np.allclose(c_P, P_next, rtol=1e-12, atol=1e-20)
    for col, want in enumerate((raw_next.ravel(), used.ravel(), dpi.ravel())):
        assert np.allclose(c_est[:, col], want, rtol=1e-12, atol=1e-15), (col, c_est[:, col], want)
    assert c_faults == (64 if beyond.item() > 0 else 0)
    # the raw estimate sits between the ranges: no fault, and the estimate used reaches the projection's edge
    # (the first moments; an inertia's edge may be below ADAPT_J_MIN)
    assert np.max(np.abs(raw_next.ravel() - pi_file) / sigma) > rng_ and c_faults == 0
    beyond_range = np.abs(raw_next.ravel()[:3] - pi_file[:3]) / sigma[:3] > rng_
    assert beyond_range.any()
    assert np.allclose((np.abs(c_est[:3, 1] - pi_file[:3]) / sigma[:3])[beyond_range], rng_, rtol=1e-9)


def test_the_c_estimator_step_without_information_leaves_its_state_bit_for_bit(tmp_path):
    """The gate in the C itself (the probe above, compiled with ADAPT_DET_MIN above any det S): the low-pass
    runs, and the covariance and both estimates stay exactly as they were, no fault; C's fmin and fmax,
    not CasADi's evaluator, are what carry it."""
    from derive import constants as K

    faults, c_P, c_est, c_Yf = _probe(tmp_path, 7.0, K.ADAPT_RANGE - 1e-3, "-DTSA_ADAPT_DET_MIN=1e30")
    sigma, pi_file = prior_sigma(P), base_parameters_of(P)
    side = np.array([1.0 if j % 2 else -1.0 for j in range(9)])
    assert faults == 0
    assert np.array_equal(c_P, np.diag(sigma**2))
    used = pi_file + side * (K.ADAPT_RANGE - 1e-3) * sigma
    assert np.array_equal(c_est[:, 0], pi_file + side * 7.0 * sigma) and np.array_equal(c_est[:, 1], used)
    assert np.any(c_Yf != 0)  # the low-pass ran
