"""``python -m validate montecarlo``: many plants on Dask (``python -m validate sweep``, the design sweep on
the same cluster helpers, is validate/experiments/design_sweep.py).

Monte Carlo: one build of the loop serves every sample (the plant's strings and follower are
run-time inputs of the generated ``triad_plant_parametric``; motor inertia and friction, the
drive's bandwidth, the sensor noise and its seed are the loop's run-time configuration), and the
controller stays the generated bundle of the configuration's parameter file. Sample i draws from
``numpy.random.default_rng([seed, i])`` alone, so the results are the same whatever the cluster,
the number of workers and the order in which they finish.

Distributions (each factor independent, uniform unless stated):

- string stiffness K_L and helix radius r_s: x U(0.8, 1.2);
- follower mass: x U(0.8, 1.2); centre of mass, each component: x U(0.8, 1.2) plus U(-0.2, 0.2) r
  (the triad radius, so that a centred payload moves too); inertia: each principal moment
  x U(0.8, 1.2) (the products of inertia scaled with their rows' mean factor);
- motor Coulomb friction: x 2^U(-1, 1) (0.5 to 2); the drive's velocity bandwidth: x U(0.7, 1.3);
- sensors: the noisy IMU of ``both_noisy_imu`` and load-cell noise (``excite``'s), seeded per sample.

Configurations: ``printed`` (the file's gains), ``auto`` (``control.gains = "auto"``),
``feedforward`` (auto gains with ``control.feedforward``) and ``adapt`` (the feedforward with the
online payload estimate, ``control.adapt``).

Each Dask worker builds a configuration's loop once and keeps it for every later task of that
configuration (``_loop_for``): a task then costs its samples only.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from derive.functions.plant import PLANT_PARAMETERS, plant_parameters
from derive.model.plant_numbers import stroke_limit_angle
from derive.params import Params, load
from derive.resources import BUILD

from ..loop.plant import DriveOptions, PlantConfig, SensorOptions
from .scenarios import FORCE_NOISE, IMU_NOISE, IMU_QUANTUM, NOISY_SENSOR_LIMITS, SCENARIOS

CONFIGS = ("printed", "auto", "feedforward", "adapt")
QUANTILES = ("50", "90", "99", "99.9")
ERROR_LIMIT_DEG = 1.0
BATCH = 8  # samples per Dask task


def config_file(params_file: Path | str, config: str, directory: Path) -> Path:
    """The parameter file of a configuration (noise-tolerant load-cell check as the noisy scenarios)."""
    from . import runner

    base = load(params_file)
    pf = runner.variant(params_file, dict(NOISY_SENSOR_LIMITS), f"{base.name}_mc", directory)
    if config == "printed":
        return pf
    af = runner.auto_params_file(pf, directory)
    if config == "auto":
        return af
    if config == "feedforward":
        return runner.variant(af, {"control.feedforward": True}, f"{load(af).name}_ff", directory)
    if config == "adapt":
        return runner.variant(
            af, {"control.feedforward": True, "control.adapt": True}, f"{load(af).name}_ff_adapt", directory
        )
    raise KeyError(config)


def sample_plant(p: Params, seed: int, i: int) -> dict:
    """Sample i's plant: the perturbed parameters (PLANT_PARAMETERS), friction, drive bandwidth, sensor
    seed."""
    rng = np.random.default_rng([seed, i])
    u = lambda lo=0.8, hi=1.2: float(rng.uniform(lo, hi))  # noqa: E731
    f, s = p.follower, p.string
    diag = [u() for _ in range(3)]
    inertia = [
        [f.inertia[a][b] * (diag[a] if a == b else 0.5 * (diag[a] + diag[b])) for b in range(3)]
        for a in range(3)
    ]
    if np.any(np.linalg.eigvalsh(np.array(inertia)) <= 0):
        inertia = [[f.inertia[a][b] * (diag[a] if a == b else 1.0) for b in range(3)] for a in range(3)]
    return {
        "K_L": s.stiffness * u(),
        "r_s": s.radius * u(),
        "l_u": s.unwound_length,
        "m": f.mass * u(),
        "com": [c * u() + float(rng.uniform(-0.2, 0.2)) * p.geometry.r for c in f.com],
        "inertia": inertia,
        "friction_factor": float(2.0 ** rng.uniform(-1.0, 1.0)),
        "bandwidth_factor": u(0.7, 1.3),
        "sensor_seed": int(rng.integers(1, 2**31 - 1)),
    }


def plant_of(p: Params, plant: dict) -> Params:
    """The parameter file with sample's strings, follower and friction (what the loop's config reads)."""
    s = replace(p.string, stiffness=plant["K_L"], radius=plant["r_s"], unwound_length=plant["l_u"])
    f = replace(
        p.follower,
        mass=plant["m"],
        com=tuple(plant["com"]),
        inertia=tuple(tuple(r) for r in plant["inertia"]),
    )
    mo = replace(p.motor, coulomb_friction=p.motor.coulomb_friction * plant["friction_factor"])
    out = replace(p, string=s, follower=f, motor=mo)
    # the plant's own stroke: its motor angle range follows its strings
    return replace(
        out, limits=replace(p.limits, motor_angle_max=min(p.limits.motor_angle_max, stroke_limit_angle(out)))
    )


def _plant_config(p_plant: Params, nominal: Params, plant: dict) -> PlantConfig:
    sensors = SensorOptions(
        angle_noise=IMU_NOISE, angle_quantum=IMU_QUANTUM, force_noise=FORCE_NOISE, seed=plant["sensor_seed"]
    )
    drive = DriveOptions(
        velocity_bandwidth_hz=nominal.drive.velocity_bandwidth_hz * plant["bandwidth_factor"],
        integral_corner_hz=nominal.drive.integral_corner_hz,
    )
    return PlantConfig(p_plant, sensors=sensors, drive=drive, parameters=tuple(plant_parameters(p_plant)))


_LOOPS: dict = {}  # per process: (params file, its bytes, config, scenario, directory) -> its _Built


@dataclass
class _Built:
    p: Params  # the configuration's bundle's parameters
    nominal: Params  # the parameter file the plants are sampled around
    setpoints: tuple
    lam: object  # the bundle's triad_lambda (Python)
    loop: object  # its ClosedLoop, retargeted for every sample


def _loop_for(params_file: str, config: str, scenario: str, directory: str) -> _Built:
    """A configuration's bundle and loop, built once per process (the key holds the parameter file's
    bytes, so an edited file is built anew); samples only retarget the loop."""
    key = (params_file, Path(params_file).read_bytes(), config, scenario, directory)
    if key not in _LOOPS:
        from ..loop.sil import ClosedLoop, load_python_model
        from . import runner

        p, out = runner.bundle_for(config_file(params_file, config, Path(directory)))
        nominal = load(params_file)
        plant = sample_plant(nominal, 0, 0)
        loop = ClosedLoop(out, out, _plant_config(plant_of(nominal, plant), nominal, plant))
        _LOOPS[key] = _Built(
            p,
            nominal,
            SCENARIOS[scenario].setpoints(p.control.rate),
            load_python_model(out).load("triad_lambda"),
            loop,
        )
    return _LOOPS[key]


def run_samples(
    params_file: str, config: str, scenario: str, seed: int, indices: list[int], directory: str
) -> list[dict]:
    """One Dask task: the configuration's bundle against samples ``indices`` (in order)."""
    from . import runner

    built = _loop_for(params_file, config, scenario, directory)
    p, nominal, (q, qd, qdd), lam_fn, loop = built.p, built.nominal, built.setpoints, built.lam, built.loop
    sc = SCENARIOS[scenario]
    rows = []
    for i in indices:
        plant = sample_plant(nominal, seed, i)
        pp = plant_of(nominal, plant)
        loop.retarget(_plant_config(pp, nominal, plant))
        theta0 = np.array(sc.initial_theta, float)
        ts0 = (
            runner.wound_motor_angles(pp, np.array(lam_fn(theta0)).ravel())
            if sc.start == "wound"
            else np.zeros(3)
        )
        loop.reset(theta=theta0, theta_s=ts0)
        log, steps = loop.run(q, qd, qdd)
        m = runner.measure(sc, p, log, steps, 0.0, loop.substeps)
        worst = runner.worst_error(m)
        err = worst if m["faults"] == 0 and worst is not None else math.inf
        rows.append(
            {"sample": i, "max_error_deg": err, "faults": m["faults"], "first_fault_s": m["first_fault_s"]}
        )
    return rows


def prepare(params_file: Path, configs, scenario: str, directory: Path) -> None:
    """Build every configuration's bundle and loop once, on the client, before the workers need them."""
    for config in configs:
        _loop_for(str(params_file), config, scenario, str(directory))


def summarize(rows: list[dict], nominal: Params, seed: int) -> dict:
    rows = sorted(rows, key=lambda r: r["sample"])
    err = np.array([r["max_error_deg"] for r in rows])
    ok = np.isfinite(err)
    faulted = [r for r in rows if r["faults"]]
    if faulted:
        worst = min(
            faulted,
            key=lambda r: (r["first_fault_s"] if r["first_fault_s"] is not None else math.inf, r["sample"]),
        )
    else:
        worst = max(rows, key=lambda r: (r["max_error_deg"], -r["sample"]))
    return {
        "p_fault": float(np.mean(~ok)),
        "p_error_above_1deg": float(np.mean(~ok | (err > ERROR_LIMIT_DEG))),
        "quantiles_deg": {
            q: (float(np.quantile(err[ok], float(q) / 100)) if ok.any() else None) for q in QUANTILES
        },
        "worst": {
            "sample": worst["sample"],
            "max_error_deg": worst["max_error_deg"] if math.isfinite(worst["max_error_deg"]) else None,
            "faults": worst["faults"],
            "plant": sample_plant(nominal, seed, worst["sample"]),
        },
        "max_error_deg": [float(v) if math.isfinite(v) else None for v in err],
    }


class SchedulerError(RuntimeError):
    """No Dask scheduler answered at the address given (the one-line message says where)."""


def check_scheduler(scheduler: str | None) -> None:
    """SchedulerError unless ``scheduler`` (when given) answers: before any progress bar or output."""
    if scheduler:
        client, _ = _client(scheduler, 0)
        client.close()


def _client(scheduler: str | None, workers: int):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=10), None
        except (OSError, TimeoutError, ValueError) as err:
            raise SchedulerError(
                f"--scheduler = {scheduler!r}: expected a running Dask scheduler "
                f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else 'no answer'})"
            ) from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def montecarlo(
    params_file: Path | str,
    scenario: str = "both",
    samples: int = 200,
    seed: int = 1,
    scheduler: str | None = None,
    configs=CONFIGS,
    workers: int = 2,
    progress=None,
    directory: Path | None = None,
) -> dict:
    """Every configuration on ``samples`` sampled plants, on Dask; the montecarlo.json document."""
    from distributed import as_completed

    params_file = Path(params_file)
    directory = Path(directory or BUILD / "validate" / "montecarlo")
    nominal = load(params_file)
    t0 = time.perf_counter()
    prepare(params_file, configs, scenario, directory)
    client, cluster = _client(scheduler, workers)
    try:
        futures = {}
        for config in configs:
            for start in range(0, samples, BATCH):
                idx = list(range(start, min(samples, start + BATCH)))
                f = client.submit(
                    run_samples, str(params_file), config, scenario, seed, idx, str(directory), pure=False
                )
                futures[f] = config
        rows: dict[str, list] = {c: [] for c in configs}
        for f in as_completed(futures):
            rows[futures[f]].extend(f.result())
            if progress:
                progress(len(f.result()))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return {
        "samples": samples,
        "seed": seed,
        "scenario": scenario,
        "params": str(params_file),
        "wall_time_s": time.perf_counter() - t0,
        "scheduler": scheduler or f"LocalCluster({workers} workers)",
        "plant_parameters": list(PLANT_PARAMETERS),
        "results": {c: summarize(rows[c], nominal, seed) for c in configs},
    }


def replay(
    params_file: Path | str,
    i: int,
    seed: int,
    scenario: str = "both",
    configs=CONFIGS,
    directory: Path | None = None,
):
    """Sample i alone, every configuration: {config: (runner Result-like log, metrics)}."""
    from ..loop.sil import ClosedLoop, load_python_model
    from . import runner

    directory = Path(directory or BUILD / "validate" / "montecarlo")
    nominal = load(params_file)
    plant = sample_plant(nominal, seed, i)
    pp = plant_of(nominal, plant)
    out_runs = {}
    sc = SCENARIOS[scenario]
    for config in configs:
        p, out = runner.bundle_for(config_file(params_file, config, directory))
        loop = ClosedLoop(out, out, _plant_config(pp, nominal, plant))
        lam = np.array(load_python_model(out).load("triad_lambda")(np.zeros(2))).ravel()
        loop.reset(theta_s=runner.wound_motor_angles(pp, lam))
        q, qd, qdd = sc.setpoints(p.control.rate)
        log, steps = loop.run(q, qd, qdd)
        out_runs[config] = (log, runner.measure(sc, p, log, steps, 0.0, loop.substeps))
    return plant, out_runs


def write(doc: dict, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "montecarlo.json"
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path
