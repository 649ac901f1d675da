"""The symbolic model: every expression the generated code needs, all parameters
symbolic (see :mod:`derive.model.symbols`). Built once per process."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from . import allocation, dynamics, kinematics, tsa
from . import symbols as S


@dataclass(frozen=True)
class SymbolicModel:
    """Lambda (3x1, eq. 4), J_Lambda (2x3, eq. 6), D, C (2x2), G (2x1), the joint's own torques
    (none in eq. 5), the bias torque C theta_dot + G + those and the inverse dynamics tau = D u +
    bias (eq. 5), the force matrix F (3x3, eq. 6), and the TSA's l_s, h (eq. 1, 7)."""

    string_lengths: sp.Matrix
    jacobian: sp.Matrix
    mass: sp.Matrix
    coriolis: sp.Matrix
    gravity: sp.Matrix
    joint_torque: sp.Matrix
    bias: sp.Matrix
    inverse_dynamics: sp.Matrix
    force_matrix: sp.Matrix
    string_length: sp.Expr
    transmission: sp.Expr
    follower: dynamics.FollowerKinematics


@lru_cache(maxsize=1)
def build() -> SymbolicModel:
    # lambda_n = sqrt(lambda_n^2) with the radicand expanded and trigonometrically simplified
    # (eq. 4's form): fewer operations than the norm of the raw transform chain.
    lam = kinematics.string_lengths_squared(S.theta).applyfunc(sp.sqrt)
    J = kinematics.jacobian(lam, S.theta)
    fk = dynamics.follower_kinematics(S.theta)
    # D depends on theta_2 only; reducing it (sin^2 = 1 - cos^2, exact) keeps C, its
    # derivative, and the generated code small (C: 4112 -> ~200 operations), with no
    # double angles: one sincos per joint angle in the generated code.
    D = dynamics.mass_matrix(fk).applyfunc(lambda e: kinematics.reduce_trig_squares(e, list(S.theta)))
    C = dynamics.coriolis_matrix(D)
    G = dynamics.gravity_vector(fk)
    joint = dynamics.joint_torque()
    bias = dynamics.bias_torque(C, G, joint)
    tau = dynamics.inverse_dynamics(D, bias)
    F = sp.Matrix(allocation.force_matrix_entries(J, S.tau, S.f_min))
    return SymbolicModel(lam, J, D, C, G, joint, bias, tau, F, tsa.string_length(), tsa.transmission(), fk)
