"""``OUT/plant/``: the host-side plant, kept out of ``c/`` so that the firmware bundle stays
the controller alone.

Consumes: the host kinds of functions (``derive.functions.HOST_KINDS``: the plant's forward
dynamics and Section V-A's design curves). Produces: ``triad_host_model.{c,h}`` (CasADi C),
``tsa_types.h`` and ``tsa_plant.h`` (header only, used by the validation harness and the plant FMU),
under the default names whatever the bundle's ``[control] prefix``.
"""

from __future__ import annotations

from pathlib import Path

from ..codegen.casadi_c import casadi_c
from ..codegen.jinja_env import TemplateFile
from ..codegen.naming import Naming
from ..codegen.render import render
from ..codegen.stamp import stamp
from ..functions import HOST_KINDS, FunctionSpec
from ..params import Params
from .target import Target

HOST_BASENAME = "triad_host_model"

# Host code keeps the default names whatever the bundle's prefix: its own tsa_types.h beside it.
FILES: tuple[TemplateFile, ...] = (
    TemplateFile("c/tsa_types.h.jinja", "tsa_types.h"),
    TemplateFile("plant/tsa_plant.h.jinja", "tsa_plant.h"),
)


def write_plant(p: Params, precision: str, specs: list[FunctionSpec], out_plant: Path) -> list[str]:
    """Write the plant's files into ``out_plant``; returns the written names."""
    out_plant.mkdir(parents=True, exist_ok=True)
    c_code, h_code = casadi_c([s.function for s in specs], HOST_BASENAME, precision)
    head = stamp(p, precision, "c", "CasADi's CodeGenerator, derive/functions/ (plant, design)")
    (out_plant / f"{HOST_BASENAME}.c").write_text(head + c_code)
    (out_plant / f"{HOST_BASENAME}.h").write_text(head + h_code)
    ctx = {
        **Naming().template_names(),
        "real": precision,
        "precision": precision,
        "suffix": "f" if precision == "float" else "",
    }
    return [f"{HOST_BASENAME}.c", f"{HOST_BASENAME}.h", *render(FILES, ctx, out_plant, p, precision)]


TARGET = Target(
    "plant",
    "plant",
    "the host-side plant: physics header and the plant's and design curves' CasADi C",
    lambda i, folder: write_plant(i.params, i.precision, i.specs(HOST_KINDS), folder),
)
