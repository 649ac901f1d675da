"""python -m validate.prove [--params FILE] [--out DIR] [--variants V,V,...] [--drivers in-range,nonfinite]

Every variant by default; prints one verdict per (variant, driver), writes DIR/report.md and exits 1 when a
run has an alarm, an unknown property or an error (2 for bad arguments)."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from derive.params import ParamsError, load

from .ranges import input_ranges
from .report import markdown, verdict
from .run import ALL, DRIVERS, Variant, prove


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m validate.prove", description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, default=Path("params/paper_auto.toml"))
    ap.add_argument("--out", type=Path, default=Path("build/prove"))
    ap.add_argument("--variants", default="", help="comma-separated PRECISION-MODE-FEATURE (default: all 12)")
    ap.add_argument("--drivers", default=",".join(DRIVERS))
    args = ap.parse_args(argv)
    try:
        variants = [Variant.parse(v) for v in args.variants.split(",")] if args.variants else list(ALL)
        drivers = args.drivers.split(",")
        bad = [d for d in drivers if d not in DRIVERS]
        if bad:
            raise ValueError(f"driver {bad[0]!r}: want one of {DRIVERS}")
        p = load(args.params)
    except (ValueError, ParamsError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if shutil.which("frama-c") is None:
        print("error: frama-c not found (make deps installs frama-c-base)", file=sys.stderr)
        return 2
    rows = []
    for v in variants:
        for d in drivers:
            res = prove(args.params, v, d == "nonfinite", args.out)
            rows.append((v, d, res))
            print(verdict(v, d, res), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.md").write_text(markdown(str(args.params), rows, input_ranges(p)))
    print(f"wrote {args.out / 'report.md'}")
    return 0 if all(r.proven for _, _, r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
