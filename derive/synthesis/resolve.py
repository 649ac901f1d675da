"""Turn a parameter file with ``control.gains = "auto"`` into one with numbers.

The synthesized gains are a pure function of the file's content and the synthesis code,
so they are cached under ``build/synthesis/`` by the hash of both (derive.cache_key: the file's content
less its name, and every module of derive/ and template, since the gains depend on the whole model): a
second generation of the same file, or of a renamed copy, reuses them (bit for bit the same numbers)
instead of searching again. A refusal is as deterministic as a success and costs more (every fallback is
searched before it), so it is cached too: the same file is refused again at once, with the same line. One
process synthesizes a key at a time (an advisory lock per key: the suite's workers, a zoo's Dask workers and
``make -j`` that want the same gains wait for the first instead of searching twice).
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator, Mapping
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca

from ..cache_key import cache_key
from ..params import Gains, Params
from ..params.sections import FAULT_CHECK_ONLY
from ..resources import BUILD
from ..staging import write_text_atomic

if TYPE_CHECKING:
    from .loop_types import AutoGains

CACHE = BUILD / "synthesis"


def _key(p: Params) -> str:
    """The file's content without its ``name`` and the [limits] keys of FAULT_CHECK_ONLY: the gains are of
    the hardware and the control settings, so a copy under another name (``tune``'s auto document, the
    harness's ``*_auto`` twins, a test's variant) or with other fault thresholds (the noisy-sensor
    scenarios' variants) finds the gains its original's synthesis cached instead of searching again."""
    doc = {k: v for k, v in p.raw.items() if k != "name"}
    if isinstance(doc.get("limits"), dict):
        doc["limits"] = {k: v for k, v in doc["limits"].items() if k not in FAULT_CHECK_ONLY}
    return cache_key(json.dumps(doc, sort_keys=True, default=str))


def _cached(cache: Path, p: Params, key: str) -> Path | None:
    """The cache entry of p's key, under whichever file's name it was written first."""
    own = cache / f"{p.name}-{key}.json"
    return own if own.exists() else next(iter(sorted(cache.glob(f"*-{key}.json"))), None)


def with_gains(p: Params, kps: float, kw: float, windup: Gains, tracking: Gains) -> Params:
    return replace(p, control=replace(p.control, kps=kps, kw=kw, windup=windup, tracking=tracking))


@contextlib.contextmanager
def _exclusive(lock: Path) -> Iterator[None]:
    """Hold an advisory lock on ``lock`` (POSIX flock; none where fcntl is missing): one synthesis per key."""
    try:
        import fcntl
    except ImportError:  # not POSIX: concurrent searches only cost time
        yield
        return
    lock.parent.mkdir(parents=True, exist_ok=True)
    with lock.open("a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _write(path: Path, doc: dict) -> None:
    write_text_atomic(path, json.dumps(doc, indent=1))


def resolve(
    p: Params,
    functions: Mapping[str, ca.Function] | None = None,
    cache: Path | None = CACHE,
    progress: Callable[[], None] | None = None,
) -> Params:
    """p with every gain a number: unchanged for ``gains = "manual"``; for ``"auto"`` the
    gains of derive.synthesis.tuning.synthesize (functions: the model's CasADi functions by
    name; built from p when None). Raises SynthesisError when no gain set holds the loop."""
    if p.control.gains != "auto":
        return p
    if cache is None:
        return _with_entry(p, _synthesize(p, functions, progress))
    key = _key(p)
    with _exclusive(cache / f"{key}.lock"):
        hit = _cached(cache, p, key)
        if hit is not None:
            d = json.loads(hit.read_text())
        else:
            try:
                d = _synthesize(p, functions, progress)
            except SynthesisError as err:
                _write(cache / f"{p.name}-{key}.json", {"refused": err.reason})
                raise
            _write(cache / f"{p.name}-{key}.json", d)
    if "refused" in d:
        raise SynthesisError(p.source or p.name, None, d["refused"])
    return _with_entry(p, d)


def _with_entry(p: Params, d: dict) -> Params:
    return with_gains(p, d["kps"], d["kw"], Gains(**d["windup"]), Gains(**d["tracking"]))


def _synthesize(
    p: Params, functions: Mapping[str, ca.Function] | None, progress: Callable[[], None] | None
) -> dict:
    """The search (derive.synthesis.tuning) as a cache entry; SynthesisError when nothing holds."""
    from .tuning import NoOperatingPoint, synthesize

    if functions is None:
        from ..functions import build_functions

        functions = {s.name: s.function for s in build_functions(p)}
    try:
        auto = synthesize(p, functions, progress=progress)
    except NoOperatingPoint as err:
        raise SynthesisError(p.source or p.name, None, str(err)) from None
    if not auto.robust_radius < 1:
        raise SynthesisError(p.source or p.name, auto)
    return {
        "kps": auto.kps,
        "kw": auto.kw,
        "windup": vars(auto.windup),
        "tracking": vars(auto.tracking),
        "omega": auto.omega,
        "robust_radius": auto.robust_radius,
        "searched": auto.searched,
        "windup_ratio": auto.windup_ratio,
        "motor_damping": auto.motor_damping,
        "c1_damping": auto.c1_damping,
        "noise_margin": auto.noise_margin,
        "drive_noise_gain": auto.drive_noise_gain,
    }


class SynthesisError(RuntimeError):
    """No gain set within the criteria holds the loop: the one-line message says how close it got."""

    def __init__(self, source: str, auto: AutoGains | None, reason: str = "") -> None:
        self.auto = auto
        self.reason = reason or (
            auto.limit if auto is not None else ""
        )  # the part in parentheses: of the file's content
        super().__init__(f'{source}: control.gains = "auto": no stable gain set found ({self.reason})')

    def __reduce__(self) -> tuple:
        """Picklable as its message (a worker process's refusal reaches the parent as this error)."""
        return (_synthesis_error_from_message, (str(self),))


def _synthesis_error_from_message(message: str) -> SynthesisError:
    err = SynthesisError.__new__(SynthesisError)
    RuntimeError.__init__(err, message)
    err.auto = None
    err.reason = message.split("no stable gain set found (", 1)[-1].removesuffix(
        ")"
    )  # only the message's own
    return err
