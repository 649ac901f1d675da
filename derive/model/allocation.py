"""C3, TSA force allocation: the force matrix F(tau, theta) of eq. 6 and the
selection of its lines 1-7.

Convention: string tensions f >= 0 act on the joint as tau = -J_Lambda f
(a tension shortens its string, so its virtual work is -f d lambda).
Column i of F holds the tensions that produce tau with string i at f_min:
f_i = f_min and, for the other two strings (j, k), ascending,

    J_Lambda[:, (j, k)] f_(j,k) = -(J_Lambda[:, i] f_min + tau)
    f_(j,k) = -adj(A) b / det(A),   A = J_Lambda[:, (j, k)],  b = J_Lambda[:, i] f_min + tau

The functions take any matrix type indexable as ``M[i, j]`` (SymPy, CasADi SX,
NumPy), so the symbolic model and the generated code share one algebra.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

OTHERS = ((1, 2), (0, 2), (0, 1))


def force_columns(J: Any, tau: Any, f_min: Any) -> list[tuple[tuple[Any, Any], Any]]:
    """For each string i: the numerators (n_j, n_k) and det(A_i), with f_(j,k) = n / det."""
    cols = []
    for i, (j, k) in enumerate(OTHERS):
        a00, a01, a10, a11 = J[0, j], J[0, k], J[1, j], J[1, k]
        b0 = J[0, i] * f_min + tau[0]
        b1 = J[1, i] * f_min + tau[1]
        det = a00 * a11 - a01 * a10
        cols.append(((-(a11 * b0 - a01 * b1), -(-a10 * b0 + a00 * b1)), det))
    return cols


def force_matrix_entries(
    J: Any,
    tau: Any,
    f_min: Any,
    reciprocal: Callable[[Any], Any] = lambda d: 1 / d,
    columns: list | None = None,
    divide: Callable[[Any, Any], Any] | None = None,
) -> list[list[Any]]:
    """F of eq. 6 as a 3x3 nested list, F[n][i] = tension of string n in column i
    (``columns``: the result of force_columns, if already computed). ``divide(n, det)``, if given,
    replaces ``n * reciprocal(det)``: a guard that must hold before the division (the generated C)."""
    F: list[list[Any]] = [[None] * 3 for _ in range(3)]
    for i, ((nj, nk), det) in enumerate(columns or force_columns(J, tau, f_min)):
        j, k = OTHERS[i]
        F[i][i] = f_min
        if divide is not None:
            F[j][i], F[k][i] = divide(nj, det), divide(nk, det)
            continue
        inv = reciprocal(det)
        F[j][i] = nj * inv
        F[k][i] = nk * inv
    return F


def select_column(F: Any, f_min: float, rtol: float | None = None) -> int | None:
    """Lines 1-7 of the selection algorithm, exactly as printed (> in lines 2-3, >= in
    line 4; the last surviving column wins). F is indexable as F[row][col] or
    F[row, col] with 0-based indices; returns the 0-based column or None. With rtol,
    the tie fallback of the generated controller applies."""

    def at(a: int, b: int) -> float:
        try:
            return F[a][b]
        except (TypeError, IndexError, KeyError):
            return F[a, b]

    s = [True, True, True]
    if at(1, 2) > f_min:  # line 2: f_23 > f_min
        s[1] = False
    else:
        s[2] = False
    if at(2, 0) > f_min:  # line 3: f_31 > f_min
        s[2] = False
    else:
        s[0] = False
    if at(0, 1) >= f_min:  # line 4: f_12 >= f_min
        s[0] = False
    else:
        s[1] = False
    chosen = None
    for i in range(3):  # lines 5-7
        if s[i]:
            chosen = i
    if chosen is None and rtol is not None:
        # Rounding at a tie (all columns equal) can eliminate all three: then the
        # admissible column of least total tension, as the rule picks exactly.
        ok = [
            i
            for i in range(3)
            if all(math.isfinite(at(n, i)) and at(n, i) >= f_min * (1 - rtol) for n in range(3))
        ]
        if ok:
            chosen = min(ok, key=lambda i: sum(at(n, i) for n in range(3)))
    return chosen
