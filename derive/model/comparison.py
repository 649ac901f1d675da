"""Alternatives to the TSA of Section V-A: leadscrew (eq. 15-16) and direct drive
(eq. 17-18), derived from statics and kinematics."""

from __future__ import annotations

from functools import cache

import sympy as sp

from .kinematics import follower_anchor_distance
from .tsa import omega_max, tau_max

d_m, lead, mu = sp.symbols("d_m lambda_lead mu", positive=True)
force = sp.Symbol("f", positive=True)


@cache
def leadscrew_raising_torque(f: sp.Expr = force) -> sp.Expr:
    """|tau(f)| to raise a load f (eq. 15), from the force balance on the nut's thread,
    an incline of lead angle alpha with tan(alpha) = lead / (pi d_m) and friction mu:
    P = f (sin a + mu cos a) / (cos a - mu sin a) at the pitch radius, tau = P d_m / 2."""
    hyp = sp.sqrt(lead**2 + (sp.pi * d_m) ** 2)
    sin_a, cos_a = lead / hyp, sp.pi * d_m / hyp
    push = f * (sin_a + mu * cos_a) / (cos_a - mu * sin_a)
    return sp.simplify(push * d_m / 2)


@cache
def leadscrew_max_force() -> sp.Expr:
    """f_max = |f(tau_max)| (eq. 15): the raising-torque relation solved for f."""
    (sol,) = sp.solve(sp.Eq(leadscrew_raising_torque(force), tau_max), force)
    return sp.simplify(sol)


def leadscrew_max_velocity() -> sp.Expr:
    """p_dot_max = lead theta_dot_max / (2 pi) (eq. 16): one lead per revolution."""
    return lead * omega_max / (2 * sp.pi)


def direct_drive_max_force() -> sp.Expr:
    """f_max = tau_max / a (eq. 17), a = ||pivot -> follower anchor|| = sqrt(l_2^2 + r^2)."""
    return tau_max / follower_anchor_distance()


def direct_drive_max_velocity() -> sp.Expr:
    """p_dot_max = theta_dot_max a (eq. 18)."""
    return omega_max * follower_anchor_distance()
