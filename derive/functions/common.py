"""The model's matrices as CasADi SX with one parameter file's numbers folded in."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy as sp

from ..model import SymbolicModel, build, trig
from ..model import symbols as S
from ..params import Params
from .convert import SympyToCasadi


@dataclass
class ModelSX:
    """Inputs (SX symbols) and the model's numeric matrices shared by every kind of function."""

    p: Params
    model: SymbolicModel
    theta: ca.SX
    theta_dot: ca.SX
    u: ca.SX
    tau: ca.SX
    force: ca.SX
    theta_s: ca.SX
    bind: dict
    numbers: dict
    lam: ca.SX
    J: ca.SX
    D: ca.SX
    C: ca.SX
    G: ca.SX
    joint_torque: ca.SX  # the joint's own torques (none in eq. 5)
    bias: ca.SX  # C theta_dot + G + joint_torque
    tau_id: ca.SX
    l_s: ca.SX
    h: ca.SX
    replace: dict  # sin(theta_i), cos(theta_i) -> their polynomials, or empty (libm's)
    trig_reach: float | None  # rad: where those polynomials hold

    def converter(self, sqrt_floor: float | None = None) -> SympyToCasadi:
        """SymPy -> SX with this model's bindings and its sin/cos of the joint angles."""
        return SympyToCasadi(self.bind, sqrt_floor=sqrt_floor, replace=self.replace)

    @classmethod
    def build(
        cls,
        p: Params,
        model: SymbolicModel | None = None,
        trig_reach: float | None = None,
        trig_tolerance: float = trig.CASCADE_TOLERANCE,
    ) -> ModelSX:
        """``trig_reach`` (rad): the joint angles' sin and cos as polynomials that equal libm's to rounding
        (``trig_tolerance``: the double's, or trig.CASCADE_TOLERANCES of another precision) on |theta_i| <=
        trig_reach (derive/model/trig.py); None: libm's sin and cos."""
        model = model or build()
        theta, theta_dot, u = ca.SX.sym("theta", 2), ca.SX.sym("theta_dot", 2), ca.SX.sym("u", 2)
        tau, force, theta_s = ca.SX.sym("tau", 2), ca.SX.sym("force", 3), ca.SX.sym("theta_s")
        bind = dict(S.values(p))
        bind.update({S.theta[i]: theta[i] for i in range(2)})
        bind.update({S.theta_dot[i]: theta_dot[i] for i in range(2)})
        bind.update({S.u[i]: u[i] for i in range(2)})
        bind.update({S.theta_s: theta_s})
        replace = {} if trig_reach is None else trig.joint_trig(theta, trig_reach, trig_tolerance)
        conv = SympyToCasadi(bind, replace=replace)
        # Substitute the numbers in SymPy first: its Add merges the numeric coefficients of
        # equal monomials (I_33 c s - I_22 c s -> (I_33 - I_22) c s), which CasADi would not.
        numbers = {k: sp.Float(v) for k, v in S.values(p).items()}

        def numeric(mat: sp.Matrix) -> ca.SX:
            return conv.matrix(mat.xreplace(numbers))

        return cls(
            p,
            model,
            theta,
            theta_dot,
            u,
            tau,
            force,
            theta_s,
            bind,
            numbers,
            numeric(model.string_lengths),
            numeric(model.jacobian),
            numeric(model.mass),
            numeric(model.coriolis),
            numeric(model.gravity),
            numeric(model.joint_torque),
            numeric(model.bias),
            numeric(model.inverse_dynamics),
            conv(model.string_length),
            conv(model.transmission),
            replace,
            trig_reach,
        )
