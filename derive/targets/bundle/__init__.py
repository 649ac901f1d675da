"""``OUT/c/``: the firmware bundle, the code a microcontroller project imports.

Consumes: a resolved :class:`~derive.params.Params`, the firmware kinds of functions
(``derive.functions.FIRMWARE_KINDS``: what the controller calls and the model users embed)
and the stability certificate. Produces: ``triad_model.{c,h}`` (CasADi C) and the files of
:data:`FILES` rendered from templates/c/.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import casadi as ca

from ...codegen.casadi_c import casadi_c, function_table
from ...codegen.jinja_env import TemplateFile
from ...codegen.naming import Naming
from ...codegen.render import render
from ...codegen.stamp import stamp
from ...functions import FIRMWARE_KINDS, FunctionSpec, adaptation
from ...functions.controller import STEP_KERNELS
from ...params import Params
from ..target import Target
from . import footprint
from .context import BundleContext, constants, template_context

MODEL_BASENAME = "triad_model"  # canonical; a bundle's is Naming.file("triad_model")


def files(naming: Naming) -> tuple[TemplateFile, ...]:
    """The bundle's (template, output) pairs; outputs carry the bundle's prefix."""
    n = naming.file
    return (
        TemplateFile("c/tsa_types.h.jinja", n("tsa_types.h")),
        TemplateFile("c/tsa_config.h.jinja", n("tsa_config.h")),
        TemplateFile("c/tsa_controller.h.jinja", n("tsa_controller.h")),
        TemplateFile("c/tsa_controller.c.jinja", n("tsa_controller.c")),
        TemplateFile("c/Makefile.jinja", "Makefile"),
        TemplateFile("c/CMakeLists.txt.jinja", "CMakeLists.txt"),
        TemplateFile("c/cmake/arm-cortex-m4f.cmake.jinja", "cmake/arm-cortex-m4f.cmake"),
        TemplateFile("c/README.md.jinja", "README.md"),
    )


FILES = files(Naming())


def renamed(spec: FunctionSpec, naming: Naming) -> FunctionSpec:
    """The same function under the bundle's name (the default naming returns it unchanged)."""
    name = naming.function(spec.name)
    if name == spec.name:
        return spec
    f = spec.function
    args = f.sx_in()
    fn = ca.Function(name, args, f.call(args), f.name_in(), f.name_out(), {"cse": True})
    return FunctionSpec(name, spec.doc, fn)


def write_bundle(
    p: Params, precision: str, specs: list[FunctionSpec], out_c: Path, stability: dict | None
) -> list[str]:
    """Write the bundle into ``out_c``; returns the written names."""
    naming = Naming(p.control.prefix)
    out_c.mkdir(parents=True, exist_ok=True)
    specs = [renamed(s, naming) for s in specs]
    for s in specs:  # the function the bundle's C updates its state with in place, as it is emitted
        if s.name == naming.function(adaptation.NAME) and not adaptation.in_place(
            s.function, adaptation.IN_PLACE
        ):
            raise RuntimeError(f"{s.name}: an entry of its state is read after it is written: not in place")
    base = naming.file(MODEL_BASENAME)
    types = naming.file("tsa_types.h")
    kernels = {naming.function(n) for n in STEP_KERNELS}
    c_code, h_code = casadi_c(
        [s.function for s in specs],
        base,
        precision,
        real=f"{naming.prefix}_real",
        types_header=types,
        every_pointer_set=sorted(kernels),
    )
    head = stamp(p, precision, "c", "CasADi's CodeGenerator, derive/functions/ (joint, controller, tsa)")
    (out_c / f"{base}.c").write_text(head + c_code)
    (out_c / f"{base}.h").write_text(head + h_code)
    table = [
        {**row, "every_pointer_set": row["name"] in kernels}
        for row in function_table((s.name, s.doc, s.function) for s in specs)
    ]
    ctx = template_context(p, precision, table, stability)
    # The README last: it quotes the recorded footprint only if that was measured on the bytes just written.
    readme = tuple(f for f in files(naming) if f.output == "README.md")
    written = render(tuple(f for f in files(naming) if f not in readme), ctx.variables(), out_c, p, precision)
    ctx = replace(ctx, footprint=footprint.recorded(out_c))
    written += render(readme, ctx.variables(), out_c, p, precision)
    return [f"{base}.c", f"{base}.h", *written]


TARGET = Target(
    "bundle",
    "c",
    "the firmware bundle: the model's CasADi C, the controller, its config, build files, README",
    lambda i, folder: write_bundle(i.params, i.precision, i.specs(FIRMWARE_KINDS), folder, i.stability),
    build_products=("build",),
)  # the bundle Makefile's default BUILD (objects, archives: see golden)

__all__ = [
    "BundleContext",
    "FILES",
    "MODEL_BASENAME",
    "TARGET",
    "constants",
    "files",
    "template_context",
    "write_bundle",
]
