"""TSA equations: eq. 1 from the helix, h as the transmission, the stroke limit's pitch condition."""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

from derive.model import comparison, tsa
from derive.model import symbols as S
from derive.params import load, stroke_limit_ratio


def test_string_length_is_helix_geometry(rng):
    """Independent: build the helix numerically (N turns of pitch q) and measure the string."""
    lu, rs = 0.0418, 2e-4
    f = sp.lambdify([S.theta_s], tsa.string_length().subs({S.l_u: lu, S.r_s: rs}))
    for theta in rng.uniform(1, 150, 20):
        ls = f(theta)
        turns = theta / (2 * math.pi)
        t = np.linspace(0, 1, 200001)  # polyline: chord error ~1e-8 relative
        pts = np.stack(
            [rs * np.cos(2 * math.pi * turns * t), rs * np.sin(2 * math.pi * turns * t), ls * t], 1
        )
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
        assert math.isclose(h(theta), fd, rel_tol=1e-7, abs_tol=1e-11)  # FD rounding: eps l_s / d ~ 1e-12 m


def test_stroke_limit_is_where_pitch_reaches_2n_rs():
    l_min, theta_max = tsa.stroke_limit()
    for n in (2, 3, 4):
        vals = {S.l_u: 0.05, S.r_s: 1.5e-4, S.n_strings: n}
        lm, tm = float(l_min.subs(vals)), float(theta_max.subs(vals))
        pitch = 2 * math.pi * lm / tm  # q = l_s / N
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


PROBE = r"""
#include "tsa_plant.h"
/* One motor update of the plant (current mode), exposed for the test. */
int probe_motor(const double p[7], double theta_s, double omega, double force, double current, double h,
                double dt, double out[2]) {
    tsa_plant_config c = {p[0], p[1], p[2], p[3], p[4], p[5], p[6], 0.0, 0.0, 0.0, 0, 0};
    tsa_plant_state x;
    memset(&x, 0, sizeof x);
    x.theta_s[0] = theta_s; x.omega[0] = omega; x.force[0] = force;
    tsa_plant_motor_update(&c, &x, 0, current, h, dt);
    out[0] = x.omega[0]; out[1] = x.theta_s[0];
    (void)tsa_plant_substep; (void)tsa_plant_eval;     /* the header's other functions */
    return 0;
}
"""


def test_plant_motor_update_follows_the_derived_eq8(tmp_path, rng):
    """The plant's hand-written motor update (templates/plant/tsa_plant.h.jinja) against eq. 8 as derived
    (derive.model.tsa.motor_acceleration, h from eq. 7): away from the limits, sticking and the hard stop,
    one explicit step is omega_1 = omega_0 + dt omega_dot, theta_s1 = theta_s0 + dt omega_1 (current mode)."""
    import ctypes

    import pytest

    from validate.loop import clib

    from .conftest import PARAMS, ROOT

    p = load(PARAMS / "paper.toml")
    mo = p.motor
    src = tmp_path / "probe.c"
    src.write_text("#include <string.h>\n" + PROBE)
    lib = ctypes.CDLL(str(clib.build_shared(ROOT / "generated" / "plant", sources=[src], name="probe")))
    D = ctypes.c_double
    lib.probe_motor.argtypes = [ctypes.POINTER(D)] + [D] * 6 + [ctypes.POINTER(D)]
    w, ts, f, i_m = sp.symbols("w ts f i_m")
    nums = {k: v for k, v in S.values(p).items()}
    acc = sp.lambdify(
        (ts, w, f, i_m), tsa.motor_acceleration(ts, w, f, mo.torque_constant * i_m).xreplace(nums)
    )
    h_of = sp.lambdify(ts, tsa.transmission(ts).xreplace(nums))
    cfg = (D * 7)(
        mo.inertia, mo.coulomb_friction, mo.torque_constant, 1e9, 1e12, 1e9, 1e9
    )  # limits out of reach
    dt, checked = 1e-5, 0
    for _ in range(200):
        theta_s, omega = rng.uniform(5.0, 60.0), rng.choice([-1, 1]) * rng.uniform(5.0, 50.0)
        force, current = rng.uniform(0.0, 20.0), rng.uniform(-2.0, 2.0)
        h = float(h_of(theta_s))
        out = (D * 2)()
        lib.probe_motor(cfg, theta_s, omega, force, current, h, dt, out)
        w1 = omega + dt * float(acc(theta_s, omega, force, current))
        if w1 * omega <= 0:
            continue  # friction would stop it: Karnopp, not eq. 8
        assert out[0] == pytest.approx(w1, rel=1e-12, abs=1e-12)
        assert out[1] == pytest.approx(theta_s + dt * w1, rel=1e-12)
        checked += 1
    assert checked > 150
