"""Run scenarios: generate (and cache) the bundle for each parameter file, run the
closed loop, measure, and tune where the paper's gains do not hold the loop."""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import shutil
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from derive.cache_key import cache_key
from derive.constants import PRETENSION_TOL
from derive.codegen.config import CodegenConfig
from derive.generate import generate
from derive.params import Params, dump_params, load, parse, patched
from derive.model.plant_numbers import wound_motor_angles
from derive.synthesis.resolve import SynthesisError, resolve
from derive.resources import BUILD, DATA
from derive.staging import write_text_atomic

from ..loop.plant import Event, PlantConfig, rest_motor_angles
from .scenarios import FMIN_VALUES, SCENARIOS, TABLE_III, Scenario, chirp_cycle_samples, ramp
from ..loop.sil import EVENT_EXTERNAL_TORQUE, EVENT_SET_F_MIN, EVENT_SUPPORT, EVENT_WALL, ClosedLoop, Log, load_python_model

ROOT = DATA                       # scenarios name their parameter files relative to the toolchain's data
CACHE = BUILD / "validate"
HOLD_LIMIT_DEG = 5.0       # a run "holds the loop" when it never faults and stays within this error
TUNING_GRID = {"kp": (100.0, 300.0, 1000.0, 3000.0, 10000.0), "ki": (0.0, 35.0, 350.0), "kd": (5.0, 20.0, 50.0)}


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


def variant(base: Path | str, changes: dict[str, object], name: str, directory: Path,
            remove: tuple[str, ...] = ()) -> Path:
    """Write a parameter file: ``base`` with dotted-key changes (and dotted keys removed), under ``directory``."""
    doc = patched(tomllib.loads(Path(base).read_text()), {"name": name, **changes}, remove)
    directory.mkdir(parents=True, exist_ok=True)
    out = directory / f"{name}.toml"
    text = dump_params(doc)
    parse(tomllib.loads(text), str(out))          # validate before writing
    if not out.exists() or out.read_text() != text:
        write_text_atomic(out, text)                  # workers may write the same variant at once
    return out


def bundle_for(params_file: Path | str) -> tuple[Params, Path]:
    """Generated output folder for a parameter file (cached by its hash and the generator's sources)."""
    p = resolve(load(params_file))       # control.gains = "auto": the synthesized numbers (cached)
    out = CACHE / f"gen-{p.name}-{cache_key(p.sha256, length=12)}"
    if not (out / "c" / "tsa_controller.c").exists():
        # Into a folder of this process's own, then renamed into place: another process generating the
        # same bundle (a Dask worker, a parallel test) never sees a half-written one.
        tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        generate(p, tmp, CodegenConfig())
        try:
            tmp.rename(out)
        except OSError:
            if (out / "c" / "tsa_controller.c").exists():     # another process was first: the same bundle
                shutil.rmtree(tmp, ignore_errors=True)
            else:                                              # a leftover without its bundle
                shutil.rmtree(out, ignore_errors=True)
                tmp.rename(out)
    return p, out


@dataclass
class Result:
    key: str
    scenario: Scenario
    params: Params
    log: Log
    metrics: dict
    overrides: dict = field(default_factory=dict)


def measure(sc: Scenario, p: Params, log: Log, steps: int, wall: float, substeps: int, short: bool = False) -> dict:
    """Tracking errors after the settle period (the windup transient), faults, timing."""
    t = log["t"]
    err = np.degrees(log.stack("q", 2) - log.stack("theta", 2))
    faults = log["faults"].astype(int)
    first_fault = float(t[np.argmax(faults > 0)]) if faults.any() else None
    # After the settle period, and only while healthy: once faulted the motors stop and the
    # error only says how far the unactuated joint drifted.
    after = (t > sc.settle + 1e-9) & (faults == 0)
    e = err[after]
    measured = bool(after.any())       # a run faulted before the settle time has no error to report: None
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
        for a, b in zip(bounds[:-1], bounds[1:]):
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
    """The larger axis's max error (deg) after the settle time; None when none was measured (a fault before it)."""
    err = metrics["max_abs_error_deg"]
    return None if err is None else max(err)


def holds(metrics: dict) -> bool:
    worst = worst_error(metrics)
    return metrics["faults"] == 0 and worst is not None and worst <= HOLD_LIMIT_DEG


def run(sc: Scenario, params_file: Path | str | None = None, short: bool = False,
        overrides: dict[str, float] | None = None, plant_params_file: Path | str | None = None,
        plant: PlantConfig | None = None, setpoints=None, stop_motor_angle: float = -1.0,
        python_controller: bool = False, engine: str = "compiled") -> Result:
    """One closed-loop run of scenario sc (optionally with another params file or gain overrides);
    engine: the plant's multibody engine ("compiled" or "mujoco")."""
    params_file = params_file or ROOT / sc.params
    changes = dict(sc.param_changes)
    if sc.gains_from is not None:          # the gains synthesized for another file (e.g. the heaviest payload)
        g = resolve(load(auto_params_file(ROOT / sc.gains_from, CACHE / "auto"))).control
        changes.update({"control.gains": "manual", "control.kps": g.kps, **{f"control.{mode}.{k}": getattr(getattr(g, mode), k)
                                                for mode in ("windup", "tracking") for k in ("kp", "ki", "kd")}})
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
    if sc.f_min_online is not None:          # (s after the settle, N): the bundle's set_f_min mid-run
        at, value = sc.f_min_online
        events = (Event(EVENT_SET_F_MIN, 0, int(round((sc.settle + at) * p.control.rate)), value=float(value)),)
    for axis, start, stop, value in sc.external:     # a push or a load on the follower
        rate = pp.control.rate
        events = (*events, Event(EVENT_EXTERNAL_TORQUE, axis, int(round((sc.settle + start) * rate)),
                                 -1 if stop is None else int(round((sc.settle + stop) * rate)), value=float(value)))
    for axis, angle, stiffness, damping in sc.wall:      # an obstacle in the follower's path
        events = (*events, Event(EVENT_WALL, axis, 0, -1, value=float(angle), stiffness=float(stiffness),
                                 damping=float(damping)))
    if sc.support:                           # held from the first period until the strings carry what the controller asks
        events = (*events, Event(EVENT_SUPPORT, 0, 0, value=PRETENSION_TOL * float(p.string.f_min)))
    cfg = plant or PlantConfig(pp, sensors=sc.sensors, stop_motor_angle=stop_motor_angle, engine=engine,
                               imu_estimator=sc.imu_estimator, events=events)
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
    if sc.external:                                 # the observer against the torque applied
        from .external import observer_metrics
        metrics["observer"] = observer_metrics(sc, p, log)
    if sc.wall:                                     # the obstacle: contact torque, flag, tensions, hold
        from .external import wall_metrics
        metrics["wall"] = wall_metrics(sc, p, log)
    if sc.error_after_s is not None:                # the error once an adaptation has had its time
        t = log["t"]
        late = (t > sc.error_after_s) & (log["faults"] == 0)
        err = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2)))[late]
        metrics["error_after_s"] = sc.error_after_s
        metrics["max_error_after_deg"] = float(err.max()) if metrics["faults"] == 0 and len(err) else None
    return Result(sc.key, sc, p, log, metrics, overrides or {})


FOLLOWED_TIME_SCALES = (1.0, 2.0, 4.0)   # the excitation's paces tried in turn: 1 x, then 2 x and 4 x slower


def run_followed(sc: Scenario, params_file: Path | str | None = None, first: Result | None = None,
                 engine: str = "compiled") -> Result:
    """The scenario at the first pace of FOLLOWED_TIME_SCALES (Scenario.time_scale) whose run is fault-free;
    ``first``: its run at sc's own pace, when already made. A drive too weak for an excitation's pace
    saturates and loses the joint, and a log that goes on after the fault is no identification data; a
    slower pass of the same multi-sine (the same angles, rates / k, accelerations / k^2) is what an
    experimenter runs next. The slowest pace's run when every one faults (its scenario's time_scale says which;
    validate zoo counts that a missed goal). ``engine``: the plant's, as for run()."""
    result = first if first is not None else run(sc, params_file, engine=engine)
    for k in FOLLOWED_TIME_SCALES:
        if result.metrics["faults"] == 0:
            break
        if k > sc.time_scale:
            result = run(replace(sc, time_scale=k), params_file, engine=engine)
    return result


@dataclass(frozen=True)
class Refused:
    """A run that could not start: its parameter file's control.gains = "auto" found no gain set (the line why)."""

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
                trials.append({"kp": kp, "ki": ki, "kd": kd, "max_error_deg": worst_error(m) if worst_error(m) is not None else math.inf,
                               "faults": m["faults"]})
    ok = [t for t in trials if t["faults"] == 0 and math.isfinite(t["max_error_deg"])]
    if not ok:
        return {}, trials
    best = min(ok, key=lambda t: (round(t["max_error_deg"], 6), -t["kd"], t["kp"]))
    return {"kp": best["kp"], "ki": best["ki"], "kd": best["kd"]}, trials


def auto_params_file(params_file: Path | str, directory: Path = CACHE / "auto") -> Path:
    """The parameter file with control.gains = "auto" in place of its gains (the KEY_auto rows)."""
    base = load(params_file)
    if base.control.gains == "auto":
        return Path(params_file)
    return variant(params_file, {"control.gains": "auto"}, f"{base.name}_auto", directory,
                   remove=("control.kps", "control.kw", "control.windup", "control.tracking"))


def tuned_params_file(params_file: Path | str, gains: dict[str, float], directory: Path) -> Path:
    base = load(params_file)
    return variant(params_file, {"control.tracking.kp": gains["kp"], "control.tracking.ki": gains["ki"],
                                 "control.tracking.kd": gains["kd"]}, f"{base.name}_tuned", directory)


def fmin_sweep(params_file: Path | str, directory: Path, values=FMIN_VALUES, duration: float = 60.0,
               progress=None, map_fn=map) -> dict:
    """Section IV-C.2: for each f_min, ramp the roll setpoint up (then down) until the smallest
    motor angle reaches 2 pi (the experiment's stop rule); the roll angle there against f_min.
    The f_min files' bundles are built first with ``map_fn`` (an executor's map builds them in parallel)."""
    base = load(params_file)
    sc = replace(SCENARIOS["roll"], key="fmin_sweep", trajectory="hold")
    rows = []
    files = [variant(params_file, {"string.f_min": fmin}, f"{base.name}_fmin{int(round(fmin * 100))}", directory)
             for fmin in values]
    list(map_fn(bundle_for, files))
    for fmin, pf in zip(values, files):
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
            rows.append({"f_min": fmin, "direction": label, "stopped_by_rule": bool(stopped),
                         "roll_at_stop_deg": theta_stop, "faults": r.metrics["faults"],
                         "smallest_motor_angle_rad": float(ma.min()), "largest_motor_angle_rad": float(ma.max()),
                         "time_s": float(log["t"][-1])})
            if progress:
                progress()
    out = {"rows": rows, "params": str(params_file)}
    for label in ("upper", "lower"):
        pts = [(r["f_min"], r["roll_at_stop_deg"]) for r in rows if r["direction"] == label and r["stopped_by_rule"]]
        out[f"{label}_slope_deg_per_N"] = float(np.polyfit(*zip(*pts), 1)[0]) if len(pts) >= 2 else None
    return out


FMIN_ONLINE_TOLERANCE = 0.25   # issue goal: the live range change within 25 % of the sweep's prediction


def fmin_online_summary(online: dict, sweep: dict, f_min_from: float) -> dict:
    """The fmin_online run against the f_min sweep (same gains): the roll reached at the stop rule
    after f_min was moved mid-ramp, minus the sweep's at the file's f_min, against what the
    sweep's upper slope predicts for the change of f_min."""
    from .scenarios import FMIN_ONLINE_TO
    fixed = [r for r in sweep["rows"] if r["direction"] == "upper" and math.isclose(r["f_min"], f_min_from)
             and r["stopped_by_rule"]]
    slope = sweep.get("upper_slope_deg_per_N")
    out = {"f_min_from_N": f_min_from, "f_min_to_N": FMIN_ONLINE_TO, "roll_at_stop_deg": online.get("roll_at_stop_deg"),
           "faults": online["faults"], "fixed_roll_at_stop_deg": fixed[0]["roll_at_stop_deg"] if fixed else None,
           "slope_deg_per_N": slope, "tolerance": FMIN_ONLINE_TOLERANCE}
    if fixed and slope is not None and online.get("stopped_by_rule"):
        change = online["roll_at_stop_deg"] - fixed[0]["roll_at_stop_deg"]
        predicted = slope * (FMIN_ONLINE_TO - f_min_from)
        out.update({"range_change_deg": change, "predicted_change_deg": predicted,
                    "relative_deviation": abs(change - predicted) / abs(predicted)})
        out["met"] = online["faults"] == 0 and out["relative_deviation"] <= FMIN_ONLINE_TOLERANCE
    else:
        out.update({"range_change_deg": None, "predicted_change_deg": None, "relative_deviation": None, "met": False})
    return out
