"""The follower's regressor and its base parameters (derive/model/regressor.py): the parameters the
joint's dynamics are linear in, for identification and adaptation."""

from __future__ import annotations

import casadi as ca

from ..model import regressor as reg
from ..model import symbols as S
from .common import ModelSX
from .convert import SympyToCasadi
from .spec import FunctionSpec, make_function


def build(m: ModelSX) -> list[FunctionSpec]:
    theta_ddot = ca.SX.sym("theta_ddot", 2)
    conv = SympyToCasadi({**m.bind, **{S.u[i]: theta_ddot[i] for i in range(2)}})
    Y = conv.matrix(reg.regressor().xreplace(m.numbers))
    pi_b = ca.DM(reg.base_parameters_of(m.p).reshape(-1, 1))
    names = ", ".join(reg.BASE_NAMES)
    return [
        make_function(
            "triad_regressor",
            [("theta", m.theta), ("theta_dot", m.theta_dot), ("theta_ddot", theta_ddot)],
            [("Y", Y)],
            f"Y_b: tau = Y_b(theta, theta_dot, theta_ddot) pi_b, 2x9 column-major, pi_b = ({names}): first "
            "moments m c (kg m) and inertia about the pivot (kg m^2), follower axes (eq. 5).",
        ),
        make_function(
            "triad_base_parameters",
            [],
            [("pi_b", ca.SX(pi_b))],
            "pi_b of the parameter file's follower, the order of triad_regressor's columns.",
        ),
    ]
