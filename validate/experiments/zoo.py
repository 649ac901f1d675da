"""The design zoo (``python -m validate zoo``): the whole toolchain on joints drawn from the design space.

For every design of ``derive.space.sample`` (a parameter file with ``control.gains = "auto"``), as a user
would run it: ``derive generate`` (the CLI, in-process, its exit code and its one line); then every
target (``fmu``, ``mjcf``, ``urdf``, ``tune``, the float bundle); then in the SIL the scenarios of
:data:`SCENARIO_KEYS`, and optionally the ``excite`` log through the identification. A design's status:

- ``held``: generated, the certificate holds, ``both`` and ``chirp_roll`` fault-free within :data:`GOALS`,
  ``startup_supported`` fault-free and settled (over its last SETTLED_WINDOW within the ``both`` goal of
  its setpoint), and the identification within its goals (``startup_offset``, the follower unsupported
  while its strings are slack, is recorded, not a goal: a top-heavy follower falls then);
- ``generated``: generated, but a scenario missed its goal (the metrics say which);
- ``refused``: ``derive generate`` exited 2 with one line (the reason);
- ``traceback``: any stage raised (the stage and the exception's last line): a bug of the toolchain.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
import traceback
from collections.abc import Collection
from pathlib import Path

import numpy as np

from derive.params import dump_params

STATUSES = ("held", "generated", "refused", "traceback")
SCENARIO_KEYS = ("both", "chirp_roll", "startup_offset", "startup_supported")
TARGETS = ("fmu", "mjcf", "urdf", "tune", "float")
GOALS = {
    "both_max_error_deg": 0.5,
    "chirp_roll_max_error_deg": 1.0,
    "strings_rel_error": 0.03,
    "follower_rel_error": 0.05,
}  # follower: its first moment (the mass is weighed: given to identify)
SETTLED_WINDOW = 0.25  # s: a startup's last stretch, where the joint must have reached its setpoint
STARTUP_SETTLE = 2.0  # s after the pretension a startup runs for (_long_enough)


def _cli(module: str, argv: list[str]) -> tuple[int, str]:
    """(exit code, what it wrote on stderr besides its progress line) of ``python -m MODULE ARGV``, run in
    this process: on exit 2 that is the one-line error."""
    main = __import__(f"{module}.__main__", fromlist=["main"]).main
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(argv)
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip() and not ln.startswith("synthesizing")]
    return int(rc or 0), "\n".join(lines)


def _stage_error(stage: str, err: BaseException) -> str:
    last = traceback.format_exception_only(type(err), err)[-1].strip()
    return f"{stage}: {last}"


def _scenario_metrics(key: str, params_file: Path, short: bool = False) -> dict:
    from . import runner
    from .scenarios import SCENARIOS

    sc = SCENARIOS[key]
    if key.startswith("startup") and not short:
        sc = _long_enough(sc, params_file)
    r = runner.run(sc, params_file, short=short)
    m, log = r.metrics, r.log
    late = log["t"] > log["t"][-1] - SETTLED_WINDOW
    final = np.degrees(np.abs(log.stack("q", 2) - log.stack("theta", 2)))[late]
    return {
        "max_error_deg": runner.worst_error(m),
        "setpoint_max_rad": float(np.abs(log.stack("q", 2)).max()),
        "final_error_deg": float(final.max()) if final.size else None,
        "faults": int(m["faults"]),
        "first_fault_s": m.get("first_fault_s"),
        "tracking_switch_s": m.get("tracking_switch_s"),
    }


def _long_enough(sc, params_file: Path):
    """A startup scenario long enough for the pretension to end and the joint to settle: the strings wind
    from unwound at the pretension's rate (derive/constants.py pretension_rate) to their wound angles at
    θ = 0; its own duration, or 1.5 x that winding time + STARTUP_SETTLE, the longer. (At 3 s, 60 designs of
    the 200-design zoo were still winding when the run ended: their hand-off was never tried.)"""
    from dataclasses import replace

    from derive.constants import pretension_rate
    from derive.params import load, rest_string_length

    from .runner import wound_motor_angles

    p = load(params_file)
    winding = float(
        np.max(wound_motor_angles(p, np.full(3, rest_string_length(p.geometry))))
    ) / pretension_rate(p)
    return replace(sc, duration=max(sc.duration or 3.0, 1.5 * winding + STARTUP_SETTLE))


def _identification(params_file: Path, directory: Path) -> dict:
    """The excite run's sensor log through ``identify`` (identify.identify_run: the weighed mass given,
    the errors against this design's own file)."""
    from . import runner
    from .identify import IdentifyError, identify_run
    from .scenarios import SCENARIOS

    try:
        return identify_run(runner.run_followed(SCENARIOS["excite"], params_file), params_file, directory)
    except IdentifyError as err:  # the identification's own one-line refusal: a missed goal, not a crash
        return {"error": str(err)}


def run_design(
    doc: dict, directory: str | Path, identification: bool = False, targets: bool = True, short: bool = False
) -> dict:
    """One design, every stage (a Dask task): {name, params, status, reason, metrics, seconds, stage_seconds}.
    short: the scenarios' first seconds only (the test suite's budget)."""
    t0 = time.perf_counter()
    d = Path(directory) / doc["name"]
    d.mkdir(parents=True, exist_ok=True)
    pf = d / f"{doc['name']}.toml"
    pf.write_text(dump_params(doc))
    row: dict = {
        "name": doc["name"],
        "params": doc,
        "status": "traceback",
        "reason": "",
        "metrics": {"mode": doc["control"]["output"]},
    }
    stage = "generate"
    stages: dict[str, float] = {}
    t_stage = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t_stage
        stages[name] = round(time.perf_counter() - t_stage, 3)
        t_stage = time.perf_counter()

    try:
        rc, line = _cli("derive", ["generate", "--params", str(pf), "--out", str(d / "gen")])
        if rc != 0:
            row.update(
                status="refused" if rc == 2 and "\n" not in line else "traceback", reason=line or f"exit {rc}"
            )
            return row
        import json

        cert = json.loads((d / "gen" / "stability.json").read_text())
        m = row["metrics"]
        m["holds"] = bool(cert["holds"])
        m["spectral_radius"] = float(cert["spectral_radius_max"])
        m["reach_rad"] = float(cert["grid"]["theta_max_rad"])  # where the joint can rest at all
        robust = cert.get("robust", {}).get("spectral_radius_max")
        m["robust_spectral_radius"] = None if robust is None else float(robust)
        lap("generate")
        if targets:
            m["targets"] = {}
            for target in TARGETS:
                stage = target
                argv = {
                    "fmu": ["fmu", "--params", str(pf), "--out", str(d / "fmu")],
                    "mjcf": ["mjcf", "--params", str(pf), "--out", str(d / "export")],
                    "urdf": ["urdf", "--params", str(pf), "--out", str(d / "export")],
                    "tune": ["tune", "--params", str(pf), "--out", str(d / "tuned.toml")],
                    "float": [
                        "generate",
                        "--params",
                        str(pf),
                        "--out",
                        str(d / "gen-float"),
                        "--precision",
                        "float",
                    ],
                }[target]
                rc, line = _cli("derive", argv)
                lap(target)
                m["targets"][target] = rc
                if rc != 0:
                    row.update(status="traceback", reason=f"{target}: exit {rc}: {line}")
                    return row
        for key in SCENARIO_KEYS:
            stage = key
            m[key] = _scenario_metrics(key, pf, short)
            lap(key)
        if identification:
            stage = "identify"
            m["identify"] = _identification(pf, d)
            lap("identify")
        row["status"] = "held" if meets_goals(m) else "generated"
        row["reason"] = "" if row["status"] == "held" else missed_goals(m)
    except Exception as err:  # noqa: BLE001 -- the zoo records a crash of any stage instead of dying
        row.update(status="traceback", reason=_stage_error(stage, err))
    finally:
        row["seconds"] = time.perf_counter() - t0
        row["stage_seconds"] = stages
    return row


def _settled(final_error_deg: float | None) -> bool:
    """A startup reached its setpoint: its last SETTLED_WINDOW within the ``both`` goal (a run logged
    before the final error was, None, is not judged)."""
    return final_error_deg is None or final_error_deg <= GOALS["both_max_error_deg"]


def _beyond_reach(m: dict, s: dict) -> str:
    """What a missed scenario asked beyond the joint's reach (the certificate's grid.theta_max_rad: past
    it the joint cannot rest, derive generate's note says why), '' when it stayed within."""
    reach, peak = m.get("reach_rad"), s.get("setpoint_max_rad")
    if reach is None or peak is None or peak <= reach + 1e-9:
        return ""
    return f" (its setpoint reaches {peak:.3g} rad, beyond the joint's reach of +-{reach:.3g} rad)"


def missed_goals(m: dict) -> str:
    """What a generated design missed, in one line ('' when nothing)."""
    out = []
    if not m.get("holds", False):
        out.append(f"certificate does not hold (radius {m.get('spectral_radius')})")
    for key, goal in (
        ("both", GOALS["both_max_error_deg"]),
        ("chirp_roll", GOALS["chirp_roll_max_error_deg"]),
        ("startup_supported", math.inf),
    ):
        s = m.get(key)
        if s is None:
            continue
        if s["faults"]:
            out.append(f"{key}: fault {s['faults']} at {s['first_fault_s']} s{_beyond_reach(m, s)}")
        elif s["max_error_deg"] is None:
            out.append(f"{key}: no error measured after the settle time")
        elif not s["max_error_deg"] <= goal:
            out.append(f"{key}: {s['max_error_deg']:.3g} deg > {goal} deg{_beyond_reach(m, s)}")
        elif key == "startup_supported" and not _settled(s.get("final_error_deg")):
            out.append(
                f"{key}: fault-free but {s.get('final_error_deg', math.nan):.3g} deg off at the end (the "
                "pretension or the hand-off did not finish)"
            )
    ident = m.get("identify")
    if ident and "error" in ident:
        out.append(f"identify: {ident['error']}")
    elif ident and ident.get(
        "excite_faults"
    ):  # lost at every pace run_followed tried: not identification data
        out.append(
            f"identify: the excite run faulted ({ident['excite_faults']}) even {ident['time_scale']:g} x "
            f"slower (at {ident.get('amplitude_scale', 1.0):.3g} x its amplitude, inside the joint's reach)"
        )
    elif ident:
        for key, goal in (
            ("stiffness_rel_error", GOALS["strings_rel_error"]),
            ("radius_rel_error", GOALS["strings_rel_error"]),
            ("first_moment_rel_error", GOALS["follower_rel_error"]),
        ):
            if not ident[key] <= goal:
                out.append(f"identify {key} {ident[key]:.3g} > {goal}")
    return "; ".join(out)


def meets_goals(m: dict) -> bool:
    return missed_goals(m) == ""


def summarize(rows: list[dict]) -> dict:
    """Counts by status, the worst tracking, and the share generated with holding gains."""
    n = len(rows)
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    generated = [r for r in rows if r["status"] in ("held", "generated")]
    worst = max(
        (e for r in generated if (e := r["metrics"].get("both", {}).get("max_error_deg")) is not None),
        default=None,
    )
    worst_chirp = max(
        (e for r in generated if (e := r["metrics"].get("chirp_roll", {}).get("max_error_deg")) is not None),
        default=None,
    )
    holding = sum(r["metrics"].get("holds", False) for r in generated)
    return {
        "designs": n,
        "generated": len(generated),
        "held": counts["held"],
        "missed_goals": counts["generated"],
        "refused": counts["refused"],
        "tracebacks": counts["traceback"],
        "generated_holding_fraction": holding / n if n else None,  # of all designs: the goal
        "worst_tracking_deg": worst,
        "worst_chirp_roll_deg": worst_chirp,
        "median_seconds_per_design": float(np.median([r["seconds"] for r in rows])) if rows else None,
    }


def ordered(rows: list[dict]) -> list[dict]:
    """The report's order: refusals and tracebacks first, then the worst tracking first."""
    rank = {"traceback": 0, "refused": 1, "generated": 2, "held": 3}
    return sorted(
        rows,
        key=lambda r: (
            rank[r["status"]],
            -(r["metrics"].get("both", {}).get("max_error_deg") or 0.0),
            r["name"],
        ),
    )


def _chosen(which: int | Collection[str] | None, index: int, name: str) -> bool:
    """Whether design ``index`` (called ``name``) is among ``which``: all (None), the first n (an int), or by
    name."""
    if which is None:
        return True
    if isinstance(which, int):
        return index < which
    return name in which


def on_dask(task, jobs: list[tuple], scheduler: str | None, workers: int, progress=None) -> list:
    """task(*job) for every job on Dask (a LocalCluster of ``workers`` processes, or ``scheduler``), in the
    order they finish; progress(result) after each."""
    from distributed import as_completed

    from .montecarlo import _client

    client, cluster = _client(scheduler, workers)
    rows = []
    try:
        for f in as_completed([client.submit(task, *job, pure=False) for job in jobs]):
            rows.append(f.result())
            if progress:
                progress(rows[-1])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


def zoo(
    space_path: Path | str,
    samples: int,
    seed: int,
    out: Path,
    scheduler: str | None = None,
    workers: int = 2,
    identify: int | Collection[str] | None = None,
    targets: int | Collection[str] | None = None,
    progress=None,
    designs: list[dict] | None = None,
    short: bool = False,
) -> dict:
    """Every sampled design on Dask (a LocalCluster of ``workers`` processes, or ``scheduler``): zoo.json's
    document. ``identify`` and ``targets``: how many of the designs (the first), or which (by name), also go
    through the identification and every target (None: all); ``designs`` replaces the sample; short: the
    scenarios' first seconds only."""
    from derive.space import load_space, sample

    space = load_space(space_path)
    docs = designs if designs is not None else sample(space, samples, seed)
    directory = Path(out) / "zoo"
    t0 = time.perf_counter()
    rows = ordered(
        on_dask(
            run_design,
            [
                (
                    doc,
                    str(directory),
                    _chosen(identify, i, doc["name"]),
                    _chosen(targets, i, doc["name"]),
                    short,
                )
                for i, doc in enumerate(docs)
            ],
            scheduler,
            workers,
            progress,
        )
    )
    return {
        "samples": len(docs),
        "seed": seed,
        "space": {"file": str(space_path), "sha256": space.sha256},
        "directory": str(directory),
        "wall_time_s": time.perf_counter() - t0,
        "scheduler": scheduler or f"LocalCluster({workers} workers)",
        "goals": GOALS,
        "designs": rows,
        "summary": summarize(rows),
    }
