"""One generated function and how every function is built."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..constants import DET_MIN


@dataclass(frozen=True)
class FunctionSpec:
    """One generated function: name, what it computes (with the paper's equation), and the CasADi function."""

    name: str
    doc: str
    function: ca.Function


def make_function(name: str, inputs: list[tuple[str, ca.SX]], outputs: list[tuple[str, ca.SX]],
                  doc: str) -> FunctionSpec:
    """A dense, CSE'd CasADi function with named inputs and outputs."""
    fn = ca.Function(name, [x for _, x in inputs], [ca.densify(y) for _, y in outputs],
                     [n for n, _ in inputs], [n for n, _ in outputs], {"cse": True})
    for i in range(fn.n_out()):
        assert fn.sparsity_out(i).is_dense(), (name, i)
    return FunctionSpec(name, doc, fn)


def guarded_reciprocal(det: ca.SX) -> ca.SX:
    """1/det where |det| > DET_MIN (m^2), else 0: the allocation's singular-column guard."""
    return ca.if_else(ca.fabs(det) > DET_MIN, 1 / det, 0)


def guarded_divide(numerator: ca.SX, det: ca.SX) -> ca.SX:
    """numerator/det where |det| > DET_MIN (m^2), else 0: guarded_reciprocal's guard before the division.

    CasADi evaluates both branches of an if_else, so 1/det alone would divide by a zero det and only then
    discard it. det / max(det^2, DET_MIN^2) is 1/det wherever the guard holds (to an ulp or two) and never
    divides by less than DET_MIN^2; an interval analysis (make prove) sees that without relating the guard
    to det. One guarded reciprocal per column, times each numerator: cheaper than two divisions."""
    return numerator * ca.if_else(ca.fabs(det) > DET_MIN, det / ca.fmax(det * det, DET_MIN * DET_MIN), 0)
