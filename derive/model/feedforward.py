"""Beyond the paper: model-based motor feedforward, from the same derivation.

The paper's C4 moves a motor only once a tension error has built up. Along the
setpoint (q, qd, qdd) the model already says where each string must be:

    f   = F(tau(q, qd, qdd), q)[:, selected]     C2 (eq. 5) and C3 (eq. 6, lines 1-7) at the setpoint
    l_n = lambda_n(q) - f_n / K_L                eq. 4, and eq. 7's tension K_L (lambda - l_s) = f

and eq. 1 turns that length's rate into a motor rate: d l_s / dt = -h theta_s_dot, so

    theta_s_dot_n = -(d l_n / dt) / h(l_n),   h(l) = r_s sqrt(l_u^2 - l^2) / l   (eq. 7, eq. 1 inverted)

In current mode the feedforward is the motor current that drives that rate against the
string (eq. 8), K_t I = J theta_s_ddot + h f, plus a motor rate loop J b (theta_s_dot -
omega_encoder) of bandwidth b = rate_bandwidth(p): a current-driven motor has no velocity
loop of its own (the paper's current-mode C4 leaves it undamped), and the loop also takes
up the Coulomb friction.

The generated functions (one per column of F, ``triad_feedforward_col1..3``) return the
target lengths, h at them and the tensions; the controller takes the rates as backward
differences over one control period (the setpoint carries no jerk). h is evaluated at
the target length, not at the measured motor angle: its error is then r_s's alone, not
r_s^2's and l_s's. Guards, in the controller: below h_min (the transmission at one
radian of twist, near an unwound string) the rate is 0; it is clamped to the motor's
omega_s (in velocity mode together with the rest of C4's command); a non-finite term
leaves C4's command at 0 like any other.

The joint angles' sin is a Taylor polynomial and cos = sqrt(1 - sin^2), accurate to 1e-8 on
|q| <= trig_range(p) (the joint-angle fault limit with 5 % margin; the controller clamps
the setpoint there before the call): the feedforward costs no libm trigonometry.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import casadi as ca
import sympy as sp

from . import symbols as S

if TYPE_CHECKING:
    from ..params import Params

TRIG_TOLERANCE = 1e-8  # of the sin/cos polynomials: far below what a rate feedforward resolves


def taylor_sin_cos(x: ca.SX, sin_degree: int) -> tuple[ca.SX, ca.SX]:
    """sin x as its Taylor polynomial of the given degree, in Horner form in x^2,
    sin x = x (1 + x^2 (-1/3! + x^2 (1/5! - ...))), and cos x = sqrt(1 - sin^2 x) (|x| < pi/2)."""
    x2 = x * x
    acc = ca.SX((-1) ** (sin_degree // 2) / math.factorial(sin_degree))
    for k in range(sin_degree - 2, 0, -2):
        acc = (-1) ** (k // 2) / math.factorial(k) + x2 * acc
    s = x * acc
    return s, ca.sqrt(1 - s * s)


def trig_symbols() -> tuple[dict[sp.Expr, sp.Symbol], list[sp.Symbol], list[sp.Symbol]]:
    """Placeholders for sin(theta_i), cos(theta_i): the model is polynomial in them."""
    s = list(sp.symbols("sin_theta_1 sin_theta_2", real=True))
    c = list(sp.symbols("cos_theta_1 cos_theta_2", real=True))
    subs = {}
    for i in range(2):
        subs[sp.sin(S.theta[i])] = s[i]
        subs[sp.cos(S.theta[i])] = c[i]
    return subs, s, c


def taylor_degree(angle_range: float, tol: float = TRIG_TOLERANCE) -> int:
    """The least odd degree of sin's Taylor polynomial whose remainder on |x| <= angle_range is
    below tol (|x|^(n+2) / (n+2)!, the first omitted term of an alternating series). cos from it,
    sqrt(1 - s^2), errs by at most tol tan(angle_range)."""
    n = 1
    while angle_range ** (n + 2) / math.factorial(n + 2) >= tol:
        n += 2
    return n


def string_targets(
    p: Params, lam: ca.SX, tensions: list[ca.SX], h_of_length: Callable[[ca.SX], ca.SX]
) -> tuple[ca.SX, ca.SX]:
    """(l_n = lambda_n - f_n / K_L (m), h(l_n) (m/rad, 0 where no twist gives the length: at or
    past l_u, or at (nearly) no length, which only absurd setpoints ask for)) for one column's
    tensions along the setpoint; finite for every finite input."""
    lu, lo = p.string.unwound_length, min_length(p)
    length, h = [], []
    for n in range(3):
        l_n = lam[n] - tensions[n] / p.string.stiffness
        # h_of_length at max(l_n, lo): the value at l_n where the guard holds, and no division by a length
        # near 0 evaluated where it does not (CasADi computes both branches of an if_else).
        h.append(ca.if_else(ca.logic_and(l_n > lo, l_n < lu), h_of_length(ca.fmax(l_n, lo)), 0))
        length.append(l_n)
    return ca.vertcat(*length), ca.vertcat(*h)


def min_length(p: Params) -> float:
    """m: the shortest string length the model's h is evaluated at, 1e-3 l_u (far below the stroke limit's:
    only a corrupt reading or an absurd setpoint asks for less)."""
    return 1e-3 * p.string.unwound_length
