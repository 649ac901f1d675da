"""The names every generated C symbol carries: a bundle is named by ``[control] prefix``.

Prefix ``P`` (default ``tsa``): the controller API ``P_controller_*``, its types ``P_real``,
``P_setpoint``, ... and files ``P_controller.{c,h}``, ``P_config.h``, ``P_types.h``; macros
``PU_*`` (``PU`` = ``P`` upper-cased); the model functions ``M_*`` in ``M_model.{c,h}`` with
``M = triad`` for the default prefix and ``M = P_triad`` otherwise. Canonical names (the
default ones) are what the derivation builds; a bundle renames them when it is emitted, so two
bundles of different parameter files link into one image.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_PREFIX = "tsa"
MODEL_PREFIX = "triad"


@dataclass(frozen=True)
class Naming:
    prefix: str = DEFAULT_PREFIX

    @property
    def upper(self) -> str:
        return self.prefix.upper()

    @property
    def model(self) -> str:
        return MODEL_PREFIX if self.prefix == DEFAULT_PREFIX else f"{self.prefix}_{MODEL_PREFIX}"

    @property
    def is_default(self) -> bool:
        return self.prefix == DEFAULT_PREFIX

    def function(self, canonical: str) -> str:
        """A generated function's C name: ``triad_lambda`` -> ``M_lambda``, ``tsa_transmission`` ->
        ``P_transmission``."""
        head, _, rest = canonical.partition("_")
        if head == MODEL_PREFIX:
            return f"{self.model}_{rest}"
        if head == DEFAULT_PREFIX:
            return f"{self.prefix}_{rest}"
        raise ValueError(f"not a canonical generated name: {canonical!r}")

    def macro(self, canonical: str) -> str:
        """``TSA_L1`` -> ``PU_L1``."""
        if not canonical.startswith(DEFAULT_PREFIX.upper() + "_"):
            raise ValueError(f"not a canonical macro: {canonical!r}")
        return self.upper + canonical[len(DEFAULT_PREFIX) :]

    def file(self, canonical: str) -> str:
        """``tsa_controller.c`` -> ``P_controller.c``, ``triad_model.h`` -> ``M_model.h``."""
        return self.function(canonical)

    def template_names(self) -> dict[str, str]:
        """What the templates read: ``p`` (prefix), ``P`` (upper), ``m`` (model functions' prefix)."""
        return {"p": self.prefix, "P": self.upper, "m": self.model}
