"""The f_min experiment (Section IV-C.2, Fig. 17) and its online variant's verdict.

``fmin_sweep`` rebuilds the bundle at each pretension f_min and ramps the roll setpoint until the
experiment's stop rule (the smallest motor angle at 2 pi): the roll reached there against f_min is the
joint range that pretension buys, its slope the paper's 4.004 / -6.062 deg/N. ``fmin_online_summary``
holds the ``fmin_online`` scenario (f_min moved mid-ramp through the bundle's set_f_min) to that slope:
a live change of f_min should move the range as much as a rebuilt bundle would. Both run on runner.run;
they live apart from it because they are one experiment's protocol, not the running of a scenario.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from derive.params import load

from .bundles import bundle_for, variant
from .runner import run
from .scenarios import FMIN_ONLINE_TO, FMIN_VALUES, SCENARIOS
from .waveforms import ramp


def fmin_sweep(
    params_file: Path | str,
    directory: Path,
    values=FMIN_VALUES,
    duration: float = 60.0,
    progress=None,
    map_fn=map,
) -> dict:
    """Section IV-C.2: for each f_min, ramp the roll setpoint up (then down) until the smallest
    motor angle reaches 2 pi (the experiment's stop rule); the roll angle there against f_min.
    The f_min files' bundles are built first with ``map_fn`` (an executor's map builds them in parallel)."""
    base = load(params_file)
    sc = replace(SCENARIOS["roll"], key="fmin_sweep", trajectory="hold")
    rows = []
    files = [
        variant(params_file, {"string.f_min": fmin}, f"{base.name}_fmin{int(round(fmin * 100))}", directory)
        for fmin in values
    ]
    list(map_fn(bundle_for, files))
    for fmin, pf in zip(values, files, strict=True):
        p = load(pf)
        for direction, label in ((1.0, "upper"), (-1.0, "lower")):
            settle = np.zeros((int(sc.settle * p.control.rate), 2))
            q, qd, qdd = ramp(0, direction, p.control.rate, duration=duration)
            sp = tuple(np.vstack([settle, a]) for a in (q, qd, qdd))
            r = run(sc, pf, setpoints=sp, stop_motor_angle=2 * math.pi)
            log = r.log
            stopped = len(log["t"]) < len(sp[0])
            theta_stop = float(np.degrees(log["theta0"][-1]))
            ma = log.stack("motor_angle", 3)[-1]
            rows.append(
                {
                    "f_min": fmin,
                    "direction": label,
                    "stopped_by_rule": bool(stopped),
                    "roll_at_stop_deg": theta_stop,
                    "faults": r.metrics["faults"],
                    "smallest_motor_angle_rad": float(ma.min()),
                    "largest_motor_angle_rad": float(ma.max()),
                    "time_s": float(log["t"][-1]),
                }
            )
            if progress:
                progress()
    out = {"rows": rows, "params": str(params_file)}
    for label in ("upper", "lower"):
        pts = [
            (r["f_min"], r["roll_at_stop_deg"])
            for r in rows
            if r["direction"] == label and r["stopped_by_rule"]
        ]
        out[f"{label}_slope_deg_per_N"] = (
            float(np.polyfit(*zip(*pts, strict=True), 1)[0]) if len(pts) >= 2 else None
        )
    return out


FMIN_ONLINE_TOLERANCE = 0.25  # issue goal: the live range change within 25 % of the sweep's prediction


def fmin_online_summary(online: dict, sweep: dict, f_min_from: float) -> dict:
    """The fmin_online run against the f_min sweep (same gains): the roll reached at the stop rule
    after f_min was moved mid-ramp, minus the sweep's at the file's f_min, against what the
    sweep's upper slope predicts for the change of f_min."""
    fixed = [
        r
        for r in sweep["rows"]
        if r["direction"] == "upper" and math.isclose(r["f_min"], f_min_from) and r["stopped_by_rule"]
    ]
    slope = sweep.get("upper_slope_deg_per_N")
    out = {
        "f_min_from_N": f_min_from,
        "f_min_to_N": FMIN_ONLINE_TO,
        "roll_at_stop_deg": online.get("roll_at_stop_deg"),
        "faults": online["faults"],
        "fixed_roll_at_stop_deg": fixed[0]["roll_at_stop_deg"] if fixed else None,
        "slope_deg_per_N": slope,
        "tolerance": FMIN_ONLINE_TOLERANCE,
    }
    if fixed and slope is not None and online.get("stopped_by_rule"):
        change = online["roll_at_stop_deg"] - fixed[0]["roll_at_stop_deg"]
        predicted = slope * (FMIN_ONLINE_TO - f_min_from)
        out.update(
            {
                "range_change_deg": change,
                "predicted_change_deg": predicted,
                "relative_deviation": abs(change - predicted) / abs(predicted),
            }
        )
        out["met"] = online["faults"] == 0 and out["relative_deviation"] <= FMIN_ONLINE_TOLERANCE
    else:
        out.update(
            {"range_change_deg": None, "predicted_change_deg": None, "relative_deviation": None, "met": False}
        )
    return out
