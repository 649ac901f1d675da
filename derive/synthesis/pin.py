"""``python -m derive tune``: a parameter file with the synthesized gains written in.

The copy has ``gains = "manual"`` and the numbers of derive.synthesis.tuning for the file's
hardware (whatever gains it had), with the stability certificate's figures as comments, so a
release can pin them and later changes of the synthesis cannot move them.
"""

from __future__ import annotations

import copy
import tomllib

from ..params import Params, dump_params, parse
from .certificate import certify, verdict
from .resolve import resolve


def auto_document(p: Params) -> dict:
    """The file's document with control.gains = "auto" in place of any gains."""
    doc = copy.deepcopy(p.raw)
    control = doc["control"]
    for key in ("kps", "kw", "windup", "tracking"):
        control.pop(key, None)
    control["gains"] = "auto"
    return doc


def pinned_text(p: Params) -> str:
    """TOML text: p's file with the synthesized gains pinned and the certificate as comments."""
    from ..functions import build_functions

    auto = parse(auto_document(p), p.source, p.sha256)
    functions = {s.name: s.function for s in build_functions(auto)}
    resolved = resolve(auto, functions)
    cert = certify(resolved, functions)
    c = resolved.control
    doc = copy.deepcopy(p.raw)
    control = doc["control"]
    for key in ("kps", "kw", "windup", "tracking", "gains"):
        control.pop(key, None)
    kps, windup, tracking, kw = c.resolved_gains()
    control.update(
        {
            "gains": "manual",
            "kps": kps,
            "kw": kw,
            "windup": {"kp": windup.kp, "ki": windup.ki, "kd": windup.kd},
            "tracking": {"kp": tracking.kp, "ki": tracking.ki, "kd": tracking.kd},
        }
    )
    head = [
        f"# {p.source}: gains synthesized by `python -m derive tune` (derive/synthesis/tuning.py), pinned.",
        f"# {verdict(cert)}",
        f"# robust (K_L and payload +-{cert['robust']['mismatch']:.0%}): spectral radius max "
        f"{cert['robust']['spectral_radius_max']}; command noise std {cert['command_noise']['std']} "
        f"{cert['command_noise']['unit']} (limit {cert['command_noise']['limit']}).",
    ]
    text = "\n".join(head) + "\n" + dump_params(doc)
    parse(tomllib.loads(text), "tuned copy")  # what is written loads
    return text
