"""Benchmark: `make generate` wall time, cold and warm (a report, not a test).

cold: the output folder's stamp and the derive package's bytecode caches are
removed, so Python re-imports and re-derives everything; warm: nothing changed,
so `make generate` must be a no-op. Prints medians over --runs runs.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
    return time.perf_counter() - t0


def measure(runs: int, params: str = "params/paper.toml") -> tuple[float, float]:
    """Median cold and warm `make generate` wall times (s) over ``runs`` runs."""
    out = ROOT / "build" / "bench-generate"
    make = ["make", "--no-print-directory", "generate", f"PARAMS={params}", f"OUT={out}"]
    cold, warm = [], []
    for _ in range(runs):
        for stamp in out.glob(".stamp-*"):
            stamp.unlink()
        for cache in (ROOT / "derive").rglob("__pycache__"):
            shutil.rmtree(cache)
        cold.append(_run(make))
        warm.append(_run(make))
    return statistics.median(cold), statistics.median(warm)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--params", default="params/paper.toml")
    args = ap.parse_args()
    cold, warm = measure(args.runs, args.params)
    print(f"make generate ({args.params}), median of {args.runs}: cold {cold:.2f} s, warm {warm:.3f} s")


if __name__ == "__main__":
    main()
