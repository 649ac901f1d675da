"""Cache keys from everything a generated output depends on.

A cached product (synthesized gains, a generated bundle, the harness's MJCF of a plant) is a pure function of
its parameter file's content and of the generator: every module of ``derive/`` and every template under
``templates/``, and the pinned tools (``pyproject.toml``). Keying a cache on less serves stale results after a
change in the model (a changed anchor angle once kept cached gains that a fresh search no longer gives), so
every cache of the project asks this module for its key.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from .resources import PACKAGES_PARENT as ROOT
from .resources import TEMPLATES

DERIVE = ROOT / "derive"


def generator_sources() -> list[Path]:
    """Every file whose content can change what ``derive`` writes, in a fixed order: the modules, the
    templates and pyproject.toml (its exact pins of SymPy, CasADi, ...)."""
    pins = [ROOT / "pyproject.toml"] if (ROOT / "pyproject.toml").exists() else []
    return sorted(DERIVE.rglob("*.py")) + sorted(TEMPLATES.rglob("*.jinja")) + pins


def generator_digest() -> str:
    """SHA-256 over the generator's sources (names and bytes): changes with any edit of derive/ or
    templates/."""
    h = hashlib.sha256()
    for src in generator_sources():
        h.update(str(src.relative_to(ROOT)).encode())
        h.update(b"\0")
        h.update(src.read_bytes())
    return h.hexdigest()


def cache_key(*parts: str | bytes, length: int = 20) -> str:
    """A key for a product of the given inputs (a parameter file's hash or canonical text, a precision,
    ...) and of the generator: hex, ``length`` characters."""
    h = hashlib.sha256(generator_digest().encode())
    for part in parts:
        h.update(b"\0")
        h.update(part if isinstance(part, bytes) else part.encode())
    return h.hexdigest()[:length]
