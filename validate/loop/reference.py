"""Python reference of the controller's four steps (Section II), in double precision.

A cross-check of the generated C (tests) and of the harness, never the thing
simulated. It evaluates the same generated model function
(``triad_controller_model``) through CasADi, and implements C1, the selection of
C3, C4 and the fault logic from the bundle README's specification; with
``control.feedforward``, the feedforward from ``triad_feedforward_col*`` as well. Online f_min
(``set_f_min``): away from the file's f_min, F comes from eq. 6 solved in NumPy on ``triad_jacobian``
(``selection``, the harness's own C3, which also selects the column), not from the generated C3. The
stateless pieces of the law (no controller state: C1's transfer, C4's output stage) are functions
in ``reference_law``.
"""

from __future__ import annotations

import math

import numpy as np

from derive import constants as K
from derive.constants import DET_MIN, FAULT_BIT, FF_FRICTION_RAMP, MOTOR_STEP_FACTOR, PRETENSION_TOL
from derive.constants import F_MIN_RTOL as F_MIN_RTOLS
from derive.model.plant_numbers import h_min
from derive.params import Params

from .binding import StepResult
from .reference_law import integral_transfer, kinematic_rate, model_tension, motor_command, pretension_command
from .selection import force_matrix, select

NONFINITE, JOINT_ANGLE, MOTOR_ANGLE, SLACK, ALLOCATION, LOAD_CELL, ADAPT = (
    FAULT_BIT[k]
    for k in ("nonfinite", "joint_angle", "motor_angle", "slack", "allocation", "load_cell", "adapt")
)
F_MIN_RTOL = F_MIN_RTOLS["double"]


class ReferenceController:
    def __init__(self, p: Params, generated) -> None:
        """generated: the generated Python loader module (``load(name)``) of the same bundle."""
        self.p = p
        self.model = generated.load("triad_controller_model")
        self.lam = generated.load("triad_lambda")
        self._generated = generated
        self.l_s = generated.load("tsa_string_length")
        if p.control.output == "current":  # C4's rate reference (_kinematic_rate)
            self.jacobian, self.transmission = (
                generated.load("triad_jacobian"),
                generated.load("tsa_transmission"),
            )
        self.slack_steps = max(1, math.ceil(p.limits.slack_time * p.control.rate - 1e-9))
        self.feedforward = p.control.feedforward
        self.ff_columns = (
            [generated.load(f"triad_feedforward_col{i + 1}") for i in range(3)] if self.feedforward else []
        )
        if p.control.adapt:  # loaded once: a load deserializes the function
            self.regressor, self.adapt_regression = (
                generated.load(n) for n in ("triad_regressor", "triad_adapt_regression")
            )
        self.init()

    def init(self) -> None:
        self.integral = np.zeros(2)
        self.prev_error = np.zeros(2)
        self.tracking = [0, 0]
        self.started = False
        self.faults = 0
        self.slack_count = [0, 0, 0]
        self.stuck_count = [0, 0, 0]
        self.stuck_force = [0.0, 0.0, 0.0]
        self.stuck_model = [0.0, 0.0, 0.0]
        self.prev_motor_angle = None
        self.tensioned = [False, False, False]
        self.pretensioned = False
        self.ff_length = self.ff_rate = self.ff_motor_angle = self.ff_force = None  # last period's
        self.last_feedforward = np.zeros(3)  # the last step's term (C4 adds it)
        self.last_ff_length_gain = np.zeros(3)
        self.f_min = self.f_min_target = self.f_min_from = self.p.string.f_min
        self.f_min_steps = 0
        self.c1_steps = 0  # periods C1 has run (the soft start)
        self.torque_offset = np.zeros(2)
        if self.p.control.adapt:
            self._adapt_init()

    # --- bundle README, "Adaptation" (the C's order of operations, in double) ---
    def _adapt_init(self) -> None:
        from derive.model.regressor import base_parameters_of, envelope_bounds, prior_sigma, used_bounds

        self.pi_file = base_parameters_of(self.p.controller_view()).astype(float)  # C2's model's
        self.pi_sigma = prior_sigma(self.p)
        self.adapt_pi, self.adapt_pi_raw = self.pi_file.copy(), self.pi_file.copy()
        self.adapt_P = np.diag(self.pi_sigma**2)
        self.adapt_box = envelope_bounds(
            self.p, self.pi_sigma, K.ADAPT_ENVELOPE_MARGIN
        )  # [envelope]: the projection box
        self.adapt_Yf, self.adapt_yf = np.zeros((2, 9)), np.zeros(2)
        self.adapt_used = used_bounds(self.p)  # where the used estimate can be (the C clamps it)
        self.adapt_prev_rate = None

    def _regression(self, theta, theta_dot, accel, force) -> tuple[np.ndarray, np.ndarray]:
        Y, y = self.adapt_regression(*(np.asarray(a, float) for a in (theta, theta_dot, accel, force)))
        return np.array(Y), np.array(y).ravel()

    def _adapt_update(self, theta, theta_dot, force) -> None:
        p = self.p
        if self.adapt_prev_rate is None:
            self.adapt_prev_rate = np.asarray(theta_dot, float).copy()
            self.adapt_count = 0
            return
        self.adapt_count += 1
        if self.adapt_count < K.ADAPT_EVERY:
            return
        self.adapt_count = 0
        accel = (np.asarray(theta_dot, float) - self.adapt_prev_rate) * (p.control.rate / K.ADAPT_EVERY)
        self.adapt_prev_rate = np.asarray(theta_dot, float).copy()
        # Y_b and the measured torque -J_Lambda f, less the model's torque beyond the follower's inertia
        Y, y = self._regression(theta, theta_dot, accel, force)
        a = 1.0 - math.exp(-2.0 * math.pi * K.ADAPT_FILTER_HZ * p.control.dt * K.ADAPT_EVERY)
        lim = K.ADAPT_SIGNAL_LIMIT  # the C's bounds on the state (no-ops when healthy)
        self.adapt_yf = np.clip(self.adapt_yf + a * (y - self.adapt_yf), -lim, lim)
        self.adapt_Yf = np.clip(self.adapt_Yf + a * (Y - self.adapt_Yf), -lim, lim)
        Yf, P, lam = self.adapt_Yf, self.adapt_P, K.ADAPT_FORGETTING
        PYt = P @ Yf.T
        S = lam * K.ADAPT_SIGMA_TAU**2 * np.eye(2) + Yf @ PYt
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        if not det > K.adapt_det_min():
            return
        Kg = PYt @ np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]]) / det
        e = self.adapt_yf - Yf @ self.adapt_pi_raw
        raw_lim = K.ADAPT_RAW_LIMIT * self.pi_sigma
        self.adapt_pi_raw = np.clip(
            self.adapt_pi_raw + Kg @ e, self.pi_file - raw_lim, self.pi_file + raw_lim
        )
        P_new = P - Kg @ PYt.T
        P_new = np.triu(P_new) + np.triu(P_new, 1).T  # the C keeps the upper triangle, mirrored
        self.adapt_P = P_new / lam if np.sum(np.diag(P_new) / self.pi_sigma**2) < 9.0 else P_new
        p_lim = K.ADAPT_P_LIMIT * np.outer(self.pi_sigma, self.pi_sigma)
        self.adapt_P = np.clip(self.adapt_P, -p_lim, p_lim)
        dev = self.adapt_pi_raw - self.pi_file
        if not np.all(np.isfinite(self.adapt_pi_raw)) or np.any(
            np.abs(dev) > K.ADAPT_FAULT_RANGE * self.pi_sigma
        ):
            self.faults |= ADAPT
        box = self.adapt_box
        target = (
            self.pi_file + np.clip(dev, -K.ADAPT_RANGE * self.pi_sigma, K.ADAPT_RANGE * self.pi_sigma)
            if box is None
            else np.clip(self.adapt_pi_raw, *box)
        )
        target[3:6] = np.maximum(target[3:6], K.ADAPT_J_MIN)
        dt = p.control.dt * K.ADAPT_EVERY
        step = np.clip(
            target - self.adapt_pi, -K.ADAPT_RATE * self.pi_sigma * dt, K.ADAPT_RATE * self.pi_sigma * dt
        )
        ok = np.isfinite(step)
        self.adapt_pi[ok] += step[ok]
        self.adapt_pi = np.clip(self.adapt_pi, *self.adapt_used)

    def _adapt_torque(self, theta, theta_dot, u) -> np.ndarray:
        Y = self.regressor(*(np.asarray(a, float) for a in (theta, theta_dot, u)))
        return np.array(Y) @ (self.adapt_pi - self.pi_file)

    def set_torque_offset(self, offset) -> int:
        """Bundle README, "Arm segment": 0 and the new offset (N m), or -1 for a non-finite one."""
        offset = np.asarray(offset, float)
        if not np.all(np.isfinite(offset)):
            return -1
        self.torque_offset = offset.copy()
        return 0

    def set_f_min(self, f_min: float) -> int:
        """Bundle README, "Online f_min": 0 and a new target, or -1 outside [f_min_min, f_min_max]."""
        lim = self.p.limits
        if not (math.isfinite(f_min) and lim.f_min_min <= f_min <= lim.f_min_max):
            return -1
        self.f_min_from, self.f_min_target, self.f_min_steps = self.f_min, float(f_min), 0
        return 0

    def _ramp_f_min(self) -> None:
        """From where set_f_min found it, k periods on: from +- k rate dt, until the target."""
        if self.f_min == self.f_min_target:
            return
        self.f_min_steps += 1
        moved = self.f_min_steps * (self.p.limits.f_min_rate * self.p.control.dt)
        d = self.f_min_target - self.f_min_from
        self.f_min = self.f_min_target if abs(d) <= moved else self.f_min_from + math.copysign(moved, d)

    def _force_matrix(self, theta, tau: np.ndarray, F_nominal: np.ndarray, offset=None) -> np.ndarray:
        """F of eq. 6 for tau at the current f_min: the generated C3's at the file's f_min without a torque
        offset, else the allocation's algebra."""
        if self.f_min == self.p.string.f_min and not np.any(self.torque_offset if offset is None else offset):
            return F_nominal
        J = np.array(self._generated.load("triad_jacobian")(np.asarray(theta, float)))
        return force_matrix(J, tau, self.f_min, DET_MIN)

    def _check_load_cells(self, force, models, tracking: bool) -> None:
        """Bit 5: a reading unchanged (within stuck_force) for slack_time while the model's
        tension K_L (lambda - l_s) moved by more than stuck_change."""
        lim = self.p.limits
        if not tracking:
            self.stuck_count = [0, 0, 0]
            return
        for n in range(3):
            model = models[n]
            if (
                self.stuck_count[n] == 0
                or force[n] < lim.slack_force
                or abs(force[n] - self.stuck_force[n]) > lim.stuck_force
            ):
                self.stuck_count[n], self.stuck_force[n], self.stuck_model[n] = 1, force[n], model
                continue
            self.stuck_count[n] = min(self.stuck_count[n] + 1, self.slack_steps)
            if (
                self.stuck_count[n] >= self.slack_steps
                and abs(model - self.stuck_model[n]) > lim.stuck_change
            ):
                self.faults |= LOAD_CELL

    def _feedforward(self, q, qd, qdd, motor_angle, col: int) -> np.ndarray:
        """Beyond the paper (bundle README, "Feedforward"): the motor command that keeps the
        target string lengths lambda(q) - f/K_L of column col along the setpoint."""
        from derive.model.plant_numbers import rate_bandwidth, trig_range

        p = self.p
        reach = trig_range(p)
        qc = np.clip(np.asarray(q, float), -reach, reach)
        ff_offset = self._adapt_torque(qc, qd, qdd) if p.control.adapt else np.zeros(2)
        length, h, tension = (
            np.array(v).ravel()
            for v in self.ff_columns[col](
                qc, np.asarray(qd, float), np.asarray(qdd, float), self.f_min, ff_offset
            )
        )
        primed = self.ff_length is not None
        rate = np.zeros(3)
        self.last_ff_length_gain = np.zeros(3)  # |d rate / d length|: rad/s per m of a length's rounding
        if primed:
            ok = h > h_min(p)
            rate[ok] = -(length[ok] - self.ff_length[ok]) * p.control.rate / h[ok]
            self.last_ff_length_gain[ok] = p.control.rate / h[ok]
        if p.control.output == "velocity":
            out = rate  # C4 clamps the sum
        else:
            rate = np.clip(rate, -p.motor.max_velocity, p.motor.max_velocity)
            mo, ma = p.motor, np.asarray(motor_angle, float)
            accel = (rate - self.ff_rate) * p.control.rate if primed else np.zeros(3)
            omega = (ma - self.ff_motor_angle) * p.control.rate if primed else rate
            # C4's rate damping refers to the kinematic rate at constant tension; along the setpoint the
            # tensions change as well, d l_s/dt = -(d f/dt) / K_L, and the reference takes that rate too.
            tension_rate = np.zeros(3)
            if primed:
                ok = h > h_min(p)
                tension_rate[ok] = (
                    (tension[ok] - self.ff_force[ok]) * (p.control.rate / p.string.stiffness) / h[ok]
                )
            tension_rate = np.clip(tension_rate, -p.motor.max_velocity, p.motor.max_velocity)
            # the motor's Coulomb friction at the rate asked, its sign ramped over +-FF_FRICTION_RAMP
            friction = mo.coulomb_friction * np.clip(rate / FF_FRICTION_RAMP, -1.0, 1.0)
            out = (
                mo.inertia * (accel + rate_bandwidth(p) * (rate - omega)) + h * tension + friction
            ) / mo.torque_constant + p.control.kw * tension_rate
            self.ff_motor_angle, self.ff_force = ma.copy(), tension.copy()
        self.ff_length, self.ff_rate = length, rate
        self.last_feedforward = out
        return out

    def _check_common(self, theta, motor_angle, both: bool) -> None:
        """Bits 1-2: joint angle, motor angle window (the floor once both axes track), encoder jump."""
        p, lim = self.p, self.p.limits
        if any(abs(t) > lim.joint_angle for t in theta):
            self.faults |= JOINT_ANGLE
        step_max = MOTOR_STEP_FACTOR * p.motor.max_velocity * p.control.dt
        for n in range(3):
            if motor_angle[n] > lim.motor_angle_max or (both and motor_angle[n] < lim.motor_angle_min):
                self.faults |= MOTOR_ANGLE
            if (
                self.prev_motor_angle is not None
                and abs(motor_angle[n] - self.prev_motor_angle[n]) > step_max
            ):
                self.faults |= MOTOR_ANGLE
        self.prev_motor_angle = list(motor_angle)

    def _allocate(self, theta, theta_dot, u, offset) -> tuple[np.ndarray, np.ndarray, np.ndarray, int | None]:
        """C2 + C3 with ``offset`` added to C2's torque: (tau, F, det, col), col the selected column when it
        is admissible (finite, every entry >= f_min within F_MIN_RTOL, det beyond DET_MIN), else None."""
        theta, theta_dot = np.asarray(theta, float), np.asarray(theta_dot, float)
        tau_dm, F_dm, det_dm = self.model(theta, theta_dot, u)
        tau, det = np.array(tau_dm).ravel() + offset, np.array(det_dm).ravel()
        F = self._force_matrix(theta, tau, np.array(F_dm), offset)
        col = select(F, self.f_min, F_MIN_RTOL)
        ok = (
            col is not None
            and abs(det[col]) > DET_MIN
            and np.all(np.isfinite(F[:, col]))
            and np.all(F[:, col] >= self.f_min * (1 - F_MIN_RTOL))
        )
        return tau, F, det, col if ok else None

    def _pretension_target(self, theta, theta_dot) -> np.ndarray:
        """Bundle README, "Pretension": the tensions that hold the follower at rest where it is, C3's
        column for C2's torque at u = 0 (each >= f_min), or f_min each where no column is admissible."""
        _, F, _, col = self._allocate(theta, theta_dot, np.zeros(2), self.torque_offset)
        if col is None:
            return np.full(3, self.f_min)
        return np.where(F[:, col] > self.f_min, F[:, col], self.f_min)

    def _pretension(self, force, model, target) -> bool:
        """Bundle README, "Pretension": True while strings are still being wound to their targets."""
        p = self.p
        tol = PRETENSION_TOL * p.string.f_min
        for n in range(3):
            if force[n] >= target[n] - tol:
                self.tensioned[n] = True
            if not self.tensioned[n] and force[n] < p.limits.slack_force and model[n] >= 0.5 * self.f_min:
                self.faults |= SLACK
        self.pretensioned = all(self.tensioned)
        return not self.pretensioned

    def step(self, q, qd, qdd, theta, theta_dot, force, motor_angle) -> StepResult:
        p, dt = self.p, self.p.control.dt
        values = [*q, *qd, *qdd, *theta, *theta_dot, *force, *motor_angle]
        zero3, zero2 = np.zeros(3), np.zeros(2)
        if not all(math.isfinite(v) for v in values):
            self.faults |= NONFINITE
        self._ramp_f_min()
        tau = F = None
        col = None
        velocity = p.control.output == "velocity"
        omega = np.zeros(3)
        if not velocity and self.prev_motor_angle is not None:
            omega = (
                np.asarray(motor_angle, float) - np.asarray(self.prev_motor_angle, float)
            ) * p.control.rate
        if self.faults == 0 and not self.pretensioned:
            target = self._pretension_target(theta, theta_dot)
            if self._pretension(force, model_tension(p, self.lam, self.l_s, theta, motor_angle), target):
                self._check_common(theta, motor_angle, False)
                if self.faults:
                    return StepResult(zero3, zero2, zero3, self.faults, tuple(self.tracking))
                return StepResult(
                    motor_command(p, pretension_command(p, force, omega, target)),
                    zero2,
                    target,
                    0,
                    tuple(self.tracking),
                )
        if self.faults == 0:
            u = np.zeros(2)
            steps = K.soft_start_steps(p)  # the soft start: C1's spring fades in
            fade = self.c1_steps / steps if steps else 1.0
            for i in range(2):  # C1
                e = q[i] - theta[i]
                bound = K.integral_limit(p)  # the C's anti-windup clamp
                if self.started and not self.tracking[i] and e * self.prev_error[i] <= 0:
                    self.tracking[i] = 1
                    self.integral[i] = integral_transfer(self.integral[i], p, bound)  # bumpless
                self.integral[i] = min(
                    bound, max(-bound, self.integral[i] + dt * (e + self.prev_error[i]) * 0.5)
                )
                g = p.control.tracking if self.tracking[i] else p.control.windup
                u[i] = (
                    qdd[i]
                    + (g.kp * fade) * e
                    + (g.ki * fade) * self.integral[i]
                    + g.kd * (qd[i] - theta_dot[i])
                )
                self.prev_error[i] = e
            self.started = True
            self.c1_steps = min(self.c1_steps + 1, steps)
            both = self.tracking[0] and self.tracking[1]
            lim = p.limits
            self._check_common(theta, motor_angle, both)
            model = model_tension(p, self.lam, self.l_s, theta, motor_angle) if both else [0.0, 0.0, 0.0]
            self._check_load_cells(force, model, both)
            for n in range(3):
                if both and force[n] < lim.slack_force:
                    self.slack_count[n] = min(self.slack_count[n] + 1, self.slack_steps)
                    if self.slack_count[n] >= self.slack_steps or model[n] >= 0.5 * self.f_min:
                        self.faults |= SLACK
                else:
                    self.slack_count[n] = 0
            offset = self.torque_offset
            if p.control.adapt:
                if both:
                    self._adapt_update(theta, theta_dot, force)
                offset = offset + self._adapt_torque(theta, theta_dot, u)
            tau, F, _, col = self._allocate(theta, theta_dot, u, offset)  # C2 + C3
            if col is None or not np.all(np.isfinite(tau)):
                self.faults |= ALLOCATION
        if self.faults:
            return StepResult(zero3, zero2, zero3, self.faults, tuple(self.tracking))
        f = F[:, col].copy()
        cmd = p.control.kps * (f - np.asarray(force, float))  # C4
        if not velocity:
            cmd = cmd - p.control.kw * (
                omega - kinematic_rate(p, self.jacobian, self.transmission, theta, theta_dot, motor_angle)
            )
        if self.feedforward:
            cmd = cmd + self._feedforward(q, qd, qdd, motor_angle, col)
        return StepResult(motor_command(p, cmd), tau, f, 0, tuple(self.tracking))
