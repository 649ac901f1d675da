"""sin and cos of a joint angle as polynomials on a known range: no libm trigonometry in the step.

The controller evaluates the model only where the joint is: |theta_i| beyond the joint-angle fault
limit ends the step in a fault (bit 1) whatever the model says there, so the model's sin and cos need
to hold on |theta| <= 1.05 limit only (plant_numbers.cascade_trig_reach; the feedforward's, at the
setpoint, plant_numbers.trig_range). On that range

    sin x = x (1 - x^2/3! + x^4/5! - ...)      the Taylor polynomial of odd degree n, Horner in x^2
    cos x = sqrt(1 - sin^2 x)                  (|x| < pi/2)

with the remainder of an alternating series, |x|^(n+2) / (n+2)!, below a chosen tolerance: 1e-8 for
the feedforward (a rate command resolves far less), the bundle's rounding (2^-56 in double, 2^-26 in
float) for the cascade, where the polynomial then equals libm's sin to rounding. cos from sin errs by
the sin's error times tan x: for the cascade's ranges (at most TRIG_LIMIT = 1.4 rad, tan 1.4 = 5.8) a
few units in the last place. A libm sincos costs about 97 instructions per angle (x86-64 glibc); with
the polynomials, clamp included, triad_cascade and its two sincos calls (404 + 194 instructions) became
436.
"""

from __future__ import annotations

import math

import casadi as ca
import sympy as sp

from . import symbols as S

FEEDFORWARD_TOLERANCE = 1e-8
CASCADE_TOLERANCE = 2.0**-56  # a quarter of the double's unit roundoff: the remainder below rounding
# The same for each precision the bundle is generated in: a float bundle's polynomials stop at the float's
# rounding (2^-26, a quarter of its unit roundoff), four Horner steps fewer per angle on the paper's range.
CASCADE_TOLERANCES = {"double": CASCADE_TOLERANCE, "float": 2.0**-26}


def taylor_degree(angle_range: float, tol: float) -> int:
    """The least odd degree of sin's Taylor polynomial whose remainder on |x| <= angle_range is
    below tol (|x|^(n+2) / (n+2)!, the first omitted term of an alternating series). cos from it,
    sqrt(1 - s^2), errs by at most tol tan(angle_range)."""
    n = 1
    while angle_range ** (n + 2) / math.factorial(n + 2) >= tol:
        n += 2
    return n


def taylor_sin_cos(x: ca.SX, sin_degree: int) -> tuple[ca.SX, ca.SX]:
    """sin x as its Taylor polynomial of the given degree, in Horner form in x^2,
    sin x = x (1 + x^2 (-1/3! + x^2 (1/5! - ...))), and cos x = sqrt(1 - sin^2 x) (|x| < pi/2)."""
    x2 = x * x
    acc = ca.SX((-1) ** (sin_degree // 2) / math.factorial(sin_degree))
    for k in range(sin_degree - 2, 0, -2):
        acc = (-1) ** (k // 2) / math.factorial(k) + x2 * acc
    s = x * acc
    return s, ca.sqrt(1 - s * s)


def joint_trig(theta: ca.SX, angle_range: float, tol: float, clamp: bool = True) -> dict[sp.Expr, ca.SX]:
    """sin(theta_i), cos(theta_i) of the derivation (SymPy) -> their polynomials in the SX angles theta,
    to hold on |theta_i| <= angle_range to tol: what SympyToCasadi puts in their place.

    ``clamp``: the angle clamped to +-angle_range first: an angle past it (which the step faults on) gives
    the model at the range's edge, not a polynomial far from its range, and 1 - s^2 stays positive for
    every input (make prove's interval analysis, which runs the joint angles to twice the fault limit).
    Without it the caller clamps (the feedforward's setpoint)."""
    degree = taylor_degree(angle_range, tol)
    out: dict[sp.Expr, ca.SX] = {}
    for i in range(2):
        x = ca.fmin(ca.fmax(theta[i], -angle_range), angle_range) if clamp else theta[i]
        out[sp.sin(S.theta[i])], out[sp.cos(S.theta[i])] = taylor_sin_cos(x, degree)
    return out
