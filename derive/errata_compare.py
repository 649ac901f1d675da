"""Whether a printed closed form equals the derived one: first numerically, the difference printed -
derived evaluated in 30-digit arithmetic at seeded random points of physically plausible values (angles
in (-1, 1) rad, lengths in mm to cm), which must stay below rtol times the derived form's largest entry;
where it does everywhere, symbolically, the difference simplified element by element must reduce to 0.
The evidence is a numeric counterexample or the outcome of the simplification (derive/errata.py reports
it per equation of the paper)."""

from __future__ import annotations

import random
from collections.abc import Callable

import sympy as sp


def _free(expr: sp.Basic) -> list[sp.Symbol]:
    return sorted(expr.free_symbols, key=lambda s: s.name)


def _sample(symbols: list[sp.Symbol], rng: random.Random) -> dict[sp.Symbol, float]:
    """Physically plausible values: angles in (-1, 1) rad, lengths in mm to cm, etc."""
    point = {}
    for s in symbols:
        name = s.name
        if name.startswith(("theta_", "thetadot", "tau_", "u_")) and name != "theta_s":
            point[s] = rng.uniform(-1.0, 1.0)
        elif name == "theta_s":
            point[s] = rng.uniform(5.0, 100.0)
        elif name in ("r_s",):
            point[s] = rng.uniform(1e-4, 3e-4)
        elif name in ("p",):
            point[s] = rng.uniform(1e-3, 1e-2)
        elif name == "n":
            point[s] = 2
        elif name == "mu":
            point[s] = rng.uniform(0.05, 0.3)
        elif name == "rho_3":
            point[s] = rng.uniform(-0.02, 0.05)
        else:
            point[s] = rng.uniform(0.5, 2.0) * (
                0.05 if name.startswith(("l_", "r", "d_m", "lambda")) else 1.0
            )
    return point


def _at(e: sp.Matrix | sp.Expr, point: dict[sp.Symbol, float]) -> sp.Matrix | sp.Expr:
    """e at a numeric point, in 30-digit arithmetic: the numbers substituted (each shared subexpression
    evaluated once, unlike evalf(subs=...), which walks the expression as a tree) and evaluated."""
    return e.xreplace({s: sp.Float(v, 30) for s, v in point.items()}).evalf(30)


def _compare(
    printed: sp.Matrix | sp.Expr,
    derived: sp.Matrix | sp.Expr,
    simplifier: Callable[[sp.Expr], sp.Expr] | None = None,
    points: int = 8,
    rtol: float = 1e-9,
) -> tuple[bool, str]:
    """(agrees, evidence) for printed vs derived."""
    P = sp.Matrix(printed) if isinstance(printed, (sp.MatrixBase, list)) else sp.Matrix([printed])
    Dm = sp.Matrix(derived) if isinstance(derived, (sp.MatrixBase, list)) else sp.Matrix([derived])
    if P.shape != Dm.shape:
        return False, f"shape {P.shape} printed vs {Dm.shape} derived"
    diff = P - Dm
    symbols = _free(P.row_join(Dm))
    rng = random.Random(20240601)
    for _ in range(points):
        pt = _sample(symbols, rng)
        dn, ref = _at(diff, pt), _at(Dm, pt)
        scale = max([1e-30] + [abs(complex(v)) for v in ref])
        worst = max(abs(complex(v)) for v in dn)
        if worst > rtol * scale:
            where = ", ".join(f"{k}={float(v):.4g}" for k, v in pt.items())
            idx = max(range(len(dn)), key=lambda i: abs(complex(dn[i])))
            return False, (
                f"numeric counterexample at {where}: element {idx} printed "
                f"{complex(_at(P[idx], pt)).real:.6g} vs derived {complex(ref[idx]).real:.6g}"
            )
    simp = simplifier or (lambda e: sp.simplify(sp.trigsimp(sp.expand(e))))
    reduced = diff.applyfunc(simp)
    if all(v == 0 for v in reduced):
        return True, "symbolic difference simplifies to 0"
    return False, f"numerically equal at {points} points but the difference did not simplify to 0: {reduced}"


def _short(expr: sp.Basic, limit: int = 160) -> str:
    text = sp.sstr(expr)
    return text if len(text) <= limit else text[: limit - 3] + "..."
