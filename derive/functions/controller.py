"""What one controller step evaluates: C2 + C3 fused with the fault checks' model tensions,
and the model-based feedforward along the setpoint (one function per column of F)."""

from __future__ import annotations

import casadi as ca
import sympy as sp

from ..model import allocation, feedforward, observer, plant_numbers, trig, tsa
from ..model import regressor as reg
from ..model import symbols as S
from . import adaptation
from .common import ModelSX
from .convert import SympyToCasadi
from .joint import force_matrix
from .spec import FunctionSpec, guarded_divide, make_function

# The functions the controller step calls, always with every argument and result pointer set
# (templates/c/tsa_controller.c.jinja): their C reads and writes without CasADi's NULL checks.
STEP_KERNELS = (
    "triad_cascade",
    "triad_cascade_observer",
    "triad_cascade_adapt",
    "triad_cascade_adapt_observer",
    "triad_adapt_regression",
    adaptation.NAME,
    *(f"triad_feedforward_col{col + 1}" for col in range(3)),
)


def _feedforward_targets(m: ModelSX, f_min: ca.SX, tau_offset: ca.SX) -> list[tuple[ca.SX, ...]]:
    """Per column of F: target string lengths, h at them and the tensions, along the setpoint (q, qd, qdd)
    at the controller's current f_min, with sin/cos of q as polynomials (derive/model/feedforward.py)."""
    p = m.p
    q, qd, qdd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2), ca.SX.sym("qdd", 2)
    sp_bind = {
        **S.values(p),
        **{S.theta_dot[i]: qd[i] for i in range(2)},
        **{S.u[i]: qdd[i] for i in range(2)},
    }
    # The caller clamps q to the reach (TSA_FF_REACH) before the call: no clamp in the function.
    sin_cos = trig.joint_trig(q, plant_numbers.trig_range(p), trig.FEEDFORWARD_TOLERANCE, clamp=False)
    sp_conv = SympyToCasadi(sp_bind, replace=sin_cos)

    def at_setpoint(mat: sp.Matrix) -> ca.SX:
        return sp_conv.matrix(mat.xreplace(m.numbers))

    J_sp, lam_sp = at_setpoint(m.model.jacobian), at_setpoint(m.model.string_lengths)
    cols_sp = allocation.force_columns(J_sp, at_setpoint(m.model.inverse_dynamics) + tau_offset, f_min)
    F_sp = allocation.force_matrix_entries(J_sp, None, f_min, columns=cols_sp, divide=guarded_divide)
    h_at_length = tsa.transmission_at_length(S.l_s).xreplace(m.numbers)
    targets: list[tuple[ca.SX, ...]] = []
    for col in range(3):
        tensions = [F_sp[n][col] for n in range(3)]
        length, h_l = feedforward.string_targets(
            p, lam_sp, tensions, lambda length: SympyToCasadi({S.l_s: length}, sqrt_floor=0.0)(h_at_length)
        )
        targets.append((q, qd, qdd, length, h_l, ca.vertcat(*tensions)))
    return targets


def clamped_string_length(m: ModelSX, motor_angle: ca.SX) -> ca.SX:
    """l_s(theta_s) of eq. 1 at a measured motor angle with its radicand l_u^2 - theta_s^2 r_s^2 clamped at 0.

    A reading beyond l_u / r_s (a corrupt encoder; the motor-angle check faults on it) would otherwise
    take the square root of a negative number; every reading where eq. 1 holds gives the same l_s."""
    length = m.model.string_length
    assert length.is_Pow and length.exp == sp.Rational(1, 2), length
    radicand = SympyToCasadi(m.bind)(length.base.xreplace(m.numbers))
    return ca.sqrt(ca.fmax(ca.substitute(radicand, m.theta_s, motor_angle), 0))


def motor_rate_reference(J: ca.SX, theta_dot: ca.SX, h: ca.SX, h_min: float) -> ca.SX:
    """The motor rates that keep every tension constant while the joint moves at theta_dot (C4's rate
    reference in current mode): l_s must follow lambda, and dl_s/dt = -h(theta_s) omega (eq. 1, 7), so
    omega_n = -(J_Lambda theta_dot)_n / h_n; 0 where h_n <= h_min (a nearly unwound string).
    J: 2 x 3 (J_Lambda transposed, as triad_jacobian), h: the three strings' transmissions."""
    lam_dot = ca.mtimes(J.T, theta_dot)
    # The division by max(h_n, h_min): h_n itself where the guard holds, never a zero or negative h evaluated
    # in the branch the if_else discards.
    return ca.vertcat(*[ca.if_else(h[n] > h_min, -lam_dot[n] / ca.fmax(h[n], h_min), 0) for n in range(3)])


def kinematic_motor_rate(m: ModelSX, motor_angle: ca.SX) -> ca.SX:
    """motor_rate_reference at the measured motor angles, h(theta_s) = theta_s r_s^2 / l_s(theta_s) with
    l_s^2 clamped below at feedforward.min_length^2 (a reading beyond the stroke limit, a motor-angle fault,
    would take the root of a negative or divide by 0; every reading within it gives the same h)."""
    floor = feedforward.min_length(m.p) ** 2
    h_sx = SympyToCasadi(m.bind, sqrt_floor=floor)(m.model.transmission)
    h = ca.vertcat(*[ca.substitute(h_sx, m.theta_s, motor_angle[n]) for n in range(3)])
    return motor_rate_reference(m.J, m.theta_dot, h, plant_numbers.h_min(m.p))


def build(m: ModelSX) -> list[FunctionSpec]:
    theta, theta_dot, u = m.theta, m.theta_dot, m.u
    F_id, det_id = force_matrix(m, m.tau_id)
    # Online f_min (Section V-C): the controller's current f_min is an input of what it evaluates.
    f_min = ca.SX.sym("f_min")
    # The multi-segment arm: the primary controller's coupling torque, added to C2's (the torque_offset API).
    tau_offset = ca.SX.sym("tau_offset", 2)
    # The model tensions K_L (lambda - l_s) of the load-cell and broken-string checks.
    motor_angle = ca.SX.sym("motor_angle", 3)
    ls_meas = ca.vertcat(*[clamped_string_length(m, motor_angle[n]) for n in range(3)])
    model_tension = m.p.string.stiffness * (m.lam - ls_meas)
    rate = kinematic_motor_rate(m, motor_angle) if m.p.control.output == "current" else None

    def cascade_outputs(tau_total: ca.SX) -> list[tuple[str, ca.SX]]:
        F_online, det_online = force_matrix(m, tau_total, f_min)
        out = [("tau", tau_total), ("F", F_online), ("det", det_online), ("tension_model", model_tension)]
        return out + ([("motor_rate", rate)] if rate is not None else [])

    rate_doc = ""
    if rate is not None:
        rate_doc = (
            ", and (current mode) the motor rates the joint's motion asks for, -(J_Lambda theta_dot)_n / "
            "h(motor_angle_n) (rad/s, 0 where h <= TSA_FF_H_MIN), the reference of C4's rate term"
        )
    inputs = [
        ("theta", theta),
        ("theta_dot", theta_dot),
        ("u", u),
        ("motor_angle", motor_angle),
        ("f_min", f_min),
        ("tau_offset", tau_offset),
    ]
    # The adaptation's torque Y_b(theta, theta_dot, u) (pi_hat - pi_file) inside the same function, so that it
    # shares the cascade's sines and cosines (one evaluation per angle and step instead of two).
    dpi = ca.SX.sym("dpi", 9)
    Y = m.converter().matrix(reg.regressor().xreplace(m.numbers))
    known = m.converter().matrix(reg.known_torque().xreplace(m.numbers))
    # The external-torque observer's terms (derive/model/observer.py): p = D theta_dot, and the integrand
    # tau_act + n with tau_act = -J_Lambda f measured through the load cells.
    model = m.model
    drift = m.converter().matrix(observer.momentum_drift(model.mass, model.bias).xreplace(m.numbers))
    force = ca.SX.sym("force", 3)
    observed = [("p", ca.mtimes(m.D, theta_dot)), ("rhs", -ca.mtimes(m.J, force) + drift)]
    specs = [
        make_function(
            "triad_cascade_observer",
            inputs + [("force", force)],
            cascade_outputs(m.tau_id + tau_offset) + observed,
            "triad_cascade with the external-torque observer's terms of triad_observer for the load cells' "
            "force (N), fused: one sin and cos per angle for both (the step with control.observer).",
        ),
        make_function(
            "triad_cascade_adapt_observer",
            inputs + [("dpi", dpi), ("force", force)],
            cascade_outputs(m.tau_id + tau_offset + ca.mtimes(Y, dpi)) + observed,
            "triad_cascade_adapt with the observer's terms, fused (control.adapt and control.observer).",
        ),
        make_function(
            "triad_adapt_regression",
            [("theta", theta), ("theta_dot", theta_dot), ("theta_ddot", u), ("force", force)],
            [("Y", Y), ("y", -ca.mtimes(m.J, force) - known)],
            "Beyond the paper: one recursive-least-squares step's data, fused: the regressor Y_b(theta, "
            "theta_dot, theta_ddot) of triad_regressor (2 x 9, column-major) and the torque the load cells "
            "measure, y = -J_Lambda f (N m, f the load cells' force in N; eq. 6's tau = -J_Lambda F), less "
            "the model's torque that is not the follower's inertia (0 for eq. 5).",
        ),
        make_function(
            "triad_observer",
            [("theta", theta), ("theta_dot", theta_dot), ("force", force)],
            observed,
            "Beyond the paper (Section V-E): the momentum observer's terms, p = D(theta) theta_dot (kg "
            "m^2/s) and tau_act + n = -J_Lambda f + D_dot theta_dot - C theta_dot - G (N m), whose integral "
            "p - p(0) follows without external torque. derive/model/observer.py.",
        ),
        make_function(
            "triad_controller_model",
            [("theta", theta), ("theta_dot", theta_dot), ("u", u)],
            [("tau", m.tau_id), ("F", F_id), ("det", det_id)],
            "C2 and C3 fused into one CSE'd function: tau (N m), F (N), det (m^2).",
        ),
        make_function(
            "triad_cascade",
            inputs,
            cascade_outputs(m.tau_id + tau_offset),
            "One controller step's model, fused: tau (N m), F (N), det (m^2) as triad_controller_model but "
            "for the controller's current f_min (N, online f_min) and with tau_offset (N m, the arm's "
            f"coupling torque) added to C2's tau, {'' if rate_doc else 'and '}the model tensions K_L (lambda "
            f"- l_s(motor_angle)) (N) of the fault checks{rate_doc}.",
        ),
        make_function(
            "triad_cascade_adapt",
            inputs + [("dpi", dpi)],
            cascade_outputs(m.tau_id + tau_offset + ca.mtimes(Y, dpi)),
            "triad_cascade with the online adaptation's torque Y_b(theta, theta_dot, u) dpi (N m) added to "
            "C2's tau, dpi = pi_hat - pi_b of the file (triad_regressor's order): the adaptation's step.",
        ),
        *[
            make_function(
                f"triad_feedforward_col{col + 1}",
                [("q", q), ("qd", qd), ("qdd", qdd), ("f_min", f_min), ("tau_offset", tau_offset)],
                [("length", length), ("h", h_l), ("force", force)],
                f"Beyond the paper, along the setpoint with column {col + 1} of F (string {col + 1} at the "
                "controller's current f_min, N): with tau_offset (N m) added to C2's torque at the setpoint "
                "(the adaptation's correction); target string lengths lambda(q) - f/K_L (m), the "
                "transmission h at them (m/rad, 0 where no twist gives the length), and the tensions f (N) "
                "of C2 + C3 at (q, qd, qdd); sin and cos of q are polynomials that hold for |q_i| <= "
                "TSA_FF_REACH, where the caller clamps q. derive/model/feedforward.py.",
            )
            for col, (q, qd, qdd, length, h_l, force) in enumerate(_feedforward_targets(m, f_min, tau_offset))
        ],
        *adaptation.build(m),
    ]
    return specs if m.trig_reach is None else [_with_trig_note(s, m.trig_reach) for s in specs]


def _with_trig_note(spec: FunctionSpec, reach: float) -> FunctionSpec:
    """The doc of a function of the measured angles says where its sin and cos hold."""
    if spec.function.name_in(0) != "theta":
        return spec
    note = (
        f" sin and cos of theta are polynomials equal to libm's to rounding on |theta_i| <= {reach:.6g} rad "
        "(the joint-angle fault limit with 5 % margin; theta clamped there). derive/model/trig.py."
    )
    return FunctionSpec(spec.name, spec.doc + note, spec.function)
