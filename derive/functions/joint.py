"""The joint's model: Lambda, J_Lambda, D, C, G, inverse dynamics and the force matrix (eq. 3-6)."""

from __future__ import annotations

import casadi as ca

from ..model import allocation
from .common import ModelSX
from .spec import FunctionSpec, guarded_divide, make_function


def force_matrix(m: ModelSX, tau_in: ca.SX, f_min: ca.SX | float | None = None) -> tuple[ca.SX, ca.SX]:
    """C3 (eq. 6): the 3x3 force matrix for the torque ``tau_in`` and each column's 2x2 determinant,
    with the file's f_min or the given one (a number or a symbol: online f_min)."""
    f_min = m.p.string.f_min if f_min is None else f_min
    cols = allocation.force_columns(m.J, tau_in, f_min)
    F = allocation.force_matrix_entries(m.J, tau_in, f_min, columns=cols, divide=guarded_divide)
    return ca.vertcat(*[ca.horzcat(*row) for row in F]), ca.vertcat(*[det for _, det in cols])


def build(m: ModelSX) -> list[FunctionSpec]:
    theta, theta_dot, u = m.theta, m.theta_dot, m.u
    F_tau, det_tau = force_matrix(m, m.tau)
    return [
        make_function(
            "triad_lambda",
            [("theta", theta)],
            [("lambda", m.lam)],
            "Lambda(theta): string lengths top, left, right in m (eq. 3-4).",
        ),
        make_function(
            "triad_jacobian",
            [("theta", theta)],
            [("J", m.J)],
            "J_Lambda(theta): 2x3, (i, n) = d lambda_n / d theta_i, column-major, m/rad (eq. 6).",
        ),
        make_function(
            "triad_mass", [("theta", theta)], [("D", m.D)], "D(theta): 2x2 joint mass matrix, kg m^2 (eq. 5)."
        ),
        make_function(
            "triad_coriolis",
            [("theta", theta), ("theta_dot", theta_dot)],
            [("C", m.C)],
            "C(theta, theta_dot): 2x2 Coriolis matrix from Christoffel symbols, kg m^2/s (eq. 5).",
        ),
        make_function(
            "triad_gravity", [("theta", theta)], [("G", m.G)], "G(theta): gravity torque, N m (eq. 5)."
        ),
        make_function(
            "triad_inverse_dynamics",
            [("theta", theta), ("theta_dot", theta_dot), ("u", u)],
            [("tau", m.tau_id)],
            "C2: tau = D u + C theta_dot + G, N m (eq. 5).",
        ),
        make_function(
            "triad_force_matrix",
            [("theta", theta), ("tau", m.tau)],
            [("F", F_tau), ("det", det_tau)],
            "C3: force matrix F(tau, theta), 3x3 column-major, N; det of each column's 2x2 system, m^2 (eq. "
            "6).",
        ),
    ]
