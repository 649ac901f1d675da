"""Section V-A's performance curves (eq. 13-18): the TSA against a leadscrew and a direct
drive on the same motor, tau_max = stall torque, thetadot_max = max velocity (host code)."""

from __future__ import annotations

import casadi as ca

from ..model import comparison, tsa
from ..model import symbols as S
from .common import ModelSX
from .convert import SympyToCasadi
from .spec import FunctionSpec, make_function


def build(m: ModelSX) -> list[FunctionSpec]:
    p = m.p
    p_c = ca.SX.sym("p")
    d_m, lead, mu = ca.SX.sym("d_m"), ca.SX.sym("lead"), ca.SX.sym("mu")
    perf = SympyToCasadi(
        {
            **m.bind,
            tsa.tau_max: p.motor.stall_torque,
            tsa.omega_max: p.motor.max_velocity,
            S.contraction: p_c,
            comparison.d_m: d_m,
            comparison.lead: lead,
            comparison.mu: mu,
        }
    )
    tsa_perf = [perf(tsa.max_force()), perf(tsa.max_stroke_velocity())]
    screw = [perf(comparison.leadscrew_max_force()), perf(comparison.leadscrew_max_velocity())]
    direct = [perf(comparison.direct_drive_max_force()), perf(comparison.direct_drive_max_velocity())]
    return [
        make_function(
            "tsa_performance",
            [("p", p_c)],
            [("f_max", tsa_perf[0]), ("p_dot_max", tsa_perf[1])],
            "TSA at contraction p (m): f_max = tau_s / h (N), p_dot_max = h omega_s (m/s) (eq. 13-14).",
        ),
        make_function(
            "tsa_compare_leadscrew",
            [("d_m", d_m), ("lead", lead), ("mu", mu)],
            [("f_max", screw[0]), ("p_dot_max", screw[1])],
            "Leadscrew of pitch diameter d_m and lead (m), friction mu, on the same motor: f_max (N), "
            "p_dot_max (m/s) (eq. 15-16).",
        ),
        make_function(
            "tsa_compare_direct",
            [],
            [("f_max", direct[0]), ("p_dot_max", direct[1])],
            "Direct drive on the same motor: f_max (N), p_dot_max (m/s) at the follower anchor (eq. 17-18).",
        ),
    ]
