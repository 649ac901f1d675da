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


def make_function(
    name: str, inputs: list[tuple[str, ca.SX]], outputs: list[tuple[str, ca.SX]], doc: str
) -> FunctionSpec:
    """A dense, CSE'd CasADi function with named inputs and outputs."""
    fn = ca.Function(
        name,
        [x for _, x in inputs],
        [ca.densify(y) for _, y in outputs],
        [n for n, _ in inputs],
        [n for n, _ in outputs],
        {"cse": True},
    )
    for i in range(fn.n_out()):
        assert fn.sparsity_out(i).is_dense(), (name, i)
    return FunctionSpec(name, doc, fn)


def guarded_reciprocal(det: ca.SX) -> ca.SX:
    """1/det where |det| > DET_MIN (m^2), else 0: the allocation's singular-column guard."""
    return ca.if_else(ca.fabs(det) > DET_MIN, 1 / det, 0)


def guarded_divide(numerator: ca.SX, det: ca.SX) -> ca.SX:
    """numerator/det where |det| > DET_MIN (m^2), else 0: guarded_reciprocal's guard before the division.

    CasADi evaluates both branches of an if_else, so numerator/det alone would divide by a zero det and
    only then discard it. (numerator sign(det)) / max(|det|, DET_MIN) never does, is numerator/det bit
    for bit where the guard holds (IEEE division rounds |x|/|y| and sets the sign apart; a reciprocal
    times the numerator would round twice and move the closed loop's metrics by 1e-8), and an interval
    analysis (make prove) sees a denominator in [DET_MIN, ...] without relating the guard to det."""
    magnitude = ca.fabs(det)
    return ca.if_else(magnitude > DET_MIN, (numerator * ca.sign(det)) / ca.fmax(magnitude, DET_MIN), 0)
