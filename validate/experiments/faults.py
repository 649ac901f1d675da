"""Fault injection in closed loop: the both-axes trajectory with one fault injected
mid-run; when the fault bit rose, what the motors did, the joint's excursion after.

Runs with the tuned tracking gains of params/paper.toml when the paper's do not
hold the loop (the detection logic does not depend on the gains).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.model.plant_numbers import stroke_limit_angle
from derive.params import load

from ..loop.binding import FAULT_BITS
from ..loop.plant import Event, PlantConfig
from ..loop.sil import COLUMNS, ClosedLoop, load_python_model
from . import runner
from .scenarios import SCENARIOS
from .waveforms import ramp

STRING_BREAK, LOAD_CELL_STUCK, LOAD_CELL_NAN, IMU_DROPOUT, ENCODER_JUMP = 1, 2, 3, 4, 5
BIT = {name: i for i, name in enumerate(FAULT_BITS)}
INJECT_AT_S = 5.2  # mid-move on the both-axes trajectory (the joint and the motors are moving)
AFTER_S = 1.5  # how long to keep simulating after the injection
OVERTWIST_MOTOR_MAX = 100.0  # rad: a user's limits.motor_angle_max below the stroke limit


@dataclass(frozen=True)
class FaultCase:
    key: str
    what: str
    expected_bit: str
    deadline: str  # "period" or "slack_time": allowed detection latency
    event: tuple | None = None  # (kind, channel, duration_steps or -1, value)


CASES = [
    FaultCase(
        "string_break", "string 1 (top) stops pulling", "slack", "slack_time", (STRING_BREAK, 0, -1, 0.0)
    ),
    FaultCase(
        "load_cell_stuck",
        "load cell 2 (left) holds its last value",
        "load_cell",
        "slack_time",
        (LOAD_CELL_STUCK, 1, -1, 0.0),
    ),
    FaultCase(
        "load_cell_nan",
        "load cell 3 (right) reads NaN for 20 ms",
        "nonfinite",
        "period",
        (LOAD_CELL_NAN, 2, 20, 0.0),
    ),
    FaultCase(
        "imu_dropout", "joint angle reads NaN for 10 ms", "nonfinite", "period", (IMU_DROPOUT, 0, 10, 0.0)
    ),
    FaultCase(
        "encoder_jump", "motor 1 angle jumps by +50 rad", "motor_angle", "period", (ENCODER_JUMP, 0, -1, 50.0)
    ),
    FaultCase(
        "overtwist",
        "roll ramp (0.3 rad/s) past the reach of the strings; limits.motor_angle_max = "
        f"{OVERTWIST_MOTOR_MAX:g} rad",
        "motor_angle",
        "slack_time",
    ),
    FaultCase("payload_step", "follower mass and inertia double, the controller not told", "", ""),
]


def _gains_file(directory: Path) -> tuple[Path, str]:
    base = runner.ROOT / "params" / "paper.toml"
    probe = runner.run(SCENARIOS["both"], base)
    if runner.holds(probe.metrics):
        return base, "the paper's"
    gains, _ = runner.tune(SCENARIOS["both"], base)
    f = runner.tuned_params_file(base, gains, directory)
    return f, f"tuned (k_p={gains['kp']:g}, k_i={gains['ki']:g}, k_d={gains['kd']:g})"


def _finite_columns(log) -> np.ndarray:
    """Every logged column except the injected measurements themselves (NaN by construction)."""
    keep = [i for i, c in enumerate(COLUMNS) if not c.startswith(("theta_meas", "force_meas"))]
    return log.data[:, keep]


def run_case(case: FaultCase, params_file: Path, directory: Path) -> dict:
    p = load(params_file)
    sc = SCENARIOS["both"]
    rate = p.control.rate
    k_inj = int(round(INJECT_AT_S * rate))
    n = int(round((INJECT_AT_S + AFTER_S) * rate))
    q, qd, qdd = (a[:n] for a in sc.setpoints(rate))
    pf = params_file
    if case.key == "overtwist":
        pf = runner.variant(
            params_file, {"limits.motor_angle_max": OVERTWIST_MOTOR_MAX}, f"{p.name}_overtwist", directory
        )
        pre = [np.zeros((k_inj, 2))] * 3
        body = ramp(0, 1.0, rate, velocity=0.3, accel=1.0, duration=AFTER_S + 2.0)
        q, qd, qdd = (np.vstack([a, b]) for a, b in zip(pre, body, strict=True))
        n = len(q)
    events = ()
    if case.event:
        kind, ch, dur, value = case.event
        events = (Event(kind, ch, k_inj, k_inj + dur if dur > 0 else -1, value),)
    pp, out = runner.bundle_for(pf)
    loop = ClosedLoop(out, out, PlantConfig(pp, events=events))
    lam = np.array(load_python_model(out).load("triad_lambda")([0.0, 0.0])).ravel()
    loop.reset(theta_s=runner.wound_motor_angles(pp, lam))
    if case.key == "payload_step":
        log1, _ = loop.run(q[:k_inj], qd[:k_inj], qdd[:k_inj])
        heavy = runner.variant(
            params_file,
            {
                "follower.mass": 2 * p.follower.mass,
                "follower.inertia": [[2 * v for v in row] for row in p.follower.inertia],
            },
            f"{p.name}_payload",
            directory,
        )
        hp, hout = runner.bundle_for(heavy)
        loop2 = ClosedLoop(out, hout, PlantConfig(hp), controller=loop.controller)
        loop2.handover(loop)
        log2, _ = loop2.run(q[k_inj:], qd[k_inj:], qdd[k_inj:])
        data = np.vstack([log1.data, log2.data])
        log = type(log1)(data)
    else:
        log, _ = loop.run(q, qd, qdd)
    t = log["t"]
    faults = log["faults"].astype(int)
    cmds = log.stack("cmd", 3)
    result = {
        "key": case.key,
        "what": case.what,
        "expected_bit": case.expected_bit,
        "inject_at_s": k_inj / rate,
        "faults": int(np.bitwise_or.reduce(faults)),
    }
    finite = bool(np.all(np.isfinite(_finite_columns(log))))
    result["log_finite"] = finite
    err = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2)))
    if case.key == "payload_step":
        after = t > k_inj / rate
        result.update(
            {
                "detected": False,
                "max_abs_error_deg_after": [float(v) for v in err[after].max(axis=0)],
                "max_abs_error_deg_before": [float(v) for v in err[(t > sc.settle) & ~after].max(axis=0)],
            }
        )
        result["_log"] = log
        return result
    ref_k = k_inj
    if case.key == "overtwist":
        ma = log.stack("motor_angle", 3)
        over = np.where(ma.max(axis=1) > OVERTWIST_MOTOR_MAX)[0]
        ref_k = int(over[0]) if len(over) else len(t) - 1  # the sample at which a motor passed the limit
    bit = 1 << BIT[case.expected_bit]
    hit = np.where(faults & bit)[0]
    k_det = int(hit[0]) if len(hit) else None
    # Log row k holds the output of step k (sampled at t = k dt, logged at (k + 1) dt).
    latency = None if k_det is None else (k_det - ref_k) / rate
    allowed = 1 / rate if case.deadline == "period" else p.limits.slack_time + 1 / rate
    zero_after = bool(k_det is not None and np.all(cmds[k_det:] == 0))
    theta = log.stack("theta", 2)
    excursion = None if k_det is None else float(np.degrees(np.abs(theta[k_det:] - theta[k_det]).max()))
    result.update(
        {
            "detected": k_det is not None,
            "detected_at_s": None if k_det is None else k_det / rate,
            "latency_s": latency,
            "allowed_latency_s": allowed,
            "within_deadline": latency is not None and latency <= allowed + 1e-12,
            "other_bits_first": int(faults[k_det] & ~bit) if k_det is not None else int(faults.max()),
            "commands_zero_after": zero_after,
            "excursion_after_deg": excursion,
            "motor_angle_max_rad": float(log.stack("motor_angle", 3).max()),
            "stroke_limit_rad": stroke_limit_angle(p),
        }
    )
    result["_log"] = log
    return result


def run_all(directory: Path, progress=None) -> tuple[dict, str]:
    params_file, gains = _gains_file(directory)
    results = {}
    for case in CASES:
        results[case.key] = run_case(case, params_file, directory)
        if progress:
            progress()
    return results, gains
