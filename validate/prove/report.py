"""build/prove/report.md and the one-line verdicts."""

from __future__ import annotations

from .eva import EvaResult
from .run import Variant

# Why the analysis needs what it is given (the report says it; issue 30: annotations and options only for
# the analysis' imprecision, never an assumption on an input).
NOTES = (
    "`-eva-precision 1`: EVA's cheapest preset that proves the plain step; each run takes seconds.",
    "`-eva-widening-delay 6`: the joint-angle estimator's ring index takes the values 0..4 one loop turn at "
    "a time; widened earlier it is [0, 65535] for one turn and the alarms raised on that intermediate state "
    "remain although the fixpoint is {0, ..., 4}.",
    "The NaN/inf driver runs with `-warn-special-float none`: a non-finite float is one of the inputs, not "
    "an alarm; every other run-time error (memory, uninitialized reads, integer overflow, float-to-int "
    "conversion) is still an alarm there.",
    "No `assume`, no `assert` and no other annotation in the bundle or the drivers.",
)


def verdict(variant: Variant, driver: str, res: EvaResult) -> str:
    """One line: proven / N alarms, properties, time."""
    if not res.ok:
        state = f"ERROR ({res.error or 'no summary'})"
    elif res.proven:
        state = "proven"
    else:
        state = f"{res.alarms} alarm{'s' if res.alarms != 1 else ''}"
    return (
        f"prove {variant.name:28s} {driver:9s} {state:14s} properties {res.valid} valid, {res.unknown} "
        f"unknown, {res.invalid} invalid; {res.seconds:.1f} s"
    )


def markdown(
    params: str, rows: list[tuple[Variant, str, EvaResult]], ranges: dict[str, tuple[float, float]]
) -> str:
    """The report: the ranges, one row per (variant, driver), every alarm where it is, the notes."""
    out = [
        "# make prove: Frama-C EVA on the controller bundle",
        "",
        f"Parameters: `{params}`. A driver (templates/prove/driver.c.jinja) runs `tsa_controller_init`, then "
        "an unbounded `while (1)` of `tsa_controller_step` with fresh inputs each period, the joint-angle "
        "estimator (its output possibly fed to the step), `set_f_min` and `set_torque_offset` between steps.",
        "",
        "| input | from | to |",
        "|---|---|---|",
    ]
    out += [f"| `{k}` | {lo:.6g} | {hi:.6g} |" for k, (lo, hi) in ranges.items()]
    out += [
        "",
        "| variant | driver | verdict | alarms by kind | properties valid | unknown | time (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for v, drv, r in rows:
        kinds = ", ".join(f"{n} {k}" for k, n in r.kinds.items()) or "–"
        state = "proven" if r.proven else (f"ERROR: {r.error}" if not r.ok else f"{r.alarms} alarms")
        out.append(f"| {v.name} | {drv} | {state} | {kinds} | {r.valid} | {r.unknown} | {r.seconds:.1f} |")
    alarmed = [(v, drv, r) for v, drv, r in rows if r.where]
    if alarmed:
        out += ["", "## Alarms", ""]
        for v, drv, r in alarmed:
            out.append(f"- {v.name}, {drv}:")
            out += [f"  - `{f}:{line}`: {text}" for f, line, text in r.where]
    out += ["", "## Options and why", ""] + [f"- {n}" for n in NOTES]
    return "\n".join(out) + "\n"
