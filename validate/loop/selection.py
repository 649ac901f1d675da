"""C3 for the harness, written from the paper and the bundle README, not from derive/'s allocation code:
the reference that checks the generated C3 must not share the code the C comes from.

Eq. 6: column i of the force matrix F holds the tensions that produce the torque τ with string i at f_min.
The strings act as τ = −J_Λ f, so the other two strings (j, k), ascending, solve the 2 × 2 system

    J_Λ[:, (j, k)] f_(j,k) = −(J_Λ[:, i] f_min + τ),

here by NumPy's LU solve (derive/ uses the adjugate), with the generated controller's guard: a column
whose determinant is within DET_MIN of 0 has zero tensions (and fails admissibility).

The selection of eq. 6, lines 1-7, as printed: s ← (⊤, ⊤, ⊤); line 2 clears s₂ if f₂₃ > f_min, else s₃;
line 3 clears s₃ if f₃₁ > f_min, else s₁; line 4 clears s₁ if f₁₂ ≥ f_min, else s₂; the last surviving
column wins. The three tests clear one index each, so the outcome is a table of their eight results,
worked out by hand below. Where all three are cleared (rounding at a tie), the bundle README's fallback:
the admissible column (every tension ≥ f_min within rtol, finite) of least total tension.
"""

from __future__ import annotations

import math

import numpy as np

# (f_23 > f_min, f_31 > f_min, f_12 >= f_min) -> the surviving column (0-based), None when none survives.
# E.g. (True, True, False): line 2 clears s_2, line 3 s_3, line 4 s_2 again, so s_1 survives.
SURVIVOR = {
    (True, True, True): None,
    (True, True, False): 0,
    (True, False, True): 2,
    (True, False, False): 2,
    (False, True, True): 1,
    (False, True, False): 0,
    (False, False, True): 1,
    (False, False, False): None,
}


def force_matrix(J: np.ndarray, tau: np.ndarray, f_min: float, det_min: float) -> np.ndarray:
    """F of eq. 6 (3 × 3, F[n, i] the tension of string n in column i) for J_Λ (2 × 3) and τ (N m)."""
    J, tau = np.asarray(J, float).reshape(2, 3), np.asarray(tau, float).ravel()
    F = np.zeros((3, 3))
    for i in range(3):
        others = [n for n in range(3) if n != i]
        A = J[:, others]
        F[i, i] = f_min
        det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        if abs(det) > det_min:
            F[others, i] = np.linalg.solve(A, -(J[:, i] * f_min + tau))
    return F


def select(F: np.ndarray, f_min: float, rtol: float | None = None) -> int | None:
    """The column eq. 6's lines 1-7 select (0-based), with the README's tie fallback when rtol is given."""
    F = np.asarray(F, float)
    chosen = SURVIVOR[(bool(F[1, 2] > f_min), bool(F[2, 0] > f_min), bool(F[0, 1] >= f_min))]
    if chosen is None and rtol is not None:
        admissible = [
            i
            for i in range(3)
            if all(math.isfinite(F[n, i]) and F[n, i] >= f_min * (1 - rtol) for n in range(3))
        ]
        if admissible:
            chosen = min(admissible, key=lambda i: float(np.sum(F[:, i])))
    return chosen
