"""The generate step: one parameter file in, ``OUT/`` out.

params -> CasADi functions (``derive.functions``) -> gains resolved (``control.gains = "auto"``)
-> stability certificate -> every target rendered into a staging folder -> moved into place.

Everything written is deterministic (no timestamps, fixed ordering) and a pure function of the
parameter file and the pinned Python tools; each file starts with a "generated, do not edit"
stamp naming the parameter file's SHA-256 and the tool versions. The previous folders of OUT
are replaced only once the new ones are complete; other files in OUT (errata) are left alone.
"""

from __future__ import annotations

import json
from pathlib import Path

from .codegen.config import CodegenConfig
from .functions import FIRMWARE_KINDS, HOST_KINDS, build_by_kind
from .params import Params
from .synthesis.certificate import certify, write as write_certificate
from .staging import move_into, staged
from .synthesis.resolve import resolve
from .targets.bundle import write_bundle
from .targets.plant import write_plant
from .targets.python_loader import write_python

SUBFOLDERS = ("c", "plant", "python")


def generate(p: Params, out: Path, cfg: CodegenConfig = CodegenConfig()) -> list[Path]:
    """Write OUT/stability.json, OUT/c/ (firmware bundle), OUT/plant/ (host) and OUT/python/ atomically."""
    by_kind = build_by_kind(p)
    specs = [s for kind in by_kind.values() for s in kind]
    functions = {s.name: s.function for s in specs}
    p = resolve(p, functions)                           # control.gains = "auto": synthesized here
    cert = certify(p, functions)
    with staged(out) as staging:
        write_certificate(cert, staging / "stability.json")
        stability = json.loads((staging / "stability.json").read_text())
        write_bundle(p, cfg.precision, [s for k in FIRMWARE_KINDS for s in by_kind[k]], staging / "c", stability)
        write_plant(p, cfg.precision, [s for k in HOST_KINDS for s in by_kind[k]], staging / "plant")
        write_python(p, cfg.precision, specs, staging / "python")
        for stale in Path(out).glob(".stamp-*"):      # make's stamp named what was there before
            stale.unlink()
        return move_into(staging, Path(out), ["stability.json", *SUBFOLDERS])
