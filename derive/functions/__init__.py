"""SymPy -> CasADi: the generated functions, by kind.

Consumes: a validated parameter set and the symbolic model (``derive.model``).
Produces: :class:`FunctionSpec` lists (name, documentation with the paper's equation,
CasADi ``Function`` with numbers folded in and ``cse``), one module per kind:

- :mod:`.joint`: Lambda, J_Lambda, D, C, G, inverse dynamics, the force matrix (eq. 3-6);
- :mod:`.controller`: what one controller step evaluates (C2 + C3 + fault-check tensions, the
  feedforward columns, the adaptation's least-squares step of :mod:`.adaptation`);
- :mod:`.tsa`: the string equations l_s and h (eq. 1, 7);
- :mod:`.plant`: the plant's forward dynamics under string tensions (host only);
- :mod:`.design`: Section V-A's performance curves (eq. 13-18, host only);
- :mod:`.regressor`: the follower's regressor Y_b and base parameters pi_b (identification, adaptation).

The names and shapes are a contract with the templates, the harness and other tools.
"""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca

from ..cache_key import cache_key
from ..model import SymbolicModel, plant_numbers, trig
from ..params import Params
from ..resources import BUILD
from ..staging import write_text_atomic
from . import controller, design, joint, plant, regressor, tsa
from .common import ModelSX
from .spec import FunctionSpec

KINDS = ("joint", "controller", "plant", "design", "tsa", "regressor")
FIRMWARE_KINDS = (
    "joint",
    "controller",
    "tsa",
    "regressor",
)  # what the controller calls and the model users embed
HOST_KINDS = ("plant", "design")  # the harness's plant and the design curves

_BUILDERS = {
    "joint": joint.build,
    "controller": controller.build,
    "plant": plant.build,
    "design": design.build,
    "tsa": tsa.build,
    "regressor": regressor.build,
}


CACHE = BUILD / "functions"


def _key(p: Params, precision: str = "double") -> str:
    """Params.content_key (every number of p exactly, but its name, where it was read from and the fault
    checks' thresholds), the precision and the generator."""
    return cache_key("functions", p.content_key(), precision)


def build_by_kind(
    p: Params, model: SymbolicModel | None = None, cache: Path | None = CACHE, precision: str = "double"
) -> dict[str, list[FunctionSpec]]:
    """Every generated function of one parameter file, grouped by kind, each group in a fixed order.

    The derivation (SymPy, about 5 s) is a pure function of p and the generator, so its CasADi functions
    are cached under ``build/functions/`` serialized (CasADi's own format: a deserialized function
    generates the same C and evaluates the same, tested); a given ``model`` is built, not cached."""
    path = cache / f"{_key(p, precision)}.json" if cache is not None and model is None else None
    if path is not None and path.exists():
        doc = json.loads(path.read_text())
        return {
            kind: [FunctionSpec(name, text, ca.Function.deserialize(fn)) for name, text, fn in doc[kind]]
            for kind in KINDS
        }
    m = ModelSX.build(p, model)
    # The controller's functions carry the follower its model assumes (Params.controller_view: the file's, or
    # an [envelope]'s design point); the joint's model, the plant and the regressor stay the file's.
    view = p.controller_view()
    # Its sin and cos of the measured angles are polynomials on the joint's range (no libm trigonometry).
    # precision: the bundle's; its polynomials stop at its rounding (trig.CASCADE_TOLERANCES).
    mc = ModelSX.build(
        view, m.model, plant_numbers.cascade_trig_reach(view), trig.CASCADE_TOLERANCES[precision]
    )
    built = {kind: _BUILDERS[kind](mc if kind == "controller" else m) for kind in KINDS}
    if path is not None:  # several processes may build at once
        write_text_atomic(
            path,
            json.dumps(
                {
                    kind: [(s.name, s.doc, s.function.serialize()) for s in specs]
                    for kind, specs in built.items()
                }
            ),
        )
    return built


def build_functions(p: Params, model: SymbolicModel | None = None) -> list[FunctionSpec]:
    """All generated functions for one parameter file, in a fixed order."""
    return [spec for specs in build_by_kind(p, model).values() for spec in specs]


__all__ = [
    "FunctionSpec",
    "ModelSX",
    "build_by_kind",
    "build_functions",
    "KINDS",
    "FIRMWARE_KINDS",
    "HOST_KINDS",
]
