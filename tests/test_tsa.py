"""TSA equations: eq. 1 from the helix, h as the transmission, the stroke limit's pitch condition."""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from derive.model import comparison, tsa
from derive.model import symbols as S
from derive.params import stroke_limit_ratio


def test_string_length_is_helix_geometry(rng):
    """Independent: build the helix numerically (N turns of pitch q) and measure the string."""
    lu, rs = 0.0418, 2e-4
    f = sp.lambdify([S.theta_s], tsa.string_length().subs({S.l_u: lu, S.r_s: rs}))
    for theta in rng.uniform(1, 150, 20):
        ls = f(theta)
        turns = theta / (2 * math.pi)
        t = np.linspace(0, 1, 200001)   # polyline: chord error ~1e-8 relative
        pts = np.stack([rs * np.cos(2 * math.pi * turns * t), rs * np.sin(2 * math.pi * turns * t), ls * t], 1)
        length = np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))
        assert math.isclose(length, lu, rel_tol=1e-6)


def test_transmission_is_minus_derivative_and_power_balance(rng):
    """h = -dl_s/dtheta_s: the string's power f * contraction rate equals the motor's h f * theta_dot."""
    vals = {S.l_u: 0.0418, S.r_s: 2e-4}
    ls = sp.lambdify([S.theta_s], tsa.string_length().subs(vals))
    h = sp.lambdify([S.theta_s], tsa.transmission().subs(vals))
    for theta in rng.uniform(1, 170, 20):
        d = 1e-5
        fd = -(ls(theta + d) - ls(theta - d)) / (2 * d)
        assert math.isclose(h(theta), fd, rel_tol=1e-7)


def test_stroke_limit_is_where_pitch_reaches_2n_rs():
    l_min, theta_max = tsa.stroke_limit()
    for n in (2, 3, 4):
        vals = {S.l_u: 0.05, S.r_s: 1.5e-4, S.n_strings: n}
        lm, tm = float(l_min.subs(vals)), float(theta_max.subs(vals))
        pitch = 2 * math.pi * lm / tm                          # q = l_s / N
        assert math.isclose(pitch, 2 * n * 1.5e-4, rel_tol=1e-12)
        assert math.isclose(math.sqrt(0.05**2 - (tm * 1.5e-4) ** 2), lm, rel_tol=1e-12)  # on eq. 1
        assert math.isclose(lm / 0.05, stroke_limit_ratio(n), rel_tol=1e-12)


def test_performance_curves_are_consistent():
    """f_max * p_dot_max = tau_max * theta_dot_max (power conservation through the TSA)."""
    prod = sp.simplify(tsa.max_force() * tsa.max_stroke_velocity() - tsa.tau_max * tsa.omega_max)
    assert prod.subs({S.l_u: 0.04, S.contraction: 0.01}) == 0
    # Leadscrew without friction is ideal: f * lead/(2pi) = tau.
    ideal = comparison.leadscrew_max_force().subs(comparison.mu, 0) * comparison.lead / (2 * sp.pi)
    assert sp.simplify(ideal - tsa.tau_max) == 0
