"""Benchmark: `make generate` wall time, cold and warm (a report, not a test).

cold: the output folder's stamp and the derive package's bytecode caches are
removed, so Python re-imports and re-derives everything; with --from-scratch also
the derived functions' and the synthesis's caches (build/functions, build/synthesis:
moved aside and put back after), so a file with gains = "auto" is synthesized again,
as on a fresh clone. warm: nothing changed, so `make generate` must be a no-op.
Prints medians over --runs runs.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import statistics
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
    return time.perf_counter() - t0


CACHES = ("functions", "synthesis")  # under build/: what a from-scratch run must not find


@contextlib.contextmanager
def caches_aside(build: Path) -> Iterator[None]:
    """The derived functions' and the synthesis's caches moved out of the way, and put back afterwards
    (what the runs wrote into their places is dropped)."""
    aside = Path(tempfile.mkdtemp(prefix="caches-aside-", dir=build))
    try:
        for name in CACHES:
            if (build / name).exists():
                (build / name).rename(aside / name)
        yield
    finally:
        for name in CACHES:
            shutil.rmtree(build / name, ignore_errors=True)
            if (aside / name).exists():
                (aside / name).rename(build / name)
        shutil.rmtree(aside, ignore_errors=True)


def measure(runs: int, params: str = "params/paper.toml", from_scratch: bool = False) -> tuple[float, float]:
    """Median cold and warm `make generate` wall times (s) over ``runs`` runs; from_scratch: with the
    function and synthesis caches emptied before each cold run."""
    build = ROOT / "build"
    out = build / ("bench-generate-scratch" if from_scratch else "bench-generate")
    make = ["make", "--no-print-directory", "generate", f"PARAMS={params}", f"OUT={out}"]
    cold, warm = [], []
    build.mkdir(exist_ok=True)
    with caches_aside(build) if from_scratch else contextlib.nullcontext():
        for _ in range(runs):
            for stamp in out.glob(".stamp-*"):
                stamp.unlink()
            for cache in (ROOT / "derive").rglob("__pycache__"):
                shutil.rmtree(cache)
            for name in CACHES if from_scratch else ():
                shutil.rmtree(build / name, ignore_errors=True)
            cold.append(_run(make))
            warm.append(_run(make))
    return statistics.median(cold), statistics.median(warm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--params", default="params/paper.toml")
    ap.add_argument("--from-scratch", action="store_true", help="empty build/functions, build/synthesis too")
    args = ap.parse_args()
    cold, warm = measure(args.runs, args.params, args.from_scratch)
    kind = "from scratch" if args.from_scratch else "cold"
    print(f"make generate ({args.params}), median of {args.runs}: {kind} {cold:.2f} s, warm {warm:.3f} s")


if __name__ == "__main__":
    main()
