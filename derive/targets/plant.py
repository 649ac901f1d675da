"""``OUT/plant/``: the host-side plant, kept out of ``c/`` so that the firmware bundle stays
the controller alone.

Consumes: the host kinds of functions (``derive.functions.HOST_KINDS``: the plant's forward
dynamics and Section V-A's design curves). Produces: ``triad_host_model.{c,h}`` (CasADi C)
and ``tsa_plant.h`` (header only, used by the validation harness and the plant FMU).
"""

from __future__ import annotations

from pathlib import Path

from ..codegen.casadi_c import casadi_c
from ..codegen.jinja_env import TemplateFile, render
from ..codegen.stamp import stamp
from ..functions import FunctionSpec
from ..params import Params

HOST_BASENAME = "triad_host_model"

FILES: tuple[TemplateFile, ...] = (TemplateFile("plant/tsa_plant.h.jinja", "tsa_plant.h"),)


def write_plant(p: Params, precision: str, specs: list[FunctionSpec], out_plant: Path) -> list[str]:
    """Write the plant's files into ``out_plant``; returns the written names."""
    out_plant.mkdir(parents=True, exist_ok=True)
    c_code, h_code = casadi_c([s.function for s in specs], HOST_BASENAME, precision)
    head = stamp(p, precision, "c")
    (out_plant / f"{HOST_BASENAME}.c").write_text(head + c_code)
    (out_plant / f"{HOST_BASENAME}.h").write_text(head + h_code)
    return [f"{HOST_BASENAME}.c", f"{HOST_BASENAME}.h", *render(FILES, {"stamp_c": head}, out_plant)]
