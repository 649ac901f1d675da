"""The synthesis' large-signal rule (criterion 4, derive/synthesis/criteria.py ``Evaluator.large_signal_ok``)
against the harness: (k_ps, ω) pairs of a current-mode file through the rule (both releases and the
pretension's k_ps), through the rule as it was before (the 0.005 rad release alone) and through the startup
scenarios the larger release stands for. A rule
that admits a pair the harness loses ships gains that fault at startup; one that rejects a pair the harness
holds refuses joints for nothing. ``python -m validate.experiments.release_rule`` prints the table."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

from derive.functions import build_functions
from derive.params import load
from derive.synthesis.closed_loop import ClosedLoopModel
from derive.synthesis.criteria import Evaluator, SynthesisConfig, gain_sets
from derive.synthesis.operating import grid

from .bundles import variant
from .runner import ROOT, run, worst_error
from .scenarios import SCENARIOS

KPS = (3.0, 7.0, 15.0, 40.0)  # A/N
OMEGA = (20.0, 34.0, 60.0, 100.0)  # rad/s, C1's triple pole
SCENARIO_KEYS = ("startup_offset", "startup_supported")
BEFORE = SynthesisConfig().transient_offset  # rad: the current-mode rule's one release until 2026-12-24


def _within(error_deg: float | None, bound_deg: float) -> bool:
    return error_deg is not None and error_deg <= bound_deg


def release_rule_check(params_file: Path | str, directory: Path, progress=None) -> dict:
    """Per pair: stable in the small (robust radius < 1 over the grid and the mismatches), the rule's verdict
    at cfg.release_offset and at BEFORE, and each startup scenario's faults and largest error (from the
    start, the hand-off's offset included)."""
    p = load(params_file)
    if p.control.output != "current":
        raise ValueError(f"{params_file}: the release rule under test is current mode's")
    cfg = SynthesisConfig()
    model = ClosedLoopModel(p, {s.name: s.function for s in build_functions(p)})
    ev = Evaluator(model, grid(model, cfg), cfg)
    soft = Evaluator(model, ev.points, replace(cfg, handoff_rule=True)) if p.control.soft_start > 0 else None
    # the harness holds a pair when both startups are fault-free and within the rule's own bound
    bound_deg = math.degrees(cfg.release_bound * cfg.release_offset)
    rows = []
    for kps in KPS:
        for omega in OMEGA:
            windup, tracking = gain_sets(p, kps, omega, cfg)
            row: dict = {"kps": kps, "omega": omega}
            row["radius"] = max(ev.radius(windup), ev.radius(tracking))
            row["admitted"] = kps >= ev.pretension_kps and ev.large_signal_ok(windup, tracking)
            row["admitted_before"] = ev.transient_ok(windup) and ev.transient_ok(tracking)
            if soft:  # the hand-off as the bundle runs it (the synthesis' last tier with a soft start)
                row["admitted_handoff"] = kps >= ev.pretension_kps and soft.large_signal_ok(windup, tracking)
            changes = {
                "control.kps": kps,
                "control.kw": tracking.kw,
                **{f"control.windup.{k}": getattr(windup, k) for k in ("kp", "ki", "kd")},
                **{f"control.tracking.{k}": getattr(tracking, k) for k in ("kp", "ki", "kd")},
            }
            name = f"{p.name}_release_{kps:g}_{omega:g}".replace(".", "p")
            pf = variant(params_file, changes, name, directory)
            for key in SCENARIO_KEYS:
                m = run(SCENARIOS[key], pf).metrics
                row[key] = {"faults": int(m["faults"]), "max_error_deg": worst_error(m)}
            row["harness_holds"] = all(
                row[k]["faults"] == 0 and _within(row[k]["max_error_deg"], bound_deg) for k in SCENARIO_KEYS
            )
            rows.append(row)
            if progress:
                progress(row)
    stable = [r for r in rows if r["radius"] < 1]
    return {
        "params": str(params_file),
        "release_offset_rad": cfg.release_offset,
        "harness_bound_deg": bound_deg,
        "before_rad": BEFORE,
        "pairs": len(rows),
        "stable_in_the_small": len(stable),
        "admitted_and_lost": sum(r["admitted"] and not r["harness_holds"] for r in stable),
        "rejected_and_held": sum(not r["admitted"] and r["harness_holds"] for r in stable),
        "before_admitted_and_lost": sum(r["admitted_before"] and not r["harness_holds"] for r in stable),
        "before_rejected_and_held": sum(not r["admitted_before"] and r["harness_holds"] for r in stable),
        **(
            {
                "handoff_admitted_and_lost": sum(
                    r["admitted_handoff"] and not r["harness_holds"] for r in stable
                ),
                "handoff_rejected_and_held": sum(
                    not r["admitted_handoff"] and r["harness_holds"] for r in stable
                ),
            }
            if soft
            else {}
        ),
        "rows": rows,
    }


if __name__ == "__main__":
    target = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "params" / "paper_simulation.toml")
    out = release_rule_check(
        target,
        ROOT / "build" / "release_rule",
        progress=lambda r: print(
            f"k_ps {r['kps']:g} omega {r['omega']:g}: radius {r['radius']:.5f} admitted {r['admitted']} "
            f"(before {r['admitted_before']}, hand-off {r.get('admitted_handoff')}) harness "
            + ", ".join(f"{k} faults {r[k]['faults']} err {r[k]['max_error_deg']}" for k in SCENARIO_KEYS),
            flush=True,
        ),
    )
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    if len(sys.argv) > 2:
        Path(sys.argv[2]).write_text(json.dumps(out, indent=1) + "\n")
