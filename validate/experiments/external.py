"""External forces (Section V-E): how the bundle's momentum observer did against the torque the harness
applied (scenarios with ``external``: ``load_step``, ``load_step_reject``, ``push``), and the false-flag
study over the tracking scenarios (the observer on, no external torque at all).

Goals (issue 31): the estimate within 5 % of the applied torque (or 1 mN m, the larger) after three of
the observer's time constants; a step flagged as a contact within 10 ms; no flag without a push."""

from __future__ import annotations

import numpy as np

from derive.model.observer import observer_constants
from derive.params import Params

ESTIMATE_RTOL, ESTIMATE_ATOL = 0.05, 1e-3  # the estimate's goal: 5 % of the torque, or 1 mN m
DETECTION_DEADLINE_S = 0.010  # a step flagged within 10 ms
SETTLE_TIME_CONSTANTS = 3.0  # the estimate is judged after 3 / K_O


def observer_metrics(sc, p: Params, log) -> dict:
    """Per push of ``sc.external``: the estimate's worst error once settled (N m) and its goal, the
    contact flag's latency (s); and whether the flag rose before the first push (a false flag)."""
    t = log["t"]
    applied, estimate = log.stack("external_torque", 2), log.stack("external_torque_estimate", 2)
    contact = log["contact"] > 0
    faults = log["faults"].astype(int)
    k_o = observer_constants(p)["gain"]
    pushes = []
    first_start = min((sc.settle + start for _, start, _, _ in sc.external), default=np.inf)
    for axis, start, stop, value in sc.external:
        t0 = sc.settle + start
        t1 = t[-1] if stop is None else sc.settle + stop
        settled = (t >= t0 + SETTLE_TIME_CONSTANTS / k_o) & (t <= t1) & (faults == 0)
        err = (
            np.abs(estimate[settled, axis] - applied[settled, axis]) if settled.any() else np.array([np.nan])
        )
        goal = max(ESTIMATE_RTOL * abs(value), ESTIMATE_ATOL)
        flagged = np.where(contact & (t >= t0))[0]
        latency = float(t[flagged[0]] - t0) if len(flagged) else None
        pushes.append(
            {
                "axis": axis,
                "from_s": t0,
                "until_s": None if stop is None else t1,
                "torque_Nm": value,
                "estimate_max_error_Nm": float(np.max(err)) if np.isfinite(err).all() else None,
                "estimate_goal_Nm": goal,
                "estimate_met": bool(np.isfinite(err).all() and np.max(err) <= goal),
                "contact_latency_s": latency,
                "detection_met": latency is not None and latency <= DETECTION_DEADLINE_S,
            }
        )
    before = t < first_start
    return {
        "gain_per_s": k_o,
        "threshold_Nm": observer_constants(p)["threshold"],
        "pushes": pushes,
        "false_contact": bool(np.any(contact & before)),
        "max_estimate_before_Nm": float(np.max(np.abs(estimate[before]))) if before.any() else 0.0,
    }


HOLD_SETTLE_S = 0.2  # "stop": the hold is judged from this long after the contact flag rose


def wall_metrics(sc, p: Params, log) -> dict:
    """An obstacle in the follower's path (``sc.wall``): the peak contact torque it exerted (N m, the issue's
    contact force about the joint axis), when the flag rose and where, the least string tension while the
    loop ran fault-free after the pretension (N; the comply goal: never below f_min), and the hold: the
    largest distance (deg) of the contact axis from the angle at the flag, from HOLD_SETTLE_S after it on."""
    t, faults = log["t"], log["faults"].astype(int)
    axis = sc.wall[0][0]
    applied = log.stack("external_torque", 2)[:, axis]
    contact = log["contact"] > 0
    theta = log.stack("theta", 2)[:, axis]
    flagged = np.where(contact)[0]
    at = int(flagged[0]) if len(flagged) else None
    tracking = (log["tracking0"] > 0) & (log["tracking1"] > 0) & (faults == 0)
    tensions, asked = log.stack("f", 3)[tracking], log.stack("fs", 3)[tracking]
    held = (t >= t[at] + HOLD_SETTLE_S) & (faults == 0) if at is not None else np.zeros(len(t), bool)
    return {
        "peak_contact_torque_Nm": float(np.max(np.abs(applied))),
        "contact_time_s": float(t[at]) if at is not None else None,
        "contact_angle_deg": float(np.degrees(theta[at])) if at is not None else None,
        "min_tension_N": float(tensions.min()) if len(tensions) else None,
        "min_tension_asked_N": float(asked.min()) if len(asked) else None,
        "f_min_N": p.string.f_min,
        "hold_max_deviation_deg": float(np.degrees(np.max(np.abs(theta[held] - theta[at]))))
        if held.any()
        else None,
    }
