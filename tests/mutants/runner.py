"""Apply each mutant of catalog.py in a scratch copy of the tree and run the tests that must kill it.

``python -m tests.mutants.runner [--quick] [--jobs N] [--only ID,...] [--check]``

Per mutant: the scratch tree (one per job, ``build/mutants/slot-K/tree``, its own ``build/`` caches kept
between mutants) is synced with this tree, the mutant's text replaced (exactly one occurrence, else the run
fails), ``generated/`` regenerated as the Makefile would when ``derive/`` or ``templates/`` changed
(``python -m derive generate --params params/paper_auto.toml --out generated``), then
``pytest -x -q -n 0`` on the mutant's tests. Killed: generation fails, or a test fails or errors; survived:
the tests pass. ``build/mutants/report.md`` and ``report.json`` name the killing test and the seconds.
Exit 1 when a mutant survived or could not be run.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

from .catalog import MUTANTS, QUICK, Mutant

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "build" / "mutants"
# Not copied into a scratch tree: at the top, outputs, environments, version control; anywhere, caches and
# build products (generated/c/build after the bundle's own make).
TOP_SKIP = {".git", ".venv", "build", "report"}
SKIP = {"__pycache__", ".pytest_cache", ".hypothesis", "build"}
SEED_CACHES = ("synthesis", "validate", "clib")  # build/ caches keyed by content: reused, not rebuilt
GENERATE = ["-m", "derive", "generate", "--params", "params/paper_auto.toml", "--out", "generated"]
TIMEOUT_S = 1200


class MutantError(RuntimeError):
    """A mutant that cannot be applied (its text is not in its file exactly once)."""


@dataclass
class Outcome:
    id: str
    area: str
    file: str
    status: str  # killed, survived, error
    killed_by: str
    seconds: float
    tests: list[str]
    why: str


def _ignore(directory: str, names: list[str]) -> set[str]:
    return {n for n in names if n in SKIP or n.startswith(".stamp-") or n.startswith(".tsa-staging")}


def _sync(tree: Path) -> None:
    """Make ``tree`` this tree's copy (files outside the skipped folders), keeping its build/ caches."""
    if tree.exists():
        for child in tree.iterdir():
            if child.name != "build":
                shutil.rmtree(child) if child.is_dir() else child.unlink()
    tree.mkdir(parents=True, exist_ok=True)
    for child in ROOT.iterdir():
        if child.name in TOP_SKIP or child.name in SKIP:
            continue
        if child.is_dir():
            shutil.copytree(child, tree / child.name, ignore=_ignore, symlinks=True)
        else:
            shutil.copy2(child, tree / child.name)


def _seed(tree: Path) -> None:
    """The scratch build/ starts with this tree's content-keyed caches (entries of unmutated sources hit)."""
    for name in SEED_CACHES:
        src, dst = ROOT / "build" / name, tree / "build" / name
        if src.is_dir() and not dst.exists():
            shutil.copytree(src, dst, symlinks=True)


def apply(m: Mutant, tree: Path) -> None:
    """Replace the mutant's text in its file under ``tree``; MutantError unless it occurs exactly once."""
    path = tree / m.file
    text = path.read_text()
    n = text.count(m.old)
    if n != 1:
        raise MutantError(
            f"{m.id}: {m.file}: the text occurs {n} times, expected exactly once: {m.old[:60]!r}"
        )
    path.write_text(text.replace(m.old, m.new))


def _killer(output: str) -> str:
    """The first failing or erroring test of pytest -q output."""
    for pattern in (r"^FAILED (\S+)", r"^ERROR (\S+)"):
        hit = re.search(pattern, output, re.M)
        if hit:
            return hit.group(1)
    return "(pytest failed)"


def run_one(m: Mutant, tree: Path) -> Outcome:
    """Sync, mutate, regenerate when the generator changed, run the mutant's tests."""
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    env.pop("TSA_NO_SKIPS", None)

    def done(status: str, by: str) -> Outcome:
        return Outcome(
            m.id, m.area, m.file, status, by, round(time.perf_counter() - t0, 1), list(m.tests), m.why
        )

    _sync(tree)
    apply(m, tree)
    if m.file.startswith(("derive/", "templates/")):
        gen = subprocess.run(
            [sys.executable, *GENERATE], cwd=tree, env=env, capture_output=True, text=True, timeout=TIMEOUT_S
        )
        if gen.returncode != 0:
            return done(
                "killed", "derive generate: " + (gen.stderr.strip().splitlines() or ["failed"])[-1][:120]
            )
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider", *m.tests],
            cwd=tree,
            env=env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        return done("error", f"timeout after {TIMEOUT_S} s")
    out = proc.stdout + proc.stderr
    if proc.returncode == 0:
        return done("survived", "")
    if proc.returncode == 1:
        return done("killed", _killer(out))
    if proc.returncode == 2 and "during collection" in out:  # the mutant broke an import: the suite fails
        return done("killed", "collection: " + _killer(out))
    return done("error", f"pytest exit {proc.returncode}: " + (out.strip().splitlines() or [""])[-1][:160])


def report(outcomes: list[Outcome], wall: float, jobs: int, out: Path) -> str:
    """build/mutants/report.md (and .json): per mutant status, killer, seconds; the totals."""
    out.mkdir(parents=True, exist_ok=True)
    killed = sum(o.status == "killed" for o in outcomes)
    head = (
        f"{len(outcomes)} mutants: {killed} killed, {sum(o.status == 'survived' for o in outcomes)} "
        f"survived, {sum(o.status == 'error' for o in outcomes)} errors; wall time {wall:.0f} s on {jobs} "
        "job(s)"
    )
    lines = [
        "<!-- Written by `make mutants` (tests/mutants/runner.py): do not edit. -->",
        "# Mutation run",
        "",
        head,
        "",
        "| id | area | file | status | killed by | s | why it matters |",
        "|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        lines.append(
            f"| {o.id} | {o.area} | `{o.file}` | "
            f"{'**' + o.status + '**' if o.status != 'killed' else o.status} | "
            f"{o.killed_by.replace('|', '/')} | {o.seconds:.0f} | {o.why} |"
        )
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "report.json").write_text(
        json.dumps(
            {
                "summary": head,
                "wall_time_s": round(wall, 1),
                "jobs": jobs,
                "mutants": [asdict(o) for o in outcomes],
            },
            indent=1,
        )
        + "\n"
    )
    return head


def check(mutants: list[Mutant]) -> list[str]:
    """Problems of the catalog against this tree: texts not found exactly once, tests that do not exist."""
    problems = []
    for m in mutants:
        try:
            text = (ROOT / m.file).read_text()
        except OSError as err:
            problems.append(f"{m.id}: {m.file}: {err.strerror}")
            continue
        if text.count(m.old) != 1:
            problems.append(
                f"{m.id}: {m.file}: the text occurs {text.count(m.old)} times, expected exactly once"
            )
        if m.old == m.new:
            problems.append(f"{m.id}: the replacement is the text itself")
        for t in m.tests:
            path, _, name = t.partition("::")
            if not (ROOT / path).is_file() or (
                name and f"def {name.split('[')[0]}(" not in (ROOT / path).read_text()
            ):
                problems.append(f"{m.id}: no such test {t}")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.mutants.runner", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the CI subset (catalog.QUICK)")
    ap.add_argument("--only", default="", help="comma-separated mutant ids")
    ap.add_argument("--jobs", type=int, default=2, help="mutants run in parallel (one scratch tree each)")
    ap.add_argument("--check", action="store_true", help="only check that every mutant applies, run nothing")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if m.id in QUICK] if args.quick else list(MUTANTS)
    if args.only:
        wanted = set(args.only.split(","))
        unknown = wanted - {m.id for m in MUTANTS}
        if unknown:
            print(
                f"error: --only = {','.join(sorted(unknown))}: expected ids of tests/mutants/catalog.py",
                file=sys.stderr,
            )
            return 2
        chosen = [m for m in MUTANTS if m.id in wanted]
    problems = check(chosen)
    if problems:
        print("\n".join(f"error: {p}" for p in problems), file=sys.stderr)
        return 1
    if args.check:
        print(f"{len(chosen)} mutants apply")
        return 0
    jobs = max(1, args.jobs)
    slots = [args.out / f"slot-{k}" / "tree" for k in range(jobs)]
    for tree in slots:
        tree.mkdir(parents=True, exist_ok=True)
        _seed(tree)
    free = list(slots)
    import threading

    lock = threading.Lock()

    def work(m: Mutant) -> Outcome:
        with lock:
            tree = free.pop()
        try:
            o = run_one(m, tree)
        except (OSError, MutantError, subprocess.SubprocessError) as err:  # this mutant not run: a failure
            o = Outcome(
                m.id, m.area, m.file, "error", f"{type(err).__name__}: {err}"[:160], 0.0, list(m.tests), m.why
            )
        finally:
            with lock:
                free.append(tree)
        print(f"{o.id:<28} {o.status:<8} {o.seconds:6.0f} s  {o.killed_by}", flush=True)
        return o

    t0 = time.perf_counter()
    with ThreadPoolExecutor(jobs) as pool:
        outcomes = list(pool.map(work, chosen))
    where = args.out / "quick" if args.quick else args.out  # the quick run leaves the full run's report
    head = report(outcomes, time.perf_counter() - t0, jobs, where)
    print(head)
    print(f"wrote {where / 'report.md'}")
    return 0 if all(o.status == "killed" for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
