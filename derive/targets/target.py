"""What an output target is: a name, the folder of OUT it owns, what it produces and a writer.

A target's module defines one :class:`Target`; :mod:`.registry` lists them. The generate step
(``derive.generate``) resolves the parameters, the gains, the functions and the certificate once
(:class:`Inputs`) and hands the same inputs to every target's writer.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ..functions import FunctionSpec
from ..params import Params


@dataclass(frozen=True)
class Inputs:
    """What every writer receives, resolved once per generation."""

    params: Params  # every gain a number (control.gains = "auto" resolved)
    precision: str  # "double" or "float": the C type of every real
    by_kind: Mapping[str, list[FunctionSpec]]  # the CasADi functions, grouped by kind (derive.functions)
    stability: dict | None = None  # the stability certificate as written to OUT/stability.json

    def specs(self, kinds: tuple[str, ...] | None = None) -> list[FunctionSpec]:
        """The functions of ``kinds`` (every kind where None), in kind order."""
        return [s for k in (self.by_kind if kinds is None else kinds) for s in self.by_kind[k]]


@dataclass(frozen=True)
class Target:
    """One output target of ``derive generate``.

    name: what the target is called (``derive.targets.registry.target(name)``);
    subfolder: the folder of OUT it writes and owns (replaced at once on each generation);
    produces: one line for the docs and ``--help``: what is in the folder;
    write: ``write(inputs, folder) -> written names``, the folder being the staging copy of subfolder;
    build_products: names that building the output creates inside its folder (a compiler's
        ``build``, cargo's ``target`` and ``Cargo.lock``): never generated, never compared by
        ``derive check-generated``.
    """

    name: str
    subfolder: str
    produces: str
    write: Callable[[Inputs, Path], list[str]]
    build_products: tuple[str, ...] = ()
