"""The plant's joint under string tensions (host code: the harness and the plant FMU)."""

from __future__ import annotations

import casadi as ca
import sympy as sp

from ..model import symbols as S
from ..params import Params
from .common import ModelSX
from .convert import SympyToCasadi
from .spec import FunctionSpec, make_function

# The run-time parameters of triad_plant_parametric, in order (validate montecarlo): the strings
# (K_L N/m, r_s m, l_u m) and the follower (m kg, rho m, inertia about the centre of mass kg m^2).
PLANT_PARAMETERS = (
    "K_L",
    "r_s",
    "l_u",
    "m",
    "rho_1",
    "rho_2",
    "rho_3",
    "I_11",
    "I_22",
    "I_33",
    "I_12",
    "I_13",
    "I_23",
)
_PLANT_SYMBOLS = (S.K_L, S.r_s, S.l_u, S.m, *S.rho, S.I11, S.I22, S.I33, S.I12, S.I13, S.I23)


def plant_parameters(p: Params) -> list[float]:
    """The parameter file's values of PLANT_PARAMETERS."""
    v = S.values(p)
    return [float(v[s]) for s in _PLANT_SYMBOLS]


def _parametric(m: ModelSX) -> tuple[ca.SX, ...]:
    """D, the bias torque, J_Lambda, Lambda, l_s, h with PLANT_PARAMETERS as a run-time vector (the rest
    folded in)."""
    par = ca.SX.sym("plant", len(_PLANT_SYMBOLS))
    bind = dict(m.bind)
    for i, sym in enumerate(_PLANT_SYMBOLS):
        bind[sym] = par[i]
    numbers = {k: sp.Float(v) for k, v in S.values(m.p).items() if k not in _PLANT_SYMBOLS}
    conv = SympyToCasadi(bind)

    def c(mat: sp.Matrix) -> ca.SX:
        return conv.matrix(mat.xreplace(numbers))

    mod = m.model
    return (
        par,
        c(mod.mass),
        c(mod.bias),
        c(mod.jacobian),
        c(mod.string_lengths),
        conv(mod.string_length.xreplace(numbers)),
        conv(mod.transmission.xreplace(numbers)),
    )


def solve_mass(D: ca.SX, rhs: ca.SX) -> ca.SX:
    """D^-1 rhs for the 2 x 2 mass matrix, by its adjugate: the plant's one solve (eq. 5 for theta_ddot)."""
    det = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
    return ca.vertcat(D[1, 1] * rhs[0] - D[0, 1] * rhs[1], -D[1, 0] * rhs[0] + D[0, 0] * rhs[1]) / det


def forward_dynamics(D: ca.SX, bias: ca.SX, J: ca.SX, force: ca.SX) -> ca.SX:
    """theta_ddot of eq. 5 under string tensions f: D theta_ddot = -J_Lambda f - h, h = C theta_dot + G the
    model's bias torque (derive/model/dynamics.py)."""
    return solve_mass(D, -J @ force - bias)


def build(m: ModelSX) -> list[FunctionSpec]:
    D, theta, theta_dot, force = m.D, m.theta, m.theta_dot, m.force
    theta_ddot = forward_dynamics(D, m.bias, m.J, force)
    # Fused: tensions of eq. 7 with the saturation in both places (errata k),
    # f_n = intact_n K_L max(0, lambda_n - l_s(theta_s,n)), and the joint's response to them.
    theta_s3, intact = ca.SX.sym("theta_s", 3), ca.SX.sym("intact", 3)
    ls3 = ca.vertcat(*[ca.substitute(m.l_s, m.theta_s, theta_s3[n]) for n in range(3)])
    h3 = ca.vertcat(*[ca.substitute(m.h, m.theta_s, theta_s3[n]) for n in range(3)])
    tension = intact * m.p.string.stiffness * ca.fmax(0, m.lam - ls3)
    theta_ddot_plant = ca.substitute(theta_ddot, force, tension)
    par, D_p, bias_p, J_p, lam_p, ls_p, h_p = _parametric(m)
    qdd_p = forward_dynamics(D_p, bias_p, J_p, force)
    ls3_p = ca.vertcat(*[ca.substitute(ls_p, m.theta_s, theta_s3[n]) for n in range(3)])
    h3_p = ca.vertcat(*[ca.substitute(h_p, m.theta_s, theta_s3[n]) for n in range(3)])
    tension_p = intact * par[0] * ca.fmax(0, lam_p - ls3_p)
    return [
        make_function(
            "triad_plant_parametric",
            [
                ("theta", theta),
                ("theta_dot", theta_dot),
                ("theta_s", theta_s3),
                ("intact", intact),
                ("plant", par),
            ],
            [
                ("theta_ddot", ca.substitute(qdd_p, force, tension_p)),
                ("force", tension_p),
                ("h", h3_p),
                ("lambda", lam_p),
            ],
            "triad_plant with the strings and the follower as run-time inputs, plant = (K_L N/m, r_s m, l_u "
            "m, m kg, rho_1..3 m, I_11 I_22 I_33 I_12 I_13 I_23 kg m^2): one build for every sample of "
            "validate montecarlo.",
        ),
        make_function(
            "triad_mass_parametric",
            [("theta", theta), ("plant", par)],
            [("D", D_p)],
            "D(theta) for run-time plant parameters (as triad_plant_parametric), kg m^2.",
        ),
        make_function(
            "triad_external_acceleration",
            [("theta", theta), ("tau_ext", m.tau)],
            [("theta_ddot", solve_mass(D, m.tau))],
            "Plant: the joint acceleration D^-1 tau_ext (rad/s^2) an external torque tau_ext (N m) adds "
            "(the harness's pushes and loads).",
        ),
        make_function(
            "triad_forward_dynamics",
            [("theta", theta), ("theta_dot", theta_dot), ("force", force)],
            [("theta_ddot", theta_ddot)],
            "Plant: theta_ddot = D^-1 (-J_Lambda f - C theta_dot - G), rad/s^2.",
        ),
        make_function(
            "triad_plant",
            [("theta", theta), ("theta_dot", theta_dot), ("theta_s", theta_s3), ("intact", intact)],
            [("theta_ddot", theta_ddot_plant), ("force", tension), ("h", h3), ("lambda", m.lam)],
            "Plant, fused: tensions K_L max(0, lambda - l_s) (N, 0 where intact = 0), joint theta_ddot "
            "(rad/s^2), transmissions h (m), lambda (m).",
        ),
    ]
