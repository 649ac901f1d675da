"""Benchmark: a cold `make` on a fresh clone, then `make test` in it, measured (a report, not a test).

The clone is of the committed HEAD (build/make-times/clone, removed first), so nothing of this checkout's
build/ is reused: every synthesis, bundle and compiled library is made anew. With --venv the clone links
that virtual environment instead of creating its own (its install step is then not part of the time, and
the clone is put first on PYTHONPATH, since the linked environment's editable install names another
checkout). Wall and CPU time (user + system of every child) of each command go into bench/results.json
under "make_times", with the load average and the suite's slowest tests, and bench/results.md is written
again from it (bench/run.py's page).

    python bench/make_times.py --venv .venv
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOALS_MIN = {"make": 5.0, "make_test": 7.0}  # issue 33: cold make on a fresh clone, make test


def _timed(cmd: list[str], cwd: Path, env: dict, log: Path) -> dict:
    """Wall and CPU seconds of cmd (its children's user + system time), its exit code; output into log."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with log.open("w") as f:
        rc = subprocess.run(cmd, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {
        "command": " ".join(cmd),
        "wall_s": round(wall, 1),
        "cpu_s": round(cpu, 1),
        "exit": rc,
        "load_average_after": [round(v, 2) for v in os.getloadavg()],
    }


def slowest(log_text: str, n: int = 15) -> list[dict]:
    """pytest's --durations rows of a log: [{seconds, phase, test}], slowest first."""
    rows = re.findall(r"^(\d+\.\d+)s (setup|call|teardown)\s+(\S+)$", log_text, re.M)
    return [{"seconds": float(s), "phase": ph, "test": t} for s, ph, t in rows][:n]


def measure(venv: Path | None) -> dict:
    work = ROOT / "build" / "make-times"
    clone = work / "clone"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=clone, capture_output=True, text=True, check=True
    ).stdout.strip()
    env = dict(os.environ)
    make = ["make", "--no-print-directory"]
    if venv is not None:
        (clone / ".venv").symlink_to(Path(venv).resolve())
        env["PYTHONPATH"] = str(clone)
        # The linked environment is installed already: its stamp must not look older than the clone's
        # pyproject.toml, or a nested `make generate` (the suite's quick benchmark) would install again.
        os.utime(clone / "pyproject.toml", (0, 0))
        make += ["-o", ".venv/.installed"]
    load_before = [round(v, 2) for v in os.getloadavg()]
    main = _timed(make, clone, env, work / "make.log")
    test = _timed([*make, "test"], clone, {**env, "PYTEST_ADDOPTS": "--durations=40"}, work / "make-test.log")
    return {
        "date": datetime.date.today().isoformat(),
        "commit": commit,
        "cores": os.cpu_count(),
        "venv": "linked (not timed)" if venv is not None else "created by make (timed)",
        "load_average_before": load_before,
        "make": main,
        "make_test": test,
        "slowest_tests": slowest((work / "make-test.log").read_text()),
        "goals_min": GOALS_MIN,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--venv", default=None, help="link this virtual environment into the clone instead of creating one"
    )
    ap.add_argument("--out", default=str(ROOT / "bench"))
    args = ap.parse_args()
    m = measure(Path(args.venv) if args.venv else None)
    sys.path.insert(0, str(ROOT))
    from bench.run import markdown

    out = Path(args.out)
    path = out / "results.json"
    r = json.loads(path.read_text())
    r["make_times"] = m
    path.write_text(json.dumps(r, indent=2) + "\n")
    (out / "results.md").write_text(markdown(r))
    for key in ("make", "make_test"):
        print(
            f"{m[key]['command']}: {m[key]['wall_s'] / 60:.1f} min wall, {m[key]['cpu_s'] / 60:.1f} min CPU, "
            f"exit {m[key]['exit']}"
        )
    print(f"wrote {path} and {out / 'results.md'}")


if __name__ == "__main__":
    main()
