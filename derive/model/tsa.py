"""Twisted string actuator: eq. 1 from the helix geometry, the stroke limit
(eq. 2, derived from the helix-pitch condition), h and k of eq. 7, the motor
state space of eq. 7-8, and the performance curves of eq. 13-14.

Helix model: n strings twisted by the motor angle theta_s form N = theta_s/(2 pi)
turns of pitch q on a helix of radius r_s. The bundle length is l_s = N q and
each string's length is l_u = N sqrt(q^2 + (2 pi r_s)^2).

Each derivation is a pure function of its symbolic arguments, solved once per process (lru_cache):
every parameter file substitutes its numbers into the same expressions.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from . import symbols as S

q_pitch = sp.Symbol("q", positive=True)
tau_max, omega_max = sp.symbols("tau_max thetadot_max", positive=True)


def _helix_length_relation() -> sp.Expr:
    """l_u^2 - l_s^2 - theta_s^2 r_s^2 after eliminating the pitch q from the helix model."""
    l_s = sp.Symbol("l_s", positive=True)
    turns = S.theta_s / (2 * sp.pi)
    q = l_s / turns  # l_s = N q
    return sp.expand(S.l_u**2 - (turns * sp.sqrt(q**2 + (2 * sp.pi * S.r_s) ** 2)) ** 2), l_s


@cache
def string_length(theta_s: sp.Expr = S.theta_s) -> sp.Expr:
    """l_s(theta_s) = sqrt(l_u^2 - theta_s^2 r_s^2) (eq. 1), solved from the helix model."""
    relation, l_s = _helix_length_relation()
    (solution,) = [s for s in sp.solve(relation, l_s) if s.could_extract_minus_sign() is False]
    return solution.subs(S.theta_s, theta_s)


@cache
def stroke_limit() -> tuple[sp.Expr, sp.Expr]:
    """(l_min, theta_s at l_min): the helix stops being geometric once its pitch q falls
    below 2 n r_s (4 r_s for two strings). With q = 2 pi l_s / theta_s and eq. 1,
    l_u^2 = l_s^2 (1 + (2 pi r_s / q)^2), so l_min = l_u / sqrt(1 + (pi/n)^2)."""
    l_s = sp.Symbol("l_s", positive=True)
    theta_at = 2 * sp.pi * l_s / q_pitch
    eq = sp.Eq(S.l_u**2, l_s**2 + theta_at**2 * S.r_s**2)
    (l_min,) = sp.solve(eq.subs(q_pitch, 2 * S.n_strings * S.r_s), l_s)
    theta_max = sp.simplify(theta_at.subs({q_pitch: 2 * S.n_strings * S.r_s, l_s: l_min}))
    return sp.simplify(l_min), theta_max


@cache
def transmission(theta_s: sp.Expr = S.theta_s) -> sp.Expr:
    """h(theta_s) = -d l_s / d theta_s = theta_s r_s^2 / sqrt(l_u^2 - theta_s^2 r_s^2) (eq. 7):
    load torque on the motor per newton of tension, and contraction rate per motor rate."""
    return sp.simplify(-sp.diff(string_length(S.theta_s), S.theta_s)).subs(S.theta_s, theta_s)


def elongation(theta_s: sp.Expr, lam: sp.Expr) -> sp.Expr:
    """k(theta_s, theta) = lambda_n(theta) - l_s(theta_s) (eq. 7): positive when the string is stretched."""
    return lam - string_length(theta_s)


def tension(theta_s: sp.Expr, lam: sp.Expr) -> sp.Expr:
    """y = K_L sat_0^inf k (eq. 7): a slack string pulls nothing."""
    return S.K_L * sp.Max(0, elongation(theta_s, lam))


def motor_acceleration(theta_s: sp.Expr, omega: sp.Expr, force: sp.Expr, motor_torque: sp.Expr) -> sp.Expr:
    """x2_dot of eq. 7 with the saturated tension in the load torque (errata k):
    J omega_dot = tau_m - h(theta_s) f - C sgn(omega)."""
    return (motor_torque - transmission(theta_s) * force - S.C_m * sp.sign(omega)) / S.J_m


def contraction(theta_s: sp.Expr = S.theta_s) -> sp.Expr:
    """p = l_u - l_s(theta_s), the TSA contraction ("k(theta)" of eq. 13)."""
    return S.l_u - string_length(theta_s)


@cache
def angle_at_contraction(p: sp.Expr = S.contraction) -> sp.Expr:
    """k^-1(p) of eq. 13: the non-negative motor angle with contraction p."""
    (sol,) = [
        s
        for s in sp.solve(sp.Eq(contraction(S.theta_s), p), S.theta_s)
        if s.could_extract_minus_sign() is False
    ]
    return sp.simplify(sol)


@cache
def force_per_torque(p: sp.Expr = S.contraction) -> sp.Expr:
    """f(p) = 1 / h(k^-1(p)) (eq. 13): tension per newton-metre of motor torque at contraction p."""
    return sp.simplify(1 / transmission(angle_at_contraction(p)))


def max_force(p: sp.Expr = S.contraction) -> sp.Expr:
    """f_max(p) = f(p) tau_max (eq. 13)."""
    return force_per_torque(p) * tau_max


@cache
def max_stroke_velocity(p: sp.Expr = S.contraction) -> sp.Expr:
    """p_dot_max(p) = h(k^-1(p)) theta_dot_max (eq. 14): contraction rate at full motor speed."""
    return sp.simplify(transmission(angle_at_contraction(p)) * omega_max)


@cache
def motor_angle_at_length(l_s: sp.Expr) -> sp.Expr:
    """theta_s(l_s) = sqrt(l_u^2 - l_s^2) / r_s: eq. 1 inverted on the wound branch theta_s >= 0."""
    (solution,) = [
        s
        for s in sp.solve(sp.Eq(string_length(S.theta_s), S.l_s), S.theta_s)
        if s.subs({S.l_u: 2, S.l_s: 1, S.r_s: 1}) > 0
    ]
    return solution.subs(S.l_s, l_s)


@cache
def transmission_at_length(l_s: sp.Expr = None) -> sp.Expr:
    """h as a function of the string length, h(theta_s(l_s)) = r_s sqrt(l_u^2 - l_s^2) / l_s
    (eq. 7 with eq. 1 inverted). Evaluated at a length known from the geometry and the
    tension, its error is r_s's alone; at a motor angle it is r_s^2's (and l_s's)."""
    l_s = S.l_s if l_s is None else l_s
    return sp.simplify(transmission(motor_angle_at_length(S.l_s))).subs(S.l_s, l_s)
