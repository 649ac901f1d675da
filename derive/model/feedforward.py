"""Beyond the paper: model-based motor feedforward, from the same derivation.

The paper's C4 moves a motor only once a tension error has built up. Along the
setpoint (q, qd, qdd) the model already says where each string must be:

    f   = F(tau(q, qd, qdd), q)[:, selected]     C2 (eq. 5) and C3 (eq. 6, lines 1-7) at the setpoint
    l_n = lambda_n(q) - f_n / K_L                eq. 4, and eq. 7's tension K_L (lambda - l_s) = f

and eq. 1 turns that length's rate into a motor rate: d l_s / dt = -h theta_s_dot, so

    theta_s_dot_n = -(d l_n / dt) / h(l_n),   h(l) = r_s sqrt(l_u^2 - l^2) / l   (eq. 7, eq. 1 inverted)

In current mode the feedforward is the motor current that drives that rate against the
string and the motor's Coulomb friction (eq. 7-8 solved for the current), K_t I = J theta_s_ddot
+ h f + C sgn(theta_s_dot), the sign ramped linearly over |theta_s_dot| < FF_FRICTION_RAMP
(derive/constants.py) so that a setpoint at rest does not flip it, plus a motor rate loop J b (theta_s_dot -
omega_encoder) of bandwidth b = rate_bandwidth(p): a current-driven motor has no velocity
loop of its own (the paper's current-mode C4 leaves it undamped), and the loop also takes
up the Coulomb friction. Where C4 damps the motor itself, k_w (omega_encoder - omega_kin) with
omega_kin = -(J_Lambda theta_dot)_n / h the rate at constant tension, the feedforward adds
k_w (d f_n / dt) / (K_L h(l_n)): d l_n / dt = d lambda_n / dt - (d f_n / dt) / K_L, and without
the second part the damping brakes every change of tension the setpoint asks for.

The generated functions (one per column of F, ``triad_feedforward_col1..3``) return the
target lengths, h at them and the tensions; the controller takes the rates as backward
differences over one control period (the setpoint carries no jerk). h is evaluated at
the target length, not at the measured motor angle: its error is then r_s's alone, not
r_s^2's and l_s's. Guards, in the controller: below h_min (the transmission at one
radian of twist, near an unwound string) the rate is 0; it is clamped to the motor's
omega_s (in velocity mode together with the rest of C4's command); a non-finite term
leaves C4's command at 0 like any other.

The joint angles' sin is a Taylor polynomial and cos = sqrt(1 - sin^2) (derive/model/trig.py),
accurate to 1e-8 on |q| <= trig_range(p) (the joint-angle fault limit with 5 % margin; the
controller clamps the setpoint there before the call): the feedforward costs no libm trigonometry.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import casadi as ca

if TYPE_CHECKING:
    from ..params import Params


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
