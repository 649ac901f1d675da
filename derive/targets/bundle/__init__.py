"""``OUT/c/``: the firmware bundle, the code a microcontroller project imports.

Consumes: a resolved :class:`~derive.params.Params`, the firmware kinds of functions
(``derive.functions.FIRMWARE_KINDS``: what the controller calls and the model users embed)
and the stability certificate. Produces: ``triad_model.{c,h}`` (CasADi C) and the files of
:data:`FILES` rendered from templates/c/.
"""

from __future__ import annotations

from pathlib import Path

from ...codegen.casadi_c import casadi_c, function_table
from ...codegen.jinja_env import TemplateFile, render
from ...codegen.stamp import stamp
from ...functions import FunctionSpec
from ...params import Params
from .context import constants, template_context

MODEL_BASENAME = "triad_model"

FILES: tuple[TemplateFile, ...] = (
    TemplateFile("c/tsa_types.h.jinja", "tsa_types.h"),
    TemplateFile("c/tsa_config.h.jinja", "tsa_config.h"),
    TemplateFile("c/tsa_controller.h.jinja", "tsa_controller.h"),
    TemplateFile("c/tsa_controller.c.jinja", "tsa_controller.c"),
    TemplateFile("c/Makefile.jinja", "Makefile"),
    TemplateFile("c/CMakeLists.txt.jinja", "CMakeLists.txt"),
    TemplateFile("c/README.md.jinja", "README.md"),
)


def write_bundle(p: Params, precision: str, specs: list[FunctionSpec], out_c: Path,
                 stability: dict | None) -> list[str]:
    """Write the bundle into ``out_c``; returns the written names."""
    out_c.mkdir(parents=True, exist_ok=True)
    c_code, h_code = casadi_c([s.function for s in specs], MODEL_BASENAME, precision)
    head = stamp(p, precision, "c")
    (out_c / f"{MODEL_BASENAME}.c").write_text(head + c_code)
    (out_c / f"{MODEL_BASENAME}.h").write_text(head + h_code)
    ctx = template_context(p, precision, function_table((s.name, s.doc, s.function) for s in specs), stability)
    return [f"{MODEL_BASENAME}.c", f"{MODEL_BASENAME}.h", *render(FILES, ctx, out_c)]


__all__ = ["FILES", "MODEL_BASENAME", "constants", "template_context", "write_bundle"]
