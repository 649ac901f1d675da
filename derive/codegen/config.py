"""Options of one generation run."""

from __future__ import annotations

from dataclasses import dataclass

PRECISIONS = ("double", "float")


@dataclass(frozen=True)
class CodegenConfig:
    """Options of one generation run.

    precision: "double" or "float"; the C type ``tsa_real`` and every literal and
        libm call follow it (float: ``sinf``, ``1.5f``; no silent promotion).
    """

    precision: str = "double"

    def __post_init__(self) -> None:
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision = {self.precision!r}: expected 'double' or 'float'")
