"""Follower dynamics by Euler-Lagrange (eq. 5), with a general centre of mass rho
(three components), a full inertia tensor and an arbitrary gravity vector.

    D(theta) theta_ddot + C(theta, theta_dot) theta_dot + G(theta) = tau

The paper drops rho_1, rho_2 and the off-diagonal inertia; this module keeps
them (the paper's forms are the special case checked in the errata).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from . import symbols as S
from .kinematics import rot_x, rot_y, translate


@dataclass(frozen=True)
class FollowerKinematics:
    """T^tau, its position p (pivot to centre of mass, base frame), J_v, J_omega and R = R_1 R_2."""

    transform: sp.Matrix
    position: sp.Matrix
    J_v: sp.Matrix
    J_omega: sp.Matrix
    rotation: sp.Matrix


def follower_kinematics(theta: sp.Matrix = S.theta) -> FollowerKinematics:
    """T^tau(theta) = R_1(theta_1) R_2(theta_2) P(l_2 e_z + rho); J_v = dp/dtheta;
    omega = theta_dot_1 e_y + theta_dot_2 R_1(theta_1) e_x, so J_omega = [e_y, R_1 e_x] (eq. 5)."""
    offset = sp.Matrix([0, 0, S.l2]) + S.rho
    t_tau = rot_y(theta[0]) * rot_x(theta[1]) * translate(*offset)
    position = t_tau[0:3, 3]
    J_v = position.jacobian(theta)
    r1 = rot_y(theta[0])[0:3, 0:3]
    J_omega = sp.Matrix.hstack(sp.Matrix([0, 1, 0]), r1 * sp.Matrix([1, 0, 0]))
    rotation = t_tau[0:3, 0:3]
    return FollowerKinematics(t_tau, position, J_v, J_omega, rotation)


def mass_matrix(fk: FollowerKinematics) -> sp.Matrix:
    """D(theta) = m J_v^T J_v + J_omega^T R I R^T J_omega (eq. 5), I about the centre of mass in follower
    axes."""
    world_inertia = fk.rotation * S.inertia * fk.rotation.T
    return S.m * fk.J_v.T * fk.J_v + fk.J_omega.T * world_inertia * fk.J_omega


def coriolis_matrix(
    D: sp.Matrix, theta: sp.Matrix = S.theta, theta_dot: sp.Matrix = S.theta_dot
) -> sp.Matrix:
    """C(theta, theta_dot) from the Christoffel symbols of the first kind (eq. 5):
    c_kj = sum_i 1/2 (d d_kj/d theta_i + d d_ki/d theta_j - d d_ij/d theta_k) theta_dot_i,
    so that C theta_dot is the Coriolis and centrifugal torque."""
    n = len(theta)
    dD = [D.diff(theta[i]) for i in range(n)]
    return sp.Matrix(
        n,
        n,
        lambda k, j: sum(
            sp.Rational(1, 2) * (dD[i][k, j] + dD[j][k, i] - dD[k][i, j]) * theta_dot[i] for i in range(n)
        ),
    )


def potential_energy(fk: FollowerKinematics) -> sp.Expr:
    """P(theta) = -m g . p(theta) for the gravity vector g in the base frame."""
    return -S.m * (S.gravity.T * fk.position)[0, 0]


def gravity_vector(fk: FollowerKinematics, theta: sp.Matrix = S.theta) -> sp.Matrix:
    """G(theta) = dP/dtheta (eq. 5), a 2x1 column."""
    P = potential_energy(fk)
    return sp.Matrix([P.diff(t) for t in theta])


def joint_torque(theta: sp.Matrix = S.theta, theta_dot: sp.Matrix = S.theta_dot) -> sp.Matrix:
    """The torques acting at the joint itself, beyond the follower's rigid body (a viscous damping
    B theta_dot, a spring in the cross): none in eq. 5, a 2x1 zero. The one place such a term is added; the
    plant, C2, the observer, the regressor's known torque and each segment of an arm take it from here
    (derive/model/README.md)."""
    return sp.zeros(2, 1)


def bias_torque(
    C: sp.Matrix, G: sp.Matrix, joint: sp.Matrix, theta_dot: sp.Matrix = S.theta_dot
) -> sp.Matrix:
    """h(theta, theta_dot) = C theta_dot + G + the joint's own torques (eq. 5): every joint torque but the
    inertial D theta_ddot, the plant's forward dynamics, C2 and the momentum observer's."""
    return C * theta_dot + G + joint


def inverse_dynamics(D: sp.Matrix, bias: sp.Matrix, u: sp.Matrix = S.u) -> sp.Matrix:
    """C2: tau = D(theta) u + h(theta, theta_dot) (Section II-B), h the bias torque C theta_dot + G."""
    return D * u + bias
