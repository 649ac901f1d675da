"""SymPy -> CasADi: the generated functions, by kind.

Consumes: a validated parameter set and the symbolic model (``derive.model``).
Produces: :class:`FunctionSpec` lists (name, documentation with the paper's equation,
CasADi ``Function`` with numbers folded in and ``cse``), one module per kind:

- :mod:`.joint`: Lambda, J_Lambda, D, C, G, inverse dynamics, the force matrix (eq. 3-6);
- :mod:`.controller`: what one controller step evaluates (C2 + C3 + fault-check tensions, the
  feedforward columns);
- :mod:`.tsa`: the string equations l_s and h (eq. 1, 7);
- :mod:`.plant`: the plant's forward dynamics under string tensions (host only);
- :mod:`.design`: Section V-A's performance curves (eq. 13-18, host only);
- :mod:`.regressor`: the follower's regressor Y_b and base parameters pi_b (identification, adaptation).

The names and shapes are a contract with the templates, the harness and other tools.
"""

from __future__ import annotations

from ..model import SymbolicModel
from ..params import Params
from . import controller, design, joint, plant, regressor, tsa
from .common import ModelSX
from .spec import FunctionSpec

KINDS = ("joint", "controller", "plant", "design", "tsa", "regressor")
FIRMWARE_KINDS = ("joint", "controller", "tsa", "regressor")   # what the controller calls and the model users embed
HOST_KINDS = ("plant", "design")                  # the harness's plant and the design curves

_BUILDERS = {"joint": joint.build, "controller": controller.build, "plant": plant.build,
             "design": design.build, "tsa": tsa.build, "regressor": regressor.build}


def build_by_kind(p: Params, model: SymbolicModel | None = None) -> dict[str, list[FunctionSpec]]:
    """Every generated function of one parameter file, grouped by kind, each group in a fixed order."""
    m = ModelSX.build(p, model)
    # The controller's functions carry the follower its model assumes (Params.controller_view: the file's, or
    # an [envelope]'s design point); the joint's model, the plant and the regressor stay the file's.
    view = p.controller_view()
    mc = m if view is p else ModelSX.build(view, m.model)
    return {kind: _BUILDERS[kind](mc if kind == "controller" else m) for kind in KINDS}


def build_functions(p: Params, model: SymbolicModel | None = None) -> list[FunctionSpec]:
    """All generated functions for one parameter file, in a fixed order."""
    return [spec for specs in build_by_kind(p, model).values() for spec in specs]


__all__ = ["FunctionSpec", "ModelSX", "build_by_kind", "build_functions", "KINDS", "FIRMWARE_KINDS", "HOST_KINDS"]
