"""The output targets of ``derive generate``, in one list: adding a target is one line here
(derive/targets/README.md says what else it takes).

Order is the order they are written in; each owns its ``subfolder`` of OUT.
"""

from __future__ import annotations

from . import bundle, plant, python_loader, rust
from .target import Target

TARGETS: tuple[Target, ...] = (
    bundle.TARGET,
    plant.TARGET,
    python_loader.TARGET,
    rust.TARGET,
)


def target(name: str) -> Target:
    """The registered target called ``name``; a ValueError naming the known ones otherwise."""
    for t in TARGETS:
        if t.name == name:
            return t
    raise ValueError(f"no output target {name!r}; known: {', '.join(t.name for t in TARGETS)}")


def build_products() -> frozenset[str]:
    """Every name a target's build creates inside its folder (``derive check-generated`` skips them)."""
    return frozenset(n for t in TARGETS for n in t.build_products)
