"""The golden check of the committed ``generated/``: regenerate into a scratch folder and compare
every file, naming each difference with a unified diff and the command that updates it.

``python -m derive check-generated`` (``make check-generated``, part of ``make test``).
"""

from __future__ import annotations

import difflib
import shutil
from pathlib import Path

from .targets.registry import build_products

IGNORED_PREFIXES = (".stamp-",)
# Build products are not generated output: running the bundle's own ``make`` (or CMake) inside
# generated/c must not make the tree stale. Ignored: anything under a folder a target names in its
# ``build_products`` (the bundle Makefile's default BUILD, ``build``), a file so named and, wherever
# they are (BUILD=dir inside the tree), objects, archives and dependency files.
IGNORED_DIRS = tuple(sorted(build_products()))
IGNORED_SUFFIXES = (".o", ".a", ".d")
UPDATE_COMMAND = "make generate errata"
DIFF_LINES = 40


def ignored(rel: Path) -> bool:
    """True for a path (relative to the compared root) that the check does not compare."""
    return (
        rel.name.startswith(IGNORED_PREFIXES)
        or rel.suffix in IGNORED_SUFFIXES
        or any(part in IGNORED_DIRS for part in rel.parts)
    )


def _files(root: Path) -> set[str]:
    return {
        str(f.relative_to(root)) for f in root.rglob("*") if f.is_file() and not ignored(f.relative_to(root))
    }


def compare(golden: Path, fresh: Path) -> list[str]:
    """Human-readable differences between ``golden`` and ``fresh``: [] when they are byte-identical."""
    problems: list[str] = []
    old, new = _files(golden), _files(fresh)
    for name in sorted(old - new):
        problems.append(f"{golden / name}: committed but no longer generated")
    for name in sorted(new - old):
        problems.append(f"{golden / name}: generated but not committed")
    for name in sorted(old & new):
        a, b = (golden / name).read_bytes(), (fresh / name).read_bytes()
        if a == b:
            continue
        try:
            diff = list(
                difflib.unified_diff(
                    a.decode().splitlines(),
                    b.decode().splitlines(),
                    f"{golden / name} (committed)",
                    f"{name} (fresh)",
                    lineterm="",
                    n=1,
                )
            )
        except UnicodeDecodeError:
            diff = ["(binary files differ)"]
        more = f"\n... {len(diff) - DIFF_LINES} more diff lines" if len(diff) > DIFF_LINES else ""
        problems.append(f"{golden / name} differs:\n" + "\n".join(diff[:DIFF_LINES]) + more)
    return problems


def check(params: Path, golden: Path, scratch: Path) -> list[str]:
    """Regenerate ``params`` (and the errata) into ``scratch`` and compare with ``golden``."""
    from .errata import write as write_errata
    from .generate import generate
    from .params import load

    shutil.rmtree(scratch, ignore_errors=True)
    generate(load(params), scratch)
    write_errata(scratch)
    return compare(golden, scratch)
