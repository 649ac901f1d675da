"""Host object files compiled once per content: the harness's shared libraries (validate/loop/clib.py) and
the FMUs (derive/targets/fmu.py) build the same generated C, so they share one cache under build/clib,
keyed by the source, the headers it includes and the flags (never the folder it was read from)."""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import threading
from collections.abc import Sequence
from pathlib import Path

from ..resources import BUILD as WORK_BUILD
from .toolchain import HOST_SHARED, STRICT

BUILD = WORK_BUILD / "clib"

_INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.MULTILINE)


def digest(paths: Sequence[Path], extra: str) -> str:
    """16 hex characters of the files' names and bytes (in name order) and ``extra``."""
    h = hashlib.sha256(extra.encode())
    for p in sorted(paths):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cached(out: Path, cmd: list[str]) -> Path:
    """out, built by cmd unless it exists. Safe with several processes building the same file (Dask
    workers, parallel tests, threads): each compiles into its own temporary name, then replaces atomically."""
    if not out.exists():
        tmp = out.with_name(f"{out.name}.{os.getpid()}.{threading.get_ident()}.tmp")
        proc = subprocess.run([*cmd, "-o", str(tmp)], capture_output=True, text=True)
        if proc.returncode != 0:
            tmp.unlink(missing_ok=True)
            raise RuntimeError(f"compile failed: {' '.join(cmd)}\n{proc.stderr}")
        tmp.replace(out)
    return out


def included_headers(src: Path, include_dirs: Sequence[Path]) -> list[Path]:
    """The headers src includes with quotes, transitively, found where gcc looks for them (the including
    file's folder, then include_dirs); conditionals are not evaluated, so this is a superset of what the
    preprocessor reads. Angle-bracket (system) headers are not followed."""
    seen: dict[Path, None] = {}
    todo = [Path(src)]
    while todo:
        f = todo.pop()
        for name in _INCLUDE.findall(f.read_text(errors="replace")):
            for d in (f.parent, *map(Path, include_dirs)):
                h = (d / name).resolve()
                if h.is_file():
                    if h not in seen:
                        seen[h] = None
                        todo.append(h)
                    break
    return sorted(seen)


def compile_object(
    src: Path,
    include_dirs: Sequence[Path],
    flags: Sequence[str] = (),
    base: Sequence[str] = (*STRICT, *HOST_SHARED),
) -> Path:
    """One object file, cached by the source, the headers it includes and the flags (``base``, the strict
    host flags unless a source needs others, then ``flags``): the bundles of two parameter files with the
    same model share triad_model.c's object (its only header is tsa_types.h), whatever their tsa_config.h,
    and an FMU shares the harness's objects of the same bundle."""
    headers = included_headers(Path(src), include_dirs)
    cmd_flags = [*base, *flags]
    tag = digest([Path(src), *headers], " ".join(cmd_flags))  # where the headers live changes no byte
    BUILD.mkdir(parents=True, exist_ok=True)
    includes = [a for d in include_dirs for a in ("-I", str(d))]
    return cached(BUILD / f"{Path(src).stem}-{tag}.o", ["gcc", *cmd_flags, *includes, "-c", str(src)])
