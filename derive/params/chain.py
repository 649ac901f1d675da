"""Chain parameter files (multi-segment arm, Section V-F, Fig. 27): a list of single-joint
files, base to tip, and the spacing between consecutive segments.

    name = "arm3"
    [chain]
    segments = ["paper.toml", "mass_plus100.toml", "paper.toml"]   # relative to this file
    spacing = [0.06, 0.06]   # m: follower centroid k to base centroid k+1, along follower k's z
    primary_rate = 200       # Hz (optional, default 200): the primary controller's rate, a whole
                             # fraction of the segments' common control.rate

Segment k's ``[follower]`` is the whole rigid body between joint k and joint k+1. Every
failure is a :class:`ParamsError` naming the key, the value and what was expected.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .schema import MAX_MAGNITUDE
from .toml_io import load
from .types import Params, ParamsError

MAX_SEGMENTS = 16
DEFAULT_PRIMARY_RATE = 200.0  # Hz: the primary's rate on the proposed bus (issue 33), below the segments'
_CHAIN_KEYS = {"segments", "spacing", "primary_rate"}


@dataclass(frozen=True)
class ChainParams:
    """A validated chain: its segments' parameter files (base to tip) and spacings (m)."""

    name: str
    segments: tuple[Params, ...]
    spacing: tuple[float, ...]
    segment_files: tuple[str, ...]
    primary_rate: float = DEFAULT_PRIMARY_RATE
    source: str = ""
    sha256: str = ""
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.segments)

    @property
    def rate(self) -> float:
        """Hz: every segment's control rate (one bus clock for all)."""
        return self.segments[0].control.rate

    @property
    def primary_periods(self) -> int:
        """Segment periods per primary period (the primary runs every this many segment steps)."""
        return round(self.rate / self.primary_rate)

    @property
    def gravity(self) -> tuple[float, float, float]:
        """One gravity for all, in the chain's base frame (segment 1's base frame)."""
        return self.segments[0].follower.gravity


def is_chain_document(doc: dict) -> bool:
    return "chain" in doc


def parse_chain(doc: dict, source: str, base_dir: Path, sha256: str = "") -> ChainParams:
    """Validate a chain document; segment files are read relative to ``base_dir``."""
    for key in doc:
        if key not in ("name", "chain"):
            raise ParamsError(key, doc[key], "no such key in a chain file (known: chain, name)", source)
    name = doc.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "_-" for c in name):
        raise ParamsError("name", name, "a non-empty name of letters, digits, '_' or '-'", source)
    chain = doc["chain"]
    if not isinstance(chain, dict):
        raise ParamsError("chain", chain, "a [chain] table", source)
    for key in chain:
        if key not in _CHAIN_KEYS:
            raise ParamsError(
                f"chain.{key}", chain[key], "no such key (known: segments, spacing, primary_rate)", source
            )
    files = chain.get("segments")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) and f for f in files):
        raise ParamsError("chain.segments", files, "a non-empty list of single-joint parameter files", source)
    if len(files) > MAX_SEGMENTS:
        raise ParamsError("chain.segments", files, f"at most {MAX_SEGMENTS} segments", source)
    spacing = chain.get("spacing", [])
    if not isinstance(spacing, list) or len(spacing) != len(files) - 1:
        raise ParamsError(
            "chain.spacing",
            spacing,
            f"a list of {len(files) - 1} spacings in m (one fewer than the {len(files)} segments)",
            source,
        )
    for v in spacing:
        if (
            not isinstance(v, (int, float))
            or isinstance(v, bool)
            or not math.isfinite(v)
            or not 0 <= v <= MAX_MAGNITUDE
        ):
            raise ParamsError("chain.spacing", spacing, "non-negative finite numbers in m", source)
    segments = []
    for f in files:
        path = base_dir / f
        if not path.is_file():
            raise ParamsError("chain.segments", f, f"a readable parameter file (no {path})", source)
        seg = load(path)  # its own errors name its own file
        segments.append(seg)
    g0 = segments[0].follower.gravity
    for k, seg in enumerate(segments[1:], start=2):
        if any(abs(a - b) > 1e-12 * max(1.0, abs(b)) for a, b in zip(seg.follower.gravity, g0, strict=True)):
            raise ParamsError(
                "chain.segments",
                files[k - 1],
                f"follower.gravity {list(seg.follower.gravity)} equal to segment 1's {list(g0)} (one gravity "
                "for all)",
                source,
            )
    rate = segments[0].control.rate
    for k, seg in enumerate(segments[1:], start=2):
        if abs(seg.control.rate - rate) > 1e-9 * rate:
            raise ParamsError(
                "chain.segments",
                files[k - 1],
                f"control.rate {seg.control.rate:g} Hz equal to segment 1's {rate:g} Hz (one bus clock for "
                "all)",
                source,
            )
    primary_rate = chain.get("primary_rate", DEFAULT_PRIMARY_RATE)
    if (
        not isinstance(primary_rate, (int, float))
        or isinstance(primary_rate, bool)
        or not math.isfinite(primary_rate)
        or not 0 < primary_rate <= rate
        or abs(rate / primary_rate - round(rate / primary_rate)) > 1e-9 * rate / primary_rate
    ):
        raise ParamsError(
            "chain.primary_rate",
            primary_rate,
            f"a rate in Hz that divides the segments' control.rate {rate:g} Hz a whole number of times (e.g. "
            f"{rate:g}, {rate / 2:g}, {rate / 5:g})",
            source,
        )
    return ChainParams(
        name,
        tuple(segments),
        tuple(float(v) for v in spacing),
        tuple(files),
        float(primary_rate),
        source,
        sha256,
        doc,
    )


def is_chain_file(path: str | Path) -> bool:
    """True for a readable TOML file with a [chain] table (anything else is left to the single-joint
    loader)."""
    try:
        return is_chain_document(tomllib.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def load_chain(path: str | Path) -> ChainParams:
    """Read and validate a chain parameter file."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ParamsError("params", str(path), f"a readable file ({err.strerror})") from None
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ParamsError("params", str(path), f"valid TOML ({err})") from None
    if not is_chain_document(doc):
        raise ParamsError(
            "chain",
            None,
            "a [chain] table (a chain file; single-joint files go to derive generate)",
            str(path),
        )
    return parse_chain(doc, str(path), path.parent, hashlib.sha256(data).hexdigest())


def chain_hash(c: ChainParams) -> str:
    """The hash of the chain file's and every segment file's bytes."""
    h = hashlib.sha256(c.sha256.encode())
    for s in c.segments:
        h.update(s.sha256.encode())
    return h.hexdigest()


__all__ = [
    "DEFAULT_PRIMARY_RATE",
    "ChainParams",
    "chain_hash",
    "is_chain_document",
    "is_chain_file",
    "load_chain",
    "parse_chain",
]
