"""The paper's cascade against the feedforward cascade (derive/model/feedforward.py), on every
tracking scenario, in three conditions:

- ``ideal``: exact parameters, perfect sensors;
- ``mismatch_plus`` and ``mismatch_minus``: the harness's sensor noise and quantization on
  (joint angle and load cells) and the plant's K_L, r_s, follower mass and inertia and
  motor inertia each 20 % above (below) the controller's, its Coulomb friction doubled.

Both cascades run the same generated bundle with the same tracking gains (the tuned ones
where the paper's do not hold the loop); only TSA_FEEDFORWARD differs.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from derive.params import load

from ..loop.plant import SensorOptions
from . import runner
from .scenarios import IMU_NOISE, IMU_QUANTUM, SCENARIOS, Scenario

MISMATCH = 0.2  # relative error of K_L, r_s, masses and inertias
FRICTION_FACTOR = 2.0  # plant Coulomb friction / the controller's
# A load cell like the paper's behind a 24-bit bridge ADC: 5 mN noise, 1 mN steps.
FORCE_NOISE = 0.005
FORCE_QUANTUM = 0.001
NOISY = SensorOptions(
    angle_noise=IMU_NOISE,
    angle_quantum=IMU_QUANTUM,
    force_noise=FORCE_NOISE,
    force_quantum=FORCE_QUANTUM,
    seed=3,
)
CONDITIONS = ("ideal", "mismatch_plus", "mismatch_minus")
# the feedforward's maximum error at most 1/GOAL_FACTOR of the cascade's, with noise and mismatch
GOAL_FACTOR = 10.0
ADAPT_GOAL_DEG = 0.1  # the adaptation's goal: at most this with noise and mismatch, every scenario
BREAKDOWN = ("both", "mass_plus300")  # scenarios whose mismatch_plus error is split by quantity


def tracking_scenarios() -> list[str]:
    """The scenarios that declare themselves part of this study (``studies=FEEDFORWARD_STUDY``): those that
    follow a trajectory from wound strings, without a plant, gains or a stop rule of their own."""
    return [k for k, s in SCENARIOS.items() if "feedforward" in s.studies]


def mismatch_changes(params_file: Path, sign: int) -> dict[str, dict]:
    """Each mismatched quantity's dotted-key changes: scaled by 1 + sign MISMATCH, friction by
    FRICTION_FACTOR."""
    base = load(params_file)
    s = 1.0 + sign * MISMATCH
    return {
        "K_L": {"string.stiffness": base.string.stiffness * s},
        "r_s": {"string.radius": base.string.radius * s},
        "follower mass and inertia": {
            "follower.mass": base.follower.mass * s,
            "follower.inertia": [[v * s for v in row] for row in base.follower.inertia],
        },
        "motor inertia": {"motor.inertia": base.motor.inertia * s},
        "friction": {"motor.coulomb_friction": base.motor.coulomb_friction * FRICTION_FACTOR},
    }


def mismatched_plant(params_file: Path, sign: int, directory: Path, only: str | None = None) -> Path:
    """The plant's parameter file: the controller's with every quantity of mismatch_changes
    changed (or only the one named)."""
    parts = mismatch_changes(params_file, sign)
    changes = {k: v for name, part in parts.items() if only in (None, name) for k, v in part.items()}
    tag = "all" if only is None else only.split()[0].replace("_", "").lower()
    return runner.variant(
        params_file,
        changes,
        f"{load(params_file).name}_plant_{tag}_{'plus' if sign > 0 else 'minus'}",
        directory,
    )


@dataclass
class Comparison:
    key: str
    condition: str
    params: Path
    cascade: runner.Result
    feedforward: runner.Result
    adapt: runner.Result | None = None  # the feedforward with the online adaptation (control.adapt)


def run_condition(
    sc: Scenario,
    params_file: Path,
    condition: str,
    directory: Path,
    short: bool = False,
    only: str | None = None,
) -> Comparison:
    """The scenario with and without the feedforward in one condition (``only``: one mismatched
    quantity instead of all)."""
    plant_file = None
    if condition != "ideal":
        sc = replace(sc, sensors=NOISY, param_changes=(*sc.param_changes, ("limits.stuck_change", 0.05)))
        plant_file = mismatched_plant(params_file, 1 if condition == "mismatch_plus" else -1, directory, only)
    runs = [
        runner.run(sc, params_file, short=short, plant_params_file=plant_file, overrides=ov)
        for ov in (
            {"TSA_FEEDFORWARD": False},
            {"TSA_FEEDFORWARD": True},
            {"TSA_FEEDFORWARD": True, "TSA_ADAPT": True},
        )
    ]
    return Comparison(sc.key, condition, Path(params_file), *runs)


def summary(c: Comparison) -> dict:
    a, b = c.cascade.metrics, c.feedforward.metrics
    ea, eb = runner.worst_error(a), runner.worst_error(b)

    def rms(m: dict) -> float | None:
        return None if m["rms_error_deg"] is None else max(m["rms_error_deg"])

    return {
        "cascade_max_error_deg": ea,
        "feedforward_max_error_deg": eb,
        "cascade_rms_error_deg": rms(a),
        "feedforward_rms_error_deg": rms(b),
        "improvement": ea / eb if ea is not None and eb else None,
        "cascade_faults": a["faults"],
        "feedforward_faults": b["faults"],
        **(
            {
                "adapt_max_error_deg": runner.worst_error(c.adapt.metrics),
                "adapt_faults": c.adapt.metrics["faults"],
            }
            if c.adapt is not None
            else {}
        ),
        "params": str(
            c.params.relative_to(runner.ROOT) if c.params.is_relative_to(runner.ROOT) else c.params
        ),
    }


def verdicts(rows: dict[str, dict[str, dict]]) -> dict:
    """The issue's goals over all rows: >= GOAL_FACTOR x lower maximum error with noise and mismatch,
    never worse, no new faults."""
    noisy = [(k, c, r) for k, conds in rows.items() for c, r in conds.items() if c != "ideal"]
    allr = [(k, c, r) for k, conds in rows.items() for c, r in conds.items()]
    worst = min((r["improvement"] or float("inf"), k, c) for k, c, r in noisy) if noisy else None
    return {
        "worst_noisy_improvement": {"factor": worst[0], "scenario": worst[1], "condition": worst[2]}
        if worst
        else None,
        "goal_10x_met": all((r["improvement"] or float("inf")) >= GOAL_FACTOR for _, _, r in noisy),
        "never_worse": all(r["feedforward_max_error_deg"] <= r["cascade_max_error_deg"] for _, _, r in allr),
        "new_faults": sorted(
            f"{k}/{c}" for k, c, r in allr if r["feedforward_faults"] & ~r["cascade_faults"]
        ),
        "adapt_goal_met": all(
            r.get("adapt_faults", 1) == 0 and r.get("adapt_max_error_deg", 1e9) <= ADAPT_GOAL_DEG
            for _, _, r in noisy
        ),
        "adapt_worst_noisy_deg": max(
            (r.get("adapt_max_error_deg", float("nan")) for _, _, r in noisy), default=None
        ),
    }


def gains_file(sc: Scenario, directory: Path, cache: dict) -> tuple[Path, str]:
    """The scenario's parameter file with the gains the harness reports it with: the paper's where
    they hold the loop, else the tuned ones (runner.tune on `both`, as `python -m validate run`)."""
    pf = runner.ROOT / sc.params
    if str(pf) not in cache:
        probe = runner.run(replace(SCENARIOS["both"], params=str(pf)), pf)
        if runner.holds(probe.metrics):
            cache[str(pf)] = (pf, "the paper's")
        else:
            gains, _ = runner.tune(replace(SCENARIOS["both"], params=str(pf)), pf)
            text = f"tuned k_p={gains['kp']:g}, k_i={gains['ki']:g}, k_d={gains['kd']:g}"
            cache[str(pf)] = (runner.tuned_params_file(pf, gains, directory), text)
    return cache[str(pf)]


def _condition_job(job: tuple) -> Comparison:
    """run_condition for one (scenario key, parameter file, condition, folder, short, only): a pool task."""
    key, pf, cond, directory, short, only = job
    return run_condition(SCENARIOS[key], pf, cond, directory, short=short, only=only)


def run_all(directory: Path, keys: list[str] | None = None, progress=None, short: bool = False):
    """Every tracking scenario in every condition: (rows for the report, the comparisons). The gains of each
    parameter file are settled first (in this process); the pairs of runs then go to VALIDATE_WORKERS
    processes (default 2; 1: in this one) and come back in order, each run the same as alone."""
    cache: dict = {}
    keys = keys or tracking_scenarios()
    files = {key: gains_file(SCENARIOS[key], directory, cache) for key in keys}
    jobs = [(key, files[key][0], cond, directory, short, None) for key in keys for cond in CONDITIONS]
    for key in [k for k in BREAKDOWN if k in files]:
        pf = files[key][0]
        jobs += [
            (key, pf, "mismatch_plus", directory, short, name)  # a name not in the changes: none
            for name in ["none (noise only)", *mismatch_changes(pf, 1)]
        ]
    rows: dict[str, dict[str, dict]] = {key: {} for key in keys}
    comparisons: dict[tuple[str, str], Comparison] = {}
    parts: dict[str, dict] = {}
    with runner.pool_map() as pmap:
        for (key, _, cond, _, _, only), c in zip(jobs, pmap(_condition_job, jobs), strict=True):
            if only is None:
                rows[key][cond] = {**summary(c), "gains": files[key][1], "title": SCENARIOS[key].title}
                comparisons[(key, cond)] = c
                if progress:
                    progress()
            else:
                parts.setdefault(key, {})[only] = summary(c)
    return {
        "rows": rows,
        "verdicts": verdicts(rows),
        "breakdown": parts,
        "mismatch": MISMATCH,
        "friction_factor": FRICTION_FACTOR,
        "sensors": {
            "angle_noise_rad": IMU_NOISE,
            "angle_quantum_rad": IMU_QUANTUM,
            "force_noise_N": FORCE_NOISE,
            "force_quantum_N": FORCE_QUANTUM,
        },
    }, comparisons
