"""The generate step: one parameter file in, ``OUT/`` out.

params -> CasADi functions (``derive.functions``) -> gains resolved (``control.gains = "auto"``)
-> stability certificate -> every registered target (``derive.targets.registry.TARGETS``) rendered
into a staging folder -> moved into place. Parameters, gains and functions are resolved once
(:func:`prepare`); every target's writer gets the same :class:`~derive.targets.target.Inputs`.

Everything written is deterministic (no timestamps, fixed ordering) and a pure function of the
parameter file and the pinned Python tools; each file starts with a "generated, do not edit"
stamp naming the parameter file's SHA-256 and the tool versions. The previous folders of OUT
are replaced only once the new ones are complete; other files in OUT (errata) are left alone.
"""

from __future__ import annotations

import json
from pathlib import Path

from .codegen.config import CodegenConfig
from .functions import build_by_kind
from .params import Params
from .staging import move_into, staged
from .synthesis.certificate import certify_cached
from .synthesis.certificate import write as write_certificate
from .synthesis.resolve import resolve
from .targets.registry import TARGETS
from .targets.target import Inputs, Target

CERTIFICATE = "stability.json"


def prepare(
    p: Params, cfg: CodegenConfig = CodegenConfig(), certificate: bool = True
) -> tuple[Inputs, dict | None]:
    """The inputs every target's writer gets (gains resolved, functions built) and the stability
    certificate (None without ``certificate``), computed once."""
    by_kind = build_by_kind(p)
    functions = {s.name: s.function for kind in by_kind.values() for s in kind}
    p = resolve(p, functions)  # control.gains = "auto": synthesized here
    cert = certify_cached(p, functions) if certificate else None
    # The gains and the certificate from the double model whatever the precision; a float bundle's own
    # functions take sin and cos to the float's rounding (trig.CASCADE_TOLERANCES).
    if cfg.precision != "double":
        by_kind = build_by_kind(p, precision=cfg.precision)
    return Inputs(p, cfg.precision, by_kind), cert


def generate(
    p: Params,
    out: Path,
    cfg: CodegenConfig = CodegenConfig(),
    targets: tuple[Target, ...] = TARGETS,
    certificate: bool = True,
) -> list[Path]:
    """Write OUT/stability.json and each target's OUT/<subfolder>/ (by default every registered one:
    c/, plant/, python/) atomically; returns the paths written. ``certificate=False``: no stability.json
    (the bundle's README then says nothing of it), for a caller that takes only a target's sources (the
    FMUs compile OUT/c or OUT/plant)."""
    inputs, cert = prepare(p, cfg, certificate)
    with staged(out) as staging:
        if cert is not None:
            write_certificate(cert, staging / CERTIFICATE)
            stability = json.loads((staging / CERTIFICATE).read_text())
            inputs = Inputs(inputs.params, inputs.precision, inputs.by_kind, stability)
        for t in targets:
            t.write(inputs, staging / t.subfolder)
        for stale in Path(out).glob(".stamp-*"):  # make's stamp named what was there before
            stale.unlink()
        written = [CERTIFICATE] if cert is not None else []
        paths = move_into(staging, Path(out), [*written, *(t.subfolder for t in targets)])
    if cert is None:  # a certificate left from before would describe another bundle
        (Path(out) / CERTIFICATE).unlink(missing_ok=True)
    return paths
