"""Disturbance rejection (issue 31's goal, control.reject): how much of a sustained external torque's cost
on tracking the observer's estimate in C2 takes away, on the paper's joint and on joints that carry a larger
load.

The measure is tests/test_observer.py's: the roll angle's largest departure from the same run without the
load, 0.1 to 1 s after the load comes on (``load_step`` against ``load_step_reject``); the ratio is reject's
over the observer-only run's. The paper's joint rides out 3 mN m (scenarios.LOAD_STEP_NM); 30 mN m, the
issue's figure, sets its cascade into a limit cycle that ends at the joint limit. So the same measure runs at
30 mN m on the held designs of ``validate zoo --samples 200 --seed 1`` whose triad is stiffest against a
joint torque (1.5 K_L r², the strings' stiffness about one axis at rest): the joints a user would build to
carry loads.

    python -m validate.experiments.rejection_study [--designs N] [--write]

``--write`` records the result as results/observer.json's ``rejection.load_bearing``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from derive.params import Params, dump_params

LOAD_BEARING_NM = 0.03  # issue 31's load_step torque
WINDOW_S = (0.1, 1.0)  # after the load: the first 100 ms are the strings' to twist (docs/control.md)
ZOO = {"samples": 200, "seed": 1}


def departure(key: str, params_file: Path | None = None, torque: float | None = None) -> dict:
    """The scenario ``key`` (on ``params_file``, its own by default) with its load set to ``torque`` (N m,
    its own by default), against the same run unloaded: the largest departure (deg) of the loaded axis in
    WINDOW_S after the load, and both runs' fault words."""
    from . import runner
    from .scenarios import SCENARIOS

    sc = SCENARIOS[key]
    axis, at, until, own = sc.external[0]
    loaded_sc = replace(sc, external=((axis, at, until, own if torque is None else torque),))
    loaded, unloaded = runner.run(loaded_sc, params_file), runner.run(replace(sc, external=()), params_file)
    t, step = loaded.log["t"], sc.settle + at
    window = (t >= step + WINDOW_S[0]) & (t < step + WINDOW_S[1])
    gap = np.degrees(np.abs(loaded.log[f"theta{axis}"] - unloaded.log[f"theta{axis}"]))
    return {
        "departure_deg": float(gap[window].max()),
        "faults": int(loaded.metrics["faults"]),
        "unloaded_faults": int(unloaded.metrics["faults"]),
    }


def rejection(params_file: Path, torque: float) -> dict:
    """``load_step`` and ``load_step_reject`` on one file at ``torque``: both departures, the ratio, and
    whether every run was fault-free."""
    plain, reject = (departure(k, params_file, torque) for k in ("load_step", "load_step_reject"))
    fault_free = all(r["faults"] == r["unloaded_faults"] == 0 for r in (plain, reject))
    return {
        "torque_Nm": torque,
        "observer_only_deviation_deg": round(plain["departure_deg"], 4),
        "reject_deviation_deg": round(reject["departure_deg"], 4),
        "ratio": round(reject["departure_deg"] / plain["departure_deg"], 3) if fault_free else None,
        "fault_free": fault_free,
        "faults": {"observer_only": plain["faults"], "reject": reject["faults"]},
        "unloaded_faults": {"observer_only": plain["unloaded_faults"], "reject": reject["unloaded_faults"]},
    }


def stiffest_held(n: int, root: Path) -> list[dict]:
    """The n held designs of the recorded 200-design zoo (results/zoo200.json, speed_set) with the largest
    1.5 K_L r², stiffest first."""
    from derive.params import parse_as_file
    from derive.space import load_space, sample

    recorded = json.loads((root / "results" / "zoo200.json").read_text())["speed_set"]
    missed = set(recorded["missed_goal_designs"]) | set(recorded["refused_designs"])
    drawn = sample(load_space(root / "params" / "space.toml"), ZOO["samples"], ZOO["seed"])
    docs = [d for d in drawn if d["name"] not in missed]

    return sorted(docs, key=lambda d: triad_stiffness(parse_as_file(d, d["name"])), reverse=True)[:n]


def triad_stiffness(p: Params) -> float:
    """N m/rad: 1.5 K_L r², the strings' stiffness about one joint axis at rest."""
    return 1.5 * p.string.stiffness * p.geometry.r**2


def study(designs: int, root: Path) -> dict:
    """The paper's joint at its load (scenarios.LOAD_STEP_NM) and the ``designs`` stiffest held zoo designs at
    LOAD_BEARING_NM."""
    from derive.params import parse_as_file

    from .scenarios import LOAD_STEP_NM

    rows = []
    with tempfile.TemporaryDirectory(prefix="rejection-") as tmp:
        for doc in stiffest_held(designs, root):
            path = Path(tmp) / f"{doc['name']}.toml"
            path.write_text(dump_params(doc))
            p = parse_as_file(doc, doc["name"])
            row = {
                "design": doc["name"],
                "output": p.control.output,
                "triad_stiffness_Nm_per_rad": round(triad_stiffness(p), 4),
                "drive_hz": p.drive.velocity_bandwidth_hz,
                **rejection(path, LOAD_BEARING_NM),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    paper = rejection(root / "params" / "paper_auto.toml", LOAD_STEP_NM)
    held = [r["ratio"] for r in rows if r["fault_free"]]
    return {
        "source": {
            "command": f"python -m validate.experiments.rejection_study --designs {designs} --write",
            "window_s": list(WINDOW_S),
        },
        "paper_auto": paper,
        "designs_run": len(rows),
        "designs": rows,
        "fault_free": len(held),
        "best_ratio": min(held) if held else None,
        "worst_ratio": max(held) if held else None,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m validate.experiments.rejection_study", description=__doc__)
    ap.add_argument("--designs", type=int, default=8, help="the stiffest held zoo designs to run (default 8)")
    ap.add_argument("--write", action="store_true", help="record it in results/observer.json")
    args = ap.parse_args(argv)
    root = Path(__file__).resolve().parents[2]
    result = study(args.designs, root)
    print(json.dumps({k: v for k, v in result.items() if k != "designs"}, indent=2))
    if args.write:
        record(result, root / "results" / "observer.json")


def record(result: dict, path: Path) -> None:
    """``result`` as ``rejection.load_bearing`` of the results file at ``path``, dated, the rest kept."""
    import datetime

    from derive.staging import write_text_atomic

    from ..results import git_commit

    doc = json.loads(path.read_text())
    result["source"].update(date=datetime.date.today().isoformat(), commit=git_commit())
    doc["rejection"]["load_bearing"] = result
    write_text_atomic(path, json.dumps(doc, indent=2, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    main()
