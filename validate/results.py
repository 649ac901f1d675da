"""The measured figures the README and docs/ quote, tied to committed results files.

Consumes the studies' outputs (zoo.json, montecarlo.json, ...) and the committed results files; produces
``results/NAME.json`` and the docs' marked numbers, rewritten from them.

A quoted figure is marked with an HTML comment naming where its value lives, just before the number:
``<!--@zoo.summary.generated-->14``. ``zoo`` is ``results/zoo.json`` (or an alias below, for results
files committed elsewhere); ``summary.generated`` is the path inside it (list items by index). A key may
be a ratio ``A/B`` or a scaled value ``A*1000``. In a table row, a marker at the start of a cell
(``| <!--@KEY-->…``) ties every number from there to the end of the row to the list at KEY, in order.
A number is written with the precision, grouping, sign and exponent style it has in the text, so
``python -m validate.results sync`` rewrites every marked number from its results file and
``tests/test_docs.py`` checks that the rewrite changes nothing.

Each results file says where its figures came from: ``"source": {"command", "date", "commit", ...}`` at
its top or on any sub-object (the nearest one above a value is that value's provenance).

  python -m validate.results record zoo DIR/zoo.json --command "python -m validate zoo --samples 20 --seed 1"
  python -m validate.results record montecarlo DIR/montecarlo.json --command "..."
  python -m validate.results sync          # rewrite the docs' marked numbers from results/
  python -m validate.results check         # exit 1 when sync would change a page
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
ALIASES = {
    "bench": ROOT / "bench" / "results.json",
    "stability": ROOT / "generated" / "stability.json",
    "footprint": ROOT / "firmware" / "footprint.json",
}
MARKER = re.compile(r"<!--@([^\s>]+?)-->")
NUMBER = re.compile(r"(?<![\w.])\+?\d+(?:,\d{3})*(?:\.\d+)?(?:e[-+]?\d+)?(?![\w])")
SKIP = re.compile(r"`[^`]*`|<!--.*?-->|\]\([^)]*\)")  # inline code, comments, link targets


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def load(name: str) -> dict:
    path = ALIASES.get(name, RESULTS / f"{name}.json")
    if not path.exists():
        raise KeyError(f"no results file for {name!r} ({path.relative_to(ROOT)})")
    return json.loads(path.read_text())


def _path(key: str):
    name, _, rest = key.partition(".")
    node = load(name)
    for part in rest.split(".") if rest else []:
        if isinstance(node, list):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(f"{key}: no {part!r} in {name}")
    return node


def lookup(key: str):
    """The value a marker names: KEY, KEY/KEY or KEY*FACTOR."""
    if "/" in key:
        a, b = key.split("/", 1)
        return lookup(a) / lookup(b)
    if "*" in key:
        a, k = key.split("*", 1)
        v = lookup(a)
        return [x * float(k) for x in v] if isinstance(v, list) else v * float(k)
    return _path(key)


def fmt(value: float, written: str) -> str:
    """``value`` in the style of ``written``: its decimals, thousands commas, sign and exponent."""
    body = written.lstrip("+")
    mantissa, e, exponent = body.partition("e")
    decimals = len(mantissa.partition(".")[2])
    if e:
        out = f"{value:.{decimals}e}"
        m, _, x = out.partition("e")
        sign, digits = ("-" if x.startswith("-") else "+" if exponent.startswith("+") else ""), x.lstrip("+-")
        out = f"{m}e{sign}{digits.lstrip('0').rjust(len(exponent.lstrip('+-')), '0') or '0'}"
    else:
        out = f"{value:,.{decimals}f}" if "," in mantissa else f"{value:.{decimals}f}"
    if written.startswith("+") and value >= 0:
        out = "+" + out
    return out


def numbers(line: str, start: int = 0, stop: int | None = None) -> list[re.Match]:
    """The numbers of ``line[start:stop]`` outside inline code, comments and link targets."""
    stop = len(line) if stop is None else stop
    blanked = SKIP.sub(lambda m: " " * len(m.group(0)), line)
    return [m for m in NUMBER.finditer(blanked, start, stop)]


def ties(text: str):
    """(line number, key, [number matches]) for every marker outside fenced code: one number, or a row's
    to its end."""
    fenced = False
    for i, line in enumerate(text.splitlines(keepends=True)):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        marks = [] if fenced else list(MARKER.finditer(line))
        for j, m in enumerate(marks):
            row = line.lstrip().startswith("|") and line[: m.start()].rstrip(" ").endswith("|")
            stop = marks[j + 1].start() if j + 1 < len(marks) else None
            found = numbers(line, m.end(), stop)
            yield i, m.group(1), (found if row else found[:1]), row


def rewrite(text: str, where: str = "") -> str:
    """``text`` with every marked number written from its results file."""
    lines = text.splitlines(keepends=True)
    edits: dict[int, list] = {}
    for i, key, found, row in ties(text):
        value = lookup(key)
        values = value if isinstance(value, list) else [value]
        if not row and isinstance(value, list):
            raise ValueError(f"{where}:{i + 1}: {key} is a list; mark it at the start of a table cell")
        if len(found) != len(values):
            raise ValueError(
                f"{where}:{i + 1}: {key} has {len(values)} values, the text {len(found)} numbers"
            )
        edits.setdefault(i, []).extend(
            (m.start(), m.end(), fmt(float(v), m.group(0))) for m, v in zip(found, values, strict=True)
        )
    for i, spans in edits.items():
        line = lines[i]
        for a, b, new in sorted(spans, reverse=True):
            line = line[:a] + new + line[b:]
        lines[i] = line
    return "".join(lines)


def sync(write: bool = True) -> list[Path]:
    """Rewrite every page's marked numbers; the pages that changed (or would)."""
    changed = []
    for page in pages():
        old = page.read_text()
        new = rewrite(old, str(page.relative_to(ROOT)))
        if new != old:
            changed.append(page)
            if write:
                page.write_text(new)
    return changed


# Measured-looking numbers: a unit of time, angle, ratio, length, count of instructions or a percentage;
# a number after a bound or "goal" is an input (a goal, a tolerance), not a measurement.
UNIT = re.compile(r"\s?(?:°|×(?!\s?\d))|\s(?:s|ms|µs|min|mm|rad|instructions|KiB|%)(?![\w])")
BOUND = re.compile(r"(?:goal(?: of)?|[≤≥<>±])\s*$")


def blocks(text: str):
    """(first line, block text, measured) per blank-line separated block: "measured" when it says
    "measured"; a table inherits its preceding block's."""
    out, start, buf, prev = [], 0, [], False
    for i, line in enumerate(text.splitlines() + [""]):
        if line.strip():
            if not buf:
                start = i
            buf.append(line)
            continue
        if buf:
            block = "\n".join(buf)
            measured = bool(re.search(r"\bmeasured\b", block, re.I)) or (
                block.lstrip().startswith("|") and prev
            )
            out.append((start, block, measured))
            prev, buf = measured, []
    return out


def unmarked(text: str, allowed: tuple[str, ...] = ()) -> list[str]:
    """Measured-looking numbers of the measured blocks that no marker ties, no bound precedes and no
    phrase of ``allowed`` (an input as the text states it, e.g. ``"20 mm tip circle"``) covers. In a
    table every number counts but the header's."""
    found = []
    for start, block, measured in blocks(text):
        if (
            not measured
            or "bench:begin" in block
            or "keys:begin" in block
            or block.lstrip().startswith("```")
        ):
            continue
        tied = {(i, m.start()) for i, _, ms, _ in ties(block) for m in ms}
        lines = block.splitlines()
        for i, line in enumerate(lines):
            table = line.lstrip().startswith("|")
            if table and (
                set(line.strip()) <= set("|-: ") or i == 0 or not lines[i - 1].lstrip().startswith("|")
            ):
                continue  # a table's header or rule
            covered = [
                (s.start(), s.end()) for phrase in allowed for s in re.finditer(re.escape(phrase), line)
            ]
            for m in numbers(line):
                if (
                    (i, m.start()) in tied
                    or BOUND.search(line[: m.start()])
                    or (not table and not UNIT.match(line, m.end()))
                ):
                    continue
                if any(a <= m.start() and m.end() <= b for a, b in covered):
                    continue
                found.append(f"line {start + i + 1}: {m.group(0)} in {line.strip()[:100]!r}")
    return found


def git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _zoo(doc: dict) -> dict:
    s = doc["summary"]
    return {
        "samples": doc["samples"],
        "seed": doc["seed"],
        "wall_time_s": doc.get("wall_time_s"),
        "summary": {
            k: s.get(k)
            for k in (
                "designs",
                "generated",
                "held",
                "missed_goals",
                "refused",
                "tracebacks",
                "worst_tracking_deg",
                "worst_chirp_roll_deg",
            )
        },
    }


def _montecarlo(doc: dict) -> dict:
    return {
        "samples": doc["samples"],
        "seed": doc["seed"],
        "scenario": doc["scenario"],
        "results": {
            c: {"p_fault": r["p_fault"], "quantiles_deg": r["quantiles_deg"]}
            for c, r in doc["results"].items()
        },
    }


RECORDERS = {"zoo": _zoo, "montecarlo": _montecarlo}


def record(study: str, output: Path, command: str, name: str | None = None) -> Path:
    """results/NAME.json from a study's output document: the figures the docs quote, and their source.
    Keys the extractor does not produce (figures recorded from an earlier run) are kept."""
    doc = json.loads(Path(output).read_text())
    path = RESULTS / f"{name or study}.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    fresh = RECORDERS[study](doc)
    source = {
        "command": command,
        "date": datetime.date.today().isoformat(),
        "commit": git_commit(),
        "from": str(output),
    }
    kept = [k for k in old if k not in fresh and k != "source"]
    for k in kept:  # a kept figure keeps its provenance
        if isinstance(old[k], dict):
            old[k].setdefault("source", old.get("source"))
    if [k for k in kept if not isinstance(old[k], dict)]:
        source["kept"] = {
            "keys": [k for k in kept if not isinstance(old[k], dict)],
            "source": old.get("source"),
        }
    new = {"source": source, **{k: v for k, v in old.items() if k != "source"}, **fresh}
    RESULTS.mkdir(exist_ok=True)
    path.write_text(json.dumps(new, indent=2, ensure_ascii=False) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m validate.results", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="write results/STUDY.json from a study's output")
    r.add_argument("study", choices=sorted(RECORDERS))
    r.add_argument("output", type=Path)
    r.add_argument("--command", required=True, help="the command that produced OUTPUT, as run")
    r.add_argument("--name", help="results file name (default: the study's)")
    sub.add_parser("sync", help="rewrite the docs' marked numbers from their results files")
    sub.add_parser("check", help="exit 1 when sync would change a page")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        print(
            f"wrote {record(args.study, args.output, args.command, args.name).relative_to(ROOT)}; now "
            "`python -m validate.results sync`"
        )
        return 0
    changed = sync(write=args.cmd == "sync")
    for page in changed:
        print(f"{'rewrote' if args.cmd == 'sync' else 'stale'}: {page.relative_to(ROOT)}")
    return 1 if changed and args.cmd == "check" else 0


if __name__ == "__main__":
    sys.exit(main())
