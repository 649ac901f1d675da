"""The report folder: metrics.json, the figures, and index.html with the table
"paper vs this simulation" (one sentence on each difference)."""

from __future__ import annotations

import contextlib
import fcntl
import html
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import get_args

import jinja2

from derive.constants import fault_names
from derive.model.plant_numbers import STEP_FACTOR

from ..experiments.runner import worst_error
from ..experiments.scenario_type import PaperRow, Scenario
from ..experiments.scenarios import PAPER_FMIN_SLOPES, PAPER_TRACKING_BOUND_DEG, SCENARIOS
from .glance import verdicts

TEMPLATE = Path(__file__).resolve().parent / "report.html.jinja"


def _fmt(x, digits=2):
    if x is None:
        return "n/a"
    if isinstance(x, (list, tuple)):
        return " / ".join(_fmt(v, digits) for v in x)
    return f"{x:.{digits}f}"


def _fault_names(bits: int) -> str:
    """Every bit of the fault word by its name in derive/constants.py (bit 6, adaptation, among them)."""
    return fault_names(bits)


def _tracking_row(k: str, m: dict, sc: Scenario) -> dict:
    """Fig. 16's experiments: the maximum error against the paper's bound."""
    worst = worst_error(m)
    gains = "the paper's gains" if not k.endswith("_auto") else m.get("gains_text", "auto gains")
    if m["faults"]:
        sentence = (
            f"With {gains} the loop does not hold in this model: fault ({_fault_names(m['faults'])}) at "
            f"{_fmt(m['first_fault_s'])} s."
        )
    elif worst is None:
        sentence = f"With {gains} no error was measured after the settle time."
    elif worst > 5.0:
        sentence = (
            f"With {gains} the loop does not hold in this model: it oscillates with a growing error "
            f"({worst:.2f} deg) without latching a fault."
        )
    elif worst <= PAPER_TRACKING_BOUND_DEG:
        sentence = f"With {gains} the simulation stays inside the paper's bound ({worst:.2f} deg)."
    else:
        sentence = (
            f"With {gains} the error ({worst:.2f} deg) exceeds the paper's {PAPER_TRACKING_BOUND_DEG} deg: "
            "the simulated force loop (K_L = 1000 N/m, k_ps read as (rad/s)/N) is slower than the paper's "
            "hardware."
        )
    return {
        "what": f"tracking error, experiment [{k}]",
        "paper": f"±{PAPER_TRACKING_BOUND_DEG} deg",
        "sim": f"max {_fmt(m['max_abs_error_deg'])} deg (roll / pitch)",
        "note": sentence,
    }


def _windup_row(k: str, m: dict, sc: Scenario) -> dict:
    """Fig. 15: when the startup leaves the windup gains."""
    sw = m["tracking_switch_s"]
    note = f"Both axes switch to tracking at {_fmt(sw, 3)} s. " + (
        f"Then fault ({_fault_names(m['faults'])}) at {_fmt(m['first_fault_s'], 3)} s: with these gains the "
        "loop does not hold after the pretension."
        if m["faults"]
        else "No fault: the bundle pretensioned the strings to f_min first."
    )
    return {
        "what": f"windup -> tracking transition [{k}]",
        "paper": "windup gains until the first zero crossing of the angle error (Fig. 15)",
        "sim": f"switch at {_fmt(sw, 3)} s",
        "note": note,
    }


def _chirp_row(k: str, m: dict, sc: Scenario) -> dict | None:
    """Fig. 18 / Table III: the error per chirp cycle (None if the run has no per-cycle errors)."""
    if "cycle_max_error_deg" not in m:
        return None
    c = m["cycle_max_error_deg"]
    trend = (
        "grows"
        if all(a is not None and b is not None and b >= a for a, b in zip(c, c[1:], strict=False))
        else "does not grow monotonically"
    )
    return {
        "what": f"error per Table III cycle [{k}]",
        "paper": "increasing marginally with velocity and acceleration",
        "sim": f"{_fmt(c)} deg",
        "note": f"The per-cycle maximum error {trend} with the cycle's speed"
        + (f"; fault ({_fault_names(m['faults'])})." if m["faults"] else "."),
    }


def _mass_row(k: str, m: dict, sc: Scenario) -> dict:
    """Fig. 19 / Table IV: whether the loop holds with the follower's added mass."""
    return {
        "what": f"follower mass [{k}]",
        "paper": sc.paper,
        "sim": f"max {_fmt(m['max_abs_error_deg'])} deg, faults: {_fault_names(m['faults'])}",
        "note": "Holds the loop."
        if not m["faults"] and (worst_error(m) or math.inf) < 5
        else "Does not hold the loop with these gains in this model.",
    }


def _simulation_row(k: str, m: dict, sc: Scenario) -> dict:
    """Fig. 16's simulation: the paper's current-mode configuration."""
    return {
        "what": f"paper's simulation configuration [{k}]",
        "paper": "simulation error very small",
        "sim": f"max {_fmt(m['max_abs_error_deg'])} deg, faults: {_fault_names(m['faults'])}",
        "note": "A pure P force loop on motor current cannot hold the string tension against the "
        "load torque h f without steady error; the paper's Simscape model evidently differs.",
    }


# Scenario.compare -> its row (None: no row); the table's order is PaperRow's.
ROW_BUILDERS: dict[str, Callable[[str, dict, Scenario], dict | None]] = {
    "tracking_error": _tracking_row,
    "windup_transition": _windup_row,
    "chirp_cycles": _chirp_row,
    "follower_mass": _mass_row,
    "paper_simulation": _simulation_row,
}


def scenario_rows(S: dict) -> list[dict]:
    """The rows of the scenarios that declare a ``compare`` kind, by kind, then in SCENARIOS order:
    each with its file's gains, then its KEY_auto run, those present in S."""
    rows = []
    for kind in get_args(PaperRow):
        for sc in SCENARIOS.values():
            if sc.compare != kind:
                continue
            for k in (sc.key, sc.key + "_auto"):
                row = ROW_BUILDERS[kind](k, S[k], sc) if k in S else None
                if row is not None:
                    rows.append(row)
    return rows


def comparison_rows(metrics: dict) -> list[dict]:
    """Every number the paper reports, beside this simulation's, with a sentence on the difference."""
    rows = scenario_rows(metrics.get("scenarios", {}))
    fs = metrics.get("fmin_sweep")
    if fs:
        for label in ("upper", "lower"):
            v = fs.get(f"{label}_slope_deg_per_N")
            rows.append(
                {
                    "what": f"f_min effect on the {label} roll limit",
                    "paper": f"{PAPER_FMIN_SLOPES[label]:+.3f} deg/N",
                    "sim": "n/a (stop rule never fired)" if v is None else f"{v:+.3f} deg/N",
                    "note": (
                        "Same sign as the paper: more pre-tension widens the range."
                        if v is not None and (v > 0) == (PAPER_FMIN_SLOPES[label] > 0)
                        else "Different sign or no measurement: see the sweep table."
                    )
                    + f" Gains: {fs.get('gains', 'paper')}.",
                }
            )
    fo = metrics.get("fmin_online")
    if fo:
        ok = fo.get("range_change_deg") is not None
        rows.append(
            {
                "what": f"online f_min {fo['f_min_from_N']:g} → {fo['f_min_to_N']:g} N mid-ramp "
                f"[fmin_online_auto]",
                "paper": "proposed (Section V-C, Fig. 24), not demonstrated",
                "sim": (
                    f"range {fo['range_change_deg']:+.2f} deg against {fo['predicted_change_deg']:+.2f} deg "
                    f"from the sweep's slope ({100 * fo['relative_deviation']:.1f} % off), faults: "
                    f"{_fault_names(fo['faults'])}"
                )
                if ok
                else f"no comparison (stop rule or sweep missing), faults: {_fault_names(fo['faults'])}",
                "note": (
                    "The bundle's tsa_controller_set_f_min shifts the stroke window live, as the sweep of "
                    "fixed f_min predicts."
                    if fo.get("met")
                    else "Outside the 25 % goal: see the fmin_online run."
                ),
            }
        )
    return rows


def figures_of(out: Path) -> dict[str, str]:
    """The scenario figures already in a report folder, by key."""
    return {
        p.stem: p.name
        for p in sorted(out.glob("*.png"))
        if not p.name.startswith(("fault_", "feedforward", "chain", "montecarlo", "sweep", "zoo"))
    }


def _mm(values) -> list:
    return [v * 1000 for v in values]


def write(out: Path, metrics: dict, figures: dict[str, str], notes: list[str]) -> Path:
    """metrics.json and index.html; the fault-injection section comes from faults.json if present."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    faults_path = out / "faults.json"
    faults = json.loads(faults_path.read_text()) if faults_path.exists() else None
    ff_path = out / "feedforward.json"
    feedforward = json.loads(ff_path.read_text()) if ff_path.exists() else None
    env = jinja2.Environment(
        undefined=jinja2.StrictUndefined, autoescape=True, trim_blocks=True, lstrip_blocks=True
    )
    text = env.from_string(TEMPLATE.read_text()).render(
        metrics=metrics,
        figures=figures,
        rows=comparison_rows(metrics),
        notes=notes,
        fmt=_fmt,
        faults=faults,
        fault_names=_fault_names,
        feedforward=feedforward,
        scenarios=SCENARIOS,
        zip=zip,
        mm=_mm,
        step_factor=STEP_FACTOR,
        escape=html.escape,
        glance=verdicts(metrics, faults, figures, PAPER_TRACKING_BOUND_DEG),
    )
    path = out / "index.html"
    path.write_text(text)
    return path


@contextlib.contextmanager
def _locked(out: Path):
    """The report folder to one command at a time: `make validate` runs its stages two at a time, and each
    reads metrics.json, adds its part and writes it back with the page (without the lock one could write
    over what the other had just added)."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".metrics.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def update(out: Path, notes: list[str], change: Callable[[dict], None] | None = None) -> tuple[Path, dict]:
    """(index.html, metrics): OUT/metrics.json as it is now ({"scenarios": {}} when there is none) with
    ``change`` applied, written back with the page of every figure in OUT, under the folder's lock."""
    with _locked(out):
        path = out / "metrics.json"
        metrics = json.loads(path.read_text()) if path.exists() else {"scenarios": {}}
        if change is not None:
            change(metrics)
        return write(out, metrics, figures_of(out), notes), metrics
