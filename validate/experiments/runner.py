"""Run scenarios: generate (and cache) the bundle for each parameter file, run the
closed loop, measure, and tune where the paper's gains do not hold the loop. The files and bundles
themselves are validate/experiments/bundles.py's (their names stay importable from here); the f_min
experiment built on run() is validate/experiments/fmin_study.py."""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from derive.model.plant_numbers import wound_motor_angles as wound_motor_angles  # re-exported
from derive.params import Params, load
from derive.resources import DATA
from derive.synthesis.resolve import SynthesisError, resolve

from ..loop.plant import Event, PlantConfig, rest_motor_angles
from ..loop.sil import (
    EVENT_EXTERNAL_TORQUE,
    EVENT_SET_F_MIN,
    EVENT_SUPPORT,
    EVENT_WALL,
    ClosedLoop,
    Log,
    load_python_model,
)
from .bundles import CACHE, auto_params_file, bundle_for, variant
from .scenario_type import Scenario
from .waveforms import TABLE_III, chirp_cycle_samples

ROOT = DATA  # scenarios name their parameter files relative to the toolchain's data
HOLD_LIMIT_DEG = 5.0  # a run "holds the loop" when it never faults and stays within this error
TUNING_GRID = {
    "kp": (100.0, 300.0, 1000.0, 3000.0, 10000.0),
    "ki": (0.0, 35.0, 350.0),
    "kd": (5.0, 20.0, 50.0),
}


@contextlib.contextmanager
def pool_map():
    """A map over VALIDATE_WORKERS spawned processes (default 2; 1: the built-in map, in this process),
    its results in the order of its inputs."""
    workers = int(os.environ.get("VALIDATE_WORKERS", "2"))
    if workers <= 1:
        yield map
        return
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield pool.map


@dataclass
class Result:
    key: str
    scenario: Scenario
    params: Params
    log: Log
    metrics: dict
    overrides: dict = field(default_factory=dict)


def measure(
    sc: Scenario, p: Params, log: Log, steps: int, wall: float, substeps: int, short: bool = False
) -> dict:
    """Tracking errors after the settle period (the windup transient), faults, timing."""
    t = log["t"]
    err = np.degrees(log.stack("q", 2) - log.stack("theta", 2))
    faults = log["faults"].astype(int)
    first_fault = float(t[np.argmax(faults > 0)]) if faults.any() else None
    # After the settle period, and only while healthy: once faulted the motors stop and the
    # error only says how far the unactuated joint drifted.
    after = (t > sc.settle + 1e-9) & (faults == 0)
    e = err[after]
    measured = bool(after.any())  # a run faulted before the settle time has no error to report: None
    tracking = log.stack("tracking", 2)
    switch = [float(t[np.argmax(tracking[:, i] > 0)]) if tracking[:, i].any() else None for i in range(2)]
    sim_time = steps * p.control.dt
    finite = np.all(np.isfinite(log.data))
    extra = {}
    if sc.trajectory.startswith("chirp"):
        axis = 0 if sc.trajectory == "chirp_roll" else 1
        start = int(round(sc.settle * p.control.rate))
        cycles = TABLE_III[-1:] if short else TABLE_III
        bounds = np.cumsum([start] + chirp_cycle_samples(p.control.rate, cycles=cycles))
        healthy = np.where(faults == 0, np.abs(err[:, axis]), np.nan)
        per_cycle = []
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            seg = healthy[a:b]
            per_cycle.append(float(np.nanmax(seg)) if len(seg) and np.isfinite(seg).any() else None)
        extra["cycle_max_error_deg"] = per_cycle
        extra["cycles"] = [{"max_velocity": v, "acceleration": a} for v, a in cycles]
    return {
        **extra,
        "max_abs_error_deg": [float(v) for v in np.max(np.abs(e), axis=0)] if measured else None,
        "rms_error_deg": [float(v) for v in np.sqrt(np.mean(e**2, axis=0))] if measured else None,
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "real_time_factor": sim_time / wall if wall > 0 else math.inf,
        "faults": int(np.bitwise_or.reduce(faults)),
        "first_fault_s": first_fault,
        "tracking_switch_s": switch,
        "max_tension_N": float(np.max(log.stack("f", 3))),
        "min_motor_angle_rad": float(np.min(log.stack("motor_angle", 3))),
        "max_motor_angle_rad": float(np.max(log.stack("motor_angle", 3))),
        "substeps": substeps,
        "finite": bool(finite),
        "error_samples": int(after.sum()),
        "error_measured_after_s": sc.settle,
        "error_measured_until_s": first_fault if first_fault is not None else float(t[-1]),
    }


def worst_error(metrics: dict) -> float | None:
    """The larger axis's max error (deg) after the settle time; None when none was measured (a fault
    before it)."""
    err = metrics["max_abs_error_deg"]
    return None if err is None else max(err)


def holds(metrics: dict) -> bool:
    worst = worst_error(metrics)
    return metrics["faults"] == 0 and worst is not None and worst <= HOLD_LIMIT_DEG


def run(
    sc: Scenario,
    params_file: Path | str | None = None,
    short: bool = False,
    overrides: dict[str, float] | None = None,
    plant_params_file: Path | str | None = None,
    plant: PlantConfig | None = None,
    setpoints=None,
    stop_motor_angle: float = -1.0,
    python_controller: bool = False,
    engine: str = "compiled",
) -> Result:
    """One closed-loop run of scenario sc (optionally with another params file or gain overrides);
    engine: the plant's multibody engine ("compiled" or "mujoco")."""
    params_file = params_file or ROOT / sc.params
    changes = dict(sc.param_changes)
    if sc.gains_from is not None:  # the gains synthesized for another file (e.g. the heaviest payload)
        g = resolve(load(auto_params_file(ROOT / sc.gains_from, CACHE / "auto"))).control
        changes.update(
            {
                "control.gains": "manual",
                "control.kps": g.kps,
                **{
                    f"control.{mode}.{k}": getattr(getattr(g, mode), k)
                    for mode in ("windup", "tracking")
                    for k in ("kp", "ki", "kd")
                },
            }
        )
        if g.kw:
            changes["control.kw"] = g.kw
    if plant_params_file is None and sc.plant is not None:
        plant_params_file = ROOT / sc.plant
    if changes:
        base = load(params_file)
        params_file = variant(params_file, changes, f"{base.name}_{sc.key}", CACHE / "variants")
    p, out = bundle_for(params_file)
    pp, pout = bundle_for(plant_params_file) if plant_params_file else (p, out)
    if stop_motor_angle < 0 and sc.stop_motor_angle is not None:
        stop_motor_angle = float(sc.stop_motor_angle)
    events = ()
    if sc.f_min_online is not None:  # (s after the settle, N): the bundle's set_f_min mid-run
        at, value = sc.f_min_online
        events = (
            Event(EVENT_SET_F_MIN, 0, int(round((sc.settle + at) * p.control.rate)), value=float(value)),
        )
    for axis, start, stop, value in sc.external:  # a push or a load on the follower
        rate = pp.control.rate
        events = (
            *events,
            Event(
                EVENT_EXTERNAL_TORQUE,
                axis,
                int(round((sc.settle + start) * rate)),
                -1 if stop is None else int(round((sc.settle + stop) * rate)),
                value=float(value),
            ),
        )
    for axis, angle, stiffness, damping in sc.wall:  # an obstacle in the follower's path
        events = (
            *events,
            Event(
                EVENT_WALL,
                axis,
                0,
                -1,
                value=float(angle),
                stiffness=float(stiffness),
                damping=float(damping),
            ),
        )
    if sc.support:  # held from the first period until the controller says its pretension has ended
        events = (*events, Event(EVENT_SUPPORT, 0, 0))
    cfg = plant or PlantConfig(
        pp,
        sensors=sc.sensors,
        stop_motor_angle=stop_motor_angle,
        engine=engine,
        imu_estimator=sc.imu_estimator,
        events=events,
    )
    ref = None
    if python_controller:
        from ..loop.reference import ReferenceController

        ref = ReferenceController(p, load_python_model(out))
    loop = ClosedLoop(out, pout, cfg, overrides, python_controller=ref)
    theta0 = np.array(sc.initial_theta, float)
    if sc.start == "wound":
        theta_s0 = rest_motor_angles(pp, load_python_model(pout), theta0)
    else:
        theta_s0 = np.zeros(3)
    loop.reset(theta=theta0, theta_s=theta_s0)
    q, qd, qdd = setpoints if setpoints is not None else sc.setpoints(p.control.rate, short)
    t0 = time.perf_counter()
    log, steps = loop.run(q, qd, qdd)
    wall = time.perf_counter() - t0
    metrics = measure(sc, p, log, steps, wall, loop.substeps, short)
    if stop_motor_angle >= 0:
        metrics["stopped_by_rule"] = bool(steps < len(q))
        metrics["roll_at_stop_deg"] = float(np.degrees(log["theta0"][-1]))
    if sc.f_min_online is not None:
        metrics["f_min_final_N"] = loop.controller.f_min()
    est = loop.controller.adapt_estimate() if python_controller is False else None
    if est is not None:
        metrics["adapt_estimate"] = [float(v) for v in est]
    if sc.external:  # the observer against the torque applied
        from .external import observer_metrics

        metrics["observer"] = observer_metrics(sc, p, log)
    if sc.wall:  # the obstacle: contact torque, flag, tensions, hold
        from .external import wall_metrics

        metrics["wall"] = wall_metrics(sc, p, log)
    if sc.error_after_s is not None:  # the error once an adaptation has had its time
        t = log["t"]
        late = (t > sc.error_after_s) & (log["faults"] == 0)
        err = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2)))[late]
        metrics["error_after_s"] = sc.error_after_s
        metrics["max_error_after_deg"] = float(err.max()) if metrics["faults"] == 0 and len(err) else None
    return Result(sc.key, sc, p, log, metrics, overrides or {})


FOLLOWED_TIME_SCALES = (1.0, 2.0, 4.0)  # the excitation's paces tried in turn: 1 x, then 2 x and 4 x slower


def reachable_box(certificate: dict) -> float | None:
    """rad: the half-width of the largest square about q = 0 on the certificate's grid (stability.json) whose
    points all rest inside the stroke window (none in grid.excluded_outside_stroke_window); None when even the
    smallest is not free."""
    grid = certificate["grid"]
    w, n = float(grid["theta_max_rad"]), int(grid["points_per_axis"])
    out = [max(abs(a), abs(b)) for a, b in grid.get("excluded_outside_stroke_window", [])]
    levels = [w * k / ((n - 1) / 2) for k in range(1, (n - 1) // 2 + 1)]
    free = [level for level in levels if all(o > level + 1e-12 for o in out)]
    return max(free) if free else None


def inside_reach(sc: Scenario, params_file: Path | str | None = None) -> Scenario:
    """sc with its amplitude scaled down (Scenario.amplitude_scale) so that its angles stay inside the joint's
    reachable box (reachable_box of its bundle's certificate), or sc itself when they already do: an
    excitation an experimenter sizes to the joint, since past the stroke window no allocation holds it."""
    _, out = bundle_for(params_file or ROOT / sc.params)
    box = reachable_box(json.loads((out / "stability.json").read_text()))
    q = sc.setpoints(1000.0)[0]  # the angles do not depend on the sampling rate
    peak = float(np.max(np.abs(q))) if len(q) else 0.0
    if box is None or peak <= box:
        return sc
    return replace(sc, amplitude_scale=sc.amplitude_scale * box / peak)


def run_followed(
    sc: Scenario, params_file: Path | str | None = None, first: Result | None = None, engine: str = "compiled"
) -> Result:
    """The scenario at the first pace of FOLLOWED_TIME_SCALES (Scenario.time_scale) whose run is fault-free;
    ``first``: its run at sc's own pace, when already made. A drive too weak for an excitation's pace
    saturates and loses the joint, and a log that goes on after the fault is no identification data; a
    slower pass of the same multi-sine (the same angles, rates / k, accelerations / k^2) is what an
    experimenter runs next. When every pace faults and the scenario leaves the joint's reachable box, the
    same paces inside it (inside_reach: past the stroke window no allocation holds the joint). The last
    run when every one faults (its scenario's time_scale and amplitude_scale say which; validate zoo counts
    that a missed goal). ``engine``: the plant's, as for run()."""
    result = first if first is not None else run(sc, params_file, engine=engine)
    for k in FOLLOWED_TIME_SCALES:
        if result.metrics["faults"] == 0:
            return result
        if k > sc.time_scale:
            result = run(replace(sc, time_scale=k), params_file, engine=engine)
    if result.metrics["faults"] == 0:
        return result
    inside = inside_reach(sc, params_file)
    for k in FOLLOWED_TIME_SCALES if inside is not sc else ():
        if k >= sc.time_scale:
            result = run(replace(inside, time_scale=k), params_file, engine=engine)
            if result.metrics["faults"] == 0:
                break
    return result


@dataclass(frozen=True)
class Refused:
    """A run that could not start: its parameter file's control.gains = "auto" found no gain set (the
    line why)."""

    key: str
    reason: str


def run_job(job: tuple[Scenario, Path, str]) -> Result | Refused:
    """run(scenario, params_file, engine=engine) for a worker process (validate run's pool); a file whose
    synthesis refuses is a Refused row, not the end of the whole run."""
    sc, params_file, engine = job
    try:
        return run(sc, params_file, engine=engine)
    except SynthesisError as err:
        return Refused(sc.key, str(err))


def tune(sc: Scenario, params_file: Path | str) -> tuple[dict[str, float], list[dict]]:
    """Grid search of the tracking gains (compile-time overrides of the generated bundle) on the
    scenario's own trajectory: the gains with the least maximum error among fault-free runs."""
    trials = []
    for kp in TUNING_GRID["kp"]:
        for ki in TUNING_GRID["ki"]:
            for kd in TUNING_GRID["kd"]:
                ov = {"TSA_TRACKING_KP": kp, "TSA_TRACKING_KI": ki, "TSA_TRACKING_KD": kd}
                m = run(sc, params_file, overrides=ov).metrics
                trials.append(
                    {
                        "kp": kp,
                        "ki": ki,
                        "kd": kd,
                        "max_error_deg": worst_error(m) if worst_error(m) is not None else math.inf,
                        "faults": m["faults"],
                    }
                )
    ok = [t for t in trials if t["faults"] == 0 and math.isfinite(t["max_error_deg"])]
    if not ok:
        return {}, trials
    best = min(ok, key=lambda t: (round(t["max_error_deg"], 6), -t["kd"], t["kp"]))
    return {"kp": best["kp"], "ki": best["ki"], "kd": best["kd"]}, trials


def tuned_params_file(params_file: Path | str, gains: dict[str, float], directory: Path) -> Path:
    base = load(params_file)
    return variant(
        params_file,
        {
            "control.tracking.kp": gains["kp"],
            "control.tracking.ki": gains["ki"],
            "control.tracking.kd": gains["kd"],
        },
        f"{base.name}_tuned",
        directory,
    )
