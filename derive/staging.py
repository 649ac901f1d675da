"""Output folders written all at once: checked before any slow work, staged beside, moved into place.

An output is rendered into a staging folder next to it (``.tsa-staging-XXXXXXXX``, which .gitignore
covers) and its folders replace the old ones only once every file is written. The staging folder is
removed whatever happens: an exception, Ctrl-C (SIGINT), or SIGTERM (turned into SystemExit while a
stage runs, in the main thread), so an interrupted run leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

STAGING_PREFIX = ".tsa-staging-"


def write_text_atomic(path: Path, text: str) -> Path:
    """path with text, written into a file of this process's own beside it and renamed into place: a reader
    (another worker, a parallel test) sees the old file or the new one, never half of it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")  # a thread's own too
    tmp.write_text(text)
    tmp.replace(path)
    return path


class OutputError(ValueError):
    """An output path the toolchain cannot write: one line naming the option, the path and the reason."""


def _nearest_existing(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_output(out: Path | str, option: str = "--out", kind: str = "folder") -> None:
    """OutputError unless ``out`` can be written as a ``kind`` ("folder" or "file"): not the other kind
    already, below a folder (not a file), in a place where this process can create files."""
    out = Path(out)
    if kind == "folder" and out.exists() and not out.is_dir():
        raise OutputError(f"{option} = {str(out)!r}: expected a folder, found a file")
    if kind == "file" and out.is_dir():
        raise OutputError(f"{option} = {str(out)!r}: expected a file, found a folder")
    base = _nearest_existing(out if kind == "folder" else out.parent)
    if not base.is_dir():
        raise OutputError(f"{option} = {str(out)!r}: {str(base)!r} is a file, not a folder")
    try:
        probe = tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=str(base))
    except OSError as err:
        raise OutputError(
            f"{option} = {str(out)!r}: cannot write in {str(base)!r} ({err.strerror})"
        ) from None
    os.rmdir(probe)


@contextlib.contextmanager
def _sigterm_as_exit() -> Iterator[None]:
    """SIGTERM raises SystemExit(143) in the main thread for the block's duration (so ``finally`` runs)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _exit(signum: int, frame: object) -> None:  # noqa: ARG001 -- the signal handler's signature
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, _exit)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def staged(out: Path | str) -> Iterator[Path]:
    """A fresh staging folder beside ``out`` (created with its parents), removed on leaving the block."""
    out = Path(out)
    check_output(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=str(out.parent)))
    try:
        with _sigterm_as_exit():
            yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def move_into(staging: Path, out: Path, names: list[str] | None = None) -> list[Path]:
    """Move ``names`` (every child of ``staging`` where None) into ``out``, each replacing its old
    namesake only once it is complete (the old one is moved aside into the staging folder first);
    other entries of ``out`` are left alone. Returns the paths written, files and folders' files."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name in sorted(c.name for c in staging.iterdir()) if names is None else names:
        source, target = staging / name, out / name
        if target.is_dir() and source.is_dir():
            aside = staging / f".old-{name}"
            target.rename(aside)
            source.rename(target)
            shutil.rmtree(aside)
        else:
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists() and source.is_dir():
                target.unlink()
            source.replace(target)
        written.extend(sorted(target.rglob("*")) if target.is_dir() else [target])
    return written
