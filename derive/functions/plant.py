"""The plant's joint under string tensions (host code: the harness and the plant FMU)."""

from __future__ import annotations

import casadi as ca

from .common import ModelSX
from .spec import FunctionSpec, make_function


def build(m: ModelSX) -> list[FunctionSpec]:
    D, theta, theta_dot, force = m.D, m.theta, m.theta_dot, m.force
    # D theta_ddot = -J f - C theta_dot - G, solved by the 2x2 inverse.
    rhs = -m.J @ force - m.C @ theta_dot - m.G
    det_D = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
    theta_ddot = ca.vertcat(D[1, 1] * rhs[0] - D[0, 1] * rhs[1], -D[1, 0] * rhs[0] + D[0, 0] * rhs[1]) / det_D
    # Fused: tensions of eq. 7 with the saturation in both places (errata k),
    # f_n = intact_n K_L max(0, lambda_n - l_s(theta_s,n)), and the joint's response to them.
    theta_s3, intact = ca.SX.sym("theta_s", 3), ca.SX.sym("intact", 3)
    ls3 = ca.vertcat(*[ca.substitute(m.l_s, m.theta_s, theta_s3[n]) for n in range(3)])
    h3 = ca.vertcat(*[ca.substitute(m.h, m.theta_s, theta_s3[n]) for n in range(3)])
    tension = intact * m.p.string.stiffness * ca.fmax(0, m.lam - ls3)
    theta_ddot_plant = ca.substitute(theta_ddot, force, tension)
    return [
        make_function("triad_forward_dynamics", [("theta", theta), ("theta_dot", theta_dot), ("force", force)],
                      [("theta_ddot", theta_ddot)],
                      "Plant: theta_ddot = D^-1 (-J_Lambda f - C theta_dot - G), rad/s^2."),
        make_function("triad_plant",
                      [("theta", theta), ("theta_dot", theta_dot), ("theta_s", theta_s3), ("intact", intact)],
                      [("theta_ddot", theta_ddot_plant), ("force", tension), ("h", h3), ("lambda", m.lam)],
                      "Plant, fused: tensions K_L max(0, lambda - l_s) (N, 0 where intact = 0), joint theta_ddot (rad/s^2), "
                      "transmissions h (m), lambda (m)."),
    ]
