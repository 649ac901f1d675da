"""The report's first screen: one verdict per capability (tracking, startup, faults, identification,
the arm, Monte Carlo, the design zoo), each with its headline figure and a picture, before the tables.

A capability the report's runs did not include is "not run", never a pass. Verdicts only read what the
runs wrote (metrics.json, faults.json); the goals are the paper's tracking bound and the harness's own
(the fault cases' deadlines, the arm's goals, the zoo's GOALS)."""

from __future__ import annotations

from dataclasses import dataclass

from ..experiments.runner import worst_error
from ..experiments.scenarios import SCENARIOS
from ..experiments.zoo import GOALS as IDENTIFY_GOALS  # the identification's goals, the zoo's

MET, MISSED, NOT_RUN = "met", "missed", "not run"
TRACKING = [k for k, sc in SCENARIOS.items() if sc.compare == "tracking_error"]
STARTUP = [k for k, sc in SCENARIOS.items() if sc.figure == "startup"]


@dataclass(frozen=True)
class Verdict:
    capability: str
    status: str  # MET, MISSED or NOT_RUN
    headline: str  # the figure that decides it, with its unit
    anchor: str  # where the report details it
    figure: str | None  # a picture of it (a file of the report folder)


def _runs(S: dict, keys: list[str]) -> dict[str, dict]:
    """Each key's auto-gains row where the report has one (the gains that hold), else its own row."""
    out = {}
    for k in keys:
        row = S.get(k + "_auto") or S.get(k)
        if row is not None:
            out[k + "_auto" if k + "_auto" in S else k] = row
    return out


def _or_inf(x: float | None) -> float:
    """None (not measured) sorts as the worst."""
    return float("inf") if x is None else x


def _tracking(S: dict, figures: dict, limit: float) -> Verdict:
    runs = _runs(S, TRACKING)
    if not runs:
        return Verdict("Tracking", NOT_RUN, "no tracking scenario in this report", "scenarios", None)
    worst = max(runs, key=lambda k: _or_inf(worst_error(runs[k])))
    err = worst_error(runs[worst])
    ok = all(m["faults"] == 0 for m in runs.values()) and err is not None and err <= limit
    shown = "n/a" if err is None else f"{err:.3f}°"
    return Verdict(
        "Tracking",
        MET if ok else MISSED,
        f"worst {shown} ({worst}), goal ≤ {limit:g}°, "
        f"{sum(m['faults'] == 0 for m in runs.values())}/{len(runs)} fault-free",
        "scenarios",
        figures.get(worst),
    )


def _startup(S: dict, figures: dict) -> Verdict:
    runs = _runs(S, STARTUP)
    if not runs:
        return Verdict("Startup", NOT_RUN, "no startup scenario in this report", "scenarios", None)
    switched = [
        max(t for t in m["tracking_switch_s"])
        for m in runs.values()
        if m["faults"] == 0 and all(t is not None for t in m["tracking_switch_s"])
    ]
    clean = sum(m["faults"] == 0 for m in runs.values())
    head = f"{clean}/{len(runs)} fault-free" + (
        f", tracking on both axes by {max(switched):.2f} s" if switched else ""
    )
    first = next(iter(runs))
    return Verdict("Startup", MET if clean == len(runs) else MISSED, head, "scenarios", figures.get(first))


def _faults(faults: dict | None) -> Verdict:
    if not faults:
        return Verdict("Fault detection", NOT_RUN, "validate faults not run", "faults", None)
    cases = {k: c for k, c in faults["cases"].items() if c.get("expected_bit")}
    caught = [k for k, c in cases.items() if c.get("detected") and c.get("within_deadline")]
    figure = (faults.get("figures") or {}).get(next(iter(cases), ""), None)
    return Verdict(
        "Fault detection",
        MET if len(caught) == len(cases) else MISSED,
        f"{len(caught)}/{len(cases)} injected faults flagged within their deadline",
        "faults",
        figure,
    )


def _identification(metrics: dict) -> Verdict:
    ident = metrics.get("identification")
    if not ident:
        return Verdict("Identification", NOT_RUN, "no excite run in this report", "identification", None)
    if "error" in ident:
        return Verdict("Identification", MISSED, ident["error"], "identification", None)
    strings = max(ident["stiffness_rel_error"], ident["radius_rel_error"])
    moment = ident["first_moment_rel_error"]
    ok = strings <= IDENTIFY_GOALS["strings_rel_error"] and moment <= IDENTIFY_GOALS["follower_rel_error"]
    return Verdict(
        "Identification",
        MET if ok else MISSED,
        f"K_L, r_s within {100 * strings:.2g} %, first moment within {100 * moment:.2g} % (goals "
        f"{100 * IDENTIFY_GOALS['strings_rel_error']:g} %, {100 * IDENTIFY_GOALS['follower_rel_error']:g} %)",
        "identification",
        None,
    )


def _arm(metrics: dict) -> Verdict:
    c = metrics.get("chain")
    if not c:
        return Verdict("Multi-segment arm", NOT_RUN, "validate chain not run", "chain", None)
    goals = c["goals"]
    return Verdict(
        "Multi-segment arm",
        MET if all(g["met"] for g in goals.values()) else MISSED,
        f"tip {c['tip_max_error_mm']:.3f} mm, joints {c['joint_max_error_deg']:.3f}°, faults {c['faults']}; "
        f"{sum(g['met'] for g in goals.values())}/{len(goals)} goals met",
        "chain",
        c.get("figure"),
    )


def _montecarlo(metrics: dict) -> Verdict:
    mc = metrics.get("montecarlo")
    if not mc:
        return Verdict("Monte Carlo", NOT_RUN, "validate montecarlo not run", "montecarlo", None)
    res = mc["results"]
    worst = max(res, key=lambda c: res[c]["p_fault"])
    q99 = max((r["quantiles_deg"].get("99") or 0.0) for r in res.values())
    return Verdict(
        "Monte Carlo",
        MET if res[worst]["p_fault"] == 0 else MISSED,
        f"p(fault) ≤ {res[worst]['p_fault']:.3f} ({worst}), 99 % of max errors ≤ {q99:.3f}°",
        "montecarlo",
        mc.get("figure"),
    )


def _zoo(metrics: dict) -> Verdict:
    z = metrics.get("zoo")
    if not z:
        return Verdict("Design zoo", NOT_RUN, "validate zoo not run", "zoo", None)
    s = z["summary"]
    return Verdict(
        "Design zoo",
        MET if s["tracebacks"] == 0 and s["held"] == s["designs"] else MISSED,
        f"{s['held']}/{s['designs']} designs meet every goal, {s['refused']} refused, {s['tracebacks']} "
        "tracebacks",
        "zoo",
        z.get("figure"),
    )


def verdicts(
    metrics: dict, faults: dict | None, figures: dict[str, str], tracking_goal_deg: float
) -> list[Verdict]:
    """The first screen's cards, in the order a reader asks: does it track (within ``tracking_goal_deg``, the
    paper's experimental bound), start, stop safely, learn, scale to an arm, survive the spread of real
    plants, hold across designs."""
    S = metrics.get("scenarios", {})
    return [
        _tracking(S, figures, tracking_goal_deg),
        _startup(S, figures),
        _faults(faults),
        _identification(metrics),
        _arm(metrics),
        _montecarlo(metrics),
        _zoo(metrics),
    ]
