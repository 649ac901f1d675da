"""The curated mutants: (file, the exact text, its replacement, why it matters, the tests that must kill it).

Each text occurs exactly once in its file (``python -m tests.mutants.runner --check``; tests/test_mutants.py).
QUICK is the fixed subset that CI runs (``make mutants-quick``): one or more per area, fast tests.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mutant:
    """One deliberate fault: replace ``old`` (exactly once in ``file``) by ``new``; ``tests`` must then
    fail."""

    id: str
    area: str
    file: str
    old: str
    new: str
    why: str
    tests: tuple[str, ...]


C = "templates/c/tsa_controller.c.jinja"
TC = "tests/test_controller.py"


def _m(id: str, area: str, file: str, old: str, new: str, why: str, *tests: str) -> Mutant:
    return Mutant(id, area, file, old, new, why, tuple(tests))


MUTANTS: tuple[Mutant, ...] = (
    # --- the model: kinematics, dynamics, TSA, allocation -------------------------------------------------
    _m(
        "kin-rot-x-sign",
        "model: kinematics",
        "derive/model/kinematics.py",
        "[[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]]",
        "[[1, 0, 0, 0], [0, c, s, 0], [0, -s, c, 0], [0, 0, 0, 1]]",
        "R_2 rotates the wrong way: pitch mirrored, every string length of a pitched joint wrong",
        "tests/test_generated_model.py::test_lambda_matches_printed_lambda_1",
        "tests/test_engines.py::test_mujoco_agrees_with_the_generated_model",
    ),
    _m(
        "kin-vertex-angle",
        "model: kinematics",
        "derive/model/kinematics.py",
        "VERTEX_ANGLES = (sp.Integer(0), 2 * sp.pi / 3, -2 * sp.pi / 3)",
        "VERTEX_ANGLES = (sp.Integer(0), 2 * sp.pi / 3, -sp.pi / 2)",
        "the right string's anchor not at 240 deg: the triad is not equilateral",
        "tests/test_generated_model.py::test_lambda_at_rest_and_symmetry",
    ),
    _m(
        "dyn-inertia-frame",
        "model: dynamics",
        "derive/model/dynamics.py",
        "world_inertia = fk.rotation * S.inertia * fk.rotation.T",
        "world_inertia = fk.rotation.T * S.inertia * fk.rotation",
        "the follower's inertia rotated into the wrong frame: D wrong for a full inertia tensor away from "
        "rest",
        "tests/test_dynamics.py::test_mass_coriolis_gravity_match_lagranges_method",
        "tests/test_engines.py::test_pinocchio_agrees_with_the_generated_model",
    ),
    _m(
        "dyn-gravity-sign",
        "model: dynamics",
        "derive/model/dynamics.py",
        "return -S.m * (S.gravity.T * fk.position)[0, 0]",
        "return S.m * (S.gravity.T * fk.position)[0, 0]",
        "potential energy of the wrong sign: gravity pushes the follower up",
        "tests/test_dynamics.py::test_mass_coriolis_gravity_match_lagranges_method",
    ),
    _m(
        "dyn-coriolis-dropped",
        "model: dynamics",
        "derive/model/dynamics.py",
        "return C * theta_dot + G + joint",
        "return G + joint",
        "the bias torque without the Coriolis and centrifugal terms: C2, the plant and the observer without "
        "them",
        "tests/test_identify.py::test_the_regressor_equals_the_pivot_lagrangians_symbolically",
    ),
    _m(
        "tsa-transmission-sign",
        "model: TSA",
        "derive/model/tsa.py",
        "return sp.simplify(-sp.diff(string_length(S.theta_s), S.theta_s)).subs(S.theta_s, theta_s)",
        "return sp.simplify(sp.diff(string_length(S.theta_s), S.theta_s)).subs(S.theta_s, theta_s)",
        "h(theta_s) of the wrong sign: the string's load torque on the motor reversed",
        "tests/test_tsa.py::test_transmission_is_minus_derivative_and_power_balance",
    ),
    _m(
        "tsa-slack-pushes",
        "model: TSA",
        "derive/functions/plant.py",
        "tension = intact * m.p.string.stiffness * ca.fmax(0, m.lam - ls3)",
        "tension = intact * m.p.string.stiffness * (m.lam - ls3)",
        "a slack string pushes: the plant's strings act in compression",
        "tests/test_validate.py::test_slack_string_pulls_nothing",
    ),
    _m(
        "alloc-column-sign",
        "model: allocation",
        "derive/model/allocation.py",
        "b0 = J[0, i] * f_min + tau[0]",
        "b0 = J[0, i] * f_min - tau[0]",
        "eq. 6's right-hand side of the wrong sign for the roll torque: F does not produce tau",
        "tests/test_generated_model.py::test_force_matrix_columns_produce_the_torque",
    ),
    _m(
        "alloc-select-line2",
        "model: allocation",
        "derive/model/allocation.py",
        "if at(1, 2) > f_min:  # line 2: f_23 > f_min",
        "if at(1, 2) < f_min:  # line 2: f_23 > f_min",
        "selection line 2 inverted: the Python selection picks a column of more total tension",
        "tests/test_generated_model.py::test_selection_picks_minimum_total_admissible_column",
    ),
    _m(
        "c-select-line2",
        "controller: allocation",
        C,
        "if (F[1 + (3 * 2)] > f_min) { s[1] = 0; } else { s[2] = 0; }",
        "if (F[1 + (3 * 2)] < f_min) { s[1] = 0; } else { s[2] = 0; }",
        "the C's selection line 2 inverted: a column of more total tension, or none",
        f"{TC}::test_c_and_reference_select_the_papers_column_and_use_the_documented_constants",
    ),
    # --- the controller template: fault checks, clamps, timers
    # -------------------------------------------------
    _m(
        "c-fault-nonfinite",
        "controller: faults",
        C,
        "if (!{{ p }}_inputs_finite(sp, m)) {\n        c->faults |= {{ P }}_FAULT_NONFINITE;",
        "if (0) {\n        c->faults |= {{ P }}_FAULT_NONFINITE;",
        "bit 0 never raised: a NaN input drives the motors",
        f"{TC}::test_fault_nonfinite_latches",
    ),
    _m(
        "c-fault-joint-abs",
        "controller: faults",
        C,
        "if ({{ p }}_abs(m->theta[i]) > {{ P }}_JOINT_ANGLE_LIMIT)",
        "if (m->theta[i] > {{ P }}_JOINT_ANGLE_LIMIT)",
        "bit 1 only on one side: a joint beyond -limit is not a fault",
        f"{TC}::test_fault_joint_angle",
    ),
    _m(
        "c-fault-motor-max",
        "controller: faults",
        C,
        "range |= (m->motor_angle[i] > {{ P }}_MOTOR_ANGLE_MAX) |",
        "range |= (m->motor_angle[i] > ({{ P }}_C(2.0) * {{ P }}_MOTOR_ANGLE_MAX)) |",
        "bit 2 too late: the string is over-twisted past l_min before the fault",
        f"{TC}::test_fault_motor_angle_max_and_min",
    ),
    _m(
        "c-fault-motor-min-windup",
        "controller: faults",
        C,
        "lo = tracking ? {{ P }}_MOTOR_ANGLE_MIN : -{{ P }}_REAL_MAX;",
        "lo = {{ P }}_MOTOR_ANGLE_MIN;",
        "the motor-angle floor also in the windup: a start from unwound strings faults",
        f"{TC}::test_fault_motor_angle_max_and_min",
    ),
    _m(
        "c-fault-encoder-jump",
        "controller: faults",
        C,
        "- c->prev_motor_angle[i]) > {{ P }}_MOTOR_STEP_MAX;",
        "- c->prev_motor_angle[i]) > ({{ P }}_C(1.2) * {{ P }}_MOTOR_STEP_MAX);",
        "the encoder-jump threshold 20 % above the documented 1.5 x max velocity x dt",
        f"{TC}::test_c_and_reference_select_the_papers_column_and_use_the_documented_constants",
    ),
    _m(
        "c-slack-timer",
        "controller: timers",
        C,
        "if (c->slack_count[i] >= {{ P }}_SLACK_STEPS) {\n                faults |= {{ P }}_FAULT_SLACK;",
        "if (c->slack_count[i] >= ({{ P }}_SLACK_STEPS + 1u)) {\n                faults |= {{ P "
        "}}_FAULT_SLACK;",
        "the slack fault one period after slack_time",
        f"{TC}::test_fault_slack_after_slack_time",
    ),
    _m(
        "c-slack-no-reset",
        "controller: timers",
        C,
        "        } else {\n            c->slack_count[i] = 0u;\n        }",
        "        } else {\n        }",
        "a tension that recovers does not reset the slack count: short dips add up to a fault",
        f"{TC}::test_fault_slack_after_slack_time",
    ),
    _m(
        "c-broken-string-tracking",
        "controller: faults",
        C,
        "if (model[i] >= ({{ P }}_C(0.5) * c->f_min)) {\n                faults |= {{ P }}_FAULT_SLACK;",
        "if (model[i] >= ({{ P }}_C(50.0) * c->f_min)) {\n                faults |= {{ P }}_FAULT_SLACK;",
        "a broken string while tracking is found only after slack_time",
        f"{TC}::test_fault_broken_string_at_once",
    ),
    _m(
        "c-load-cell-stuck",
        "controller: faults",
        C,
        "> {{ P }}_STUCK_CHANGE)) {\n                    faults |= {{ P }}_FAULT_LOAD_CELL;",
        "> {{ P }}_STUCK_CHANGE) && 0) {\n                    faults |= {{ P }}_FAULT_LOAD_CELL;",
        "bit 5 never raised: a frozen load cell reads a constant tension while the motor winds",
        f"{TC}::test_fault_load_cell_stuck",
    ),
    _m(
        "c-load-cell-timer",
        "controller: timers",
        C,
        "if (c->stuck_count[i] < {{ P }}_SLACK_STEPS) {\n                    ++c->stuck_count[i];",
        "if (c->stuck_count[i] < {{ P }}_SLACK_STEPS) {\n                    c->stuck_count[i] += 2u;",
        "the stuck-load-cell timer runs at twice the rate: bit 5 after half of slack_time",
        f"{TC}::test_fault_load_cell_stuck",
    ),
    _m(
        "c-fault-allocation",
        "controller: faults",
        C,
        "                || !{{ p }}_column_admissible(F, col, c->f_min)) {\n                c->faults |= "
        "{{ P }}_FAULT_ALLOCATION;",
        "                || !{{ p }}_column_admissible(F, col, c->f_min)) {\n                ;",
        "bit 4 never raised: an overflowing model drives the motors",
        f"{TC}::test_fault_allocation_on_overflowing_model",
    ),
    _m(
        "c-clamp-velocity",
        "controller: clamps",
        C,
        "limited = {{ p }}_clamp({{ p }}_deadband(cmd), {{ P }}_MAX_VELOCITY);",
        "limited = {{ p }}_deadband(cmd);",
        "the velocity command unclamped: beyond the motor's maximum velocity",
        f"{TC}::test_c_matches_reference_double",
    ),
    _m(
        "c-clamp-current",
        "controller: clamps",
        C,
        "limited = {{ p }}_clamp(cmd, {{ P }}_MAX_CURRENT);",
        "limited = {{ p }}_clamp(cmd, {{ P }}_C(2.0) * {{ P }}_MAX_CURRENT);",
        "current mode: the command clamped at twice the motor's maximum current",
        f"{TC}::test_current_mode_command_is_clamped_to_the_max_current",
    ),
    _m(
        "c-deadband-edge",
        "controller: clamps",
        C,
        "if (mag < h) {",
        "if (mag <= h) {",
        "eq. 12's deadband edge c = h gives 0 instead of b",
        f"{TC}::test_deadband_cases_and_boundaries",
    ),
    _m(
        "c-integral-euler",
        "controller: C1",
        C,
        "c->integral[i] + ({{ P }}_DT * (e + e_prev) * {{ P }}_C(0.5)), {{ P }}_INTEGRAL_LIMIT);",
        "c->integral[i] + ({{ P }}_DT * e), {{ P }}_INTEGRAL_LIMIT);",
        "C1's integral by Euler instead of the trapezoid: not the documented PID",
        f"{TC}::test_c_matches_reference_double",
    ),
    _m(
        "c-tracking-switch",
        "controller: C1",
        C,
        "if (!c->tracking[i] && c->started && ((e * e_prev) <= {{ P }}_C(0.0))) {",
        "if (!c->tracking[i] && ((e * e_prev) <= {{ P }}_C(0.0))) {",
        "the windup -> tracking switch in the first period (e_{-1} = 0 makes e e_{-1} = 0)",
        f"{TC}::test_windup_to_tracking_switch_and_gains",
    ),
    _m(
        "c-bumpless-transfer",
        "controller: C1",
        C,
        "c->integral[i] = {{ p }}_integral_transfer(c->integral[i]);",
        "c->integral[i] = c->integral[i];",
        "the paper's switch without the bumpless transfer: the integral term steps by k_i,t / k_i,w (issue "
        "#27)",
        f"{TC}::test_windup_to_tracking_switch_is_bumpless",
        f"{TC}::test_windup_to_tracking_switch_and_gains",
    ),
    # --- the pretension -------------------------------------------------------------------------------------
    _m(
        "c-pretension-broken-string",
        "controller: pretension",
        C,
        "if (!c->tensioned[i] && (m->force[i] < {{ P }}_SLACK_FORCE) && (model[i] >= ({{ P }}_C(0.5) * "
        "c->f_min))) {",
        "if (0) {",
        "a string that breaks during the pretension is wound for ever, never reported (bit 3)",
        f"{TC}::test_fault_broken_string_during_the_pretension",
    ),
    _m(
        "c-pretension-tolerance",
        "controller: pretension",
        C,
        "if (m->force[i] >= (target[i] - {{ P }}_PRETENSION_TOL)) {",
        "if (m->force[i] >= target[i]) {",
        "no tolerance: a load cell reading 1 % short never ends the pretension",
        f"{TC}::test_c_and_reference_select_the_papers_column_and_use_the_documented_constants",
    ),
    _m(
        "c-pretension-rate",
        "controller: pretension",
        C,
        "return {{ p }}_clamp({{ P }}_KPS * (target - m->force[i]), {{ P }}_PRETENSION_RATE);",
        "return {{ p }}_clamp({{ P }}_KPS * (target - m->force[i]), {{ P }}_MAX_VELOCITY);",
        "the pretension winds at full speed instead of 0.25 x max velocity",
        f"{TC}::test_c_and_reference_select_the_papers_column_and_use_the_documented_constants",
    ),
    _m(
        "c-pretension-target",
        "controller: pretension",
        C,
        "target[i] = (held && (F[i + (3 * sel)] > c->f_min)) ? F[i + (3 * sel)] : c->f_min;",
        "target[i] = c->f_min;",
        "every string wound to f_min: a follower gravity pulls over is not held where it is",
        f"{TC}::test_pretension_winds_to_the_tensions_that_hold_the_follower_where_it_is",
    ),
    # --- the f_min ramp
    # ----------------------------------------------------------------------------------------
    _m(
        "c-fmin-ramp-rate",
        "controller: f_min ramp",
        C,
        "moved = (({{ p }}_real)c->f_min_steps) * ({{ P }}_F_MIN_RATE * {{ P }}_DT);",
        "moved = (({{ p }}_real)c->f_min_steps) * ({{ P }}_C(2.0) * {{ P }}_F_MIN_RATE * {{ P }}_DT);",
        "set_f_min ramps at twice the documented rate",
        "tests/test_fmin_online.py::test_ramp_is_rate_limited_and_the_setpoints_follow_it",
    ),
    _m(
        "c-fmin-ramp-direction",
        "controller: f_min ramp",
        C,
        "moved = (d > {{ P }}_C(0.0)) ? (c->f_min_from + moved) : (c->f_min_from - moved);",
        "moved = c->f_min_from + moved;",
        "a lower f_min target ramps upwards",
        "tests/test_fmin_online.py::test_ramp_is_rate_limited_and_the_setpoints_follow_it",
        "tests/test_fmin_online.py::test_c_matches_reference_through_a_change_of_f_min",
    ),
    # --- the estimator -------------------------------------------------------------------------------------
    _m(
        "c-imu-startup-rate",
        "controller: estimator",
        C,
        "theta_dot[i] = (e->count == 0u) ? {{ P }}_C(0.0) : ((raw_theta[i] - last) * {{ P }}_RATE);",
        "theta_dot[i] = {{ P }}_C(0.0);",
        "until the window fills the estimator reports no rate",
        "tests/test_estimator.py::test_c_estimator_equals_its_python_reference",
    ),
    _m(
        "c-imu-window-full",
        "controller: estimator",
        C,
        "const bool full = (e->count + 1u) >= window;",
        "const bool full = e->count >= window;",
        "the smoothing filter starts one sample late",
        "tests/test_estimator.py::test_c_estimator_equals_its_python_reference",
    ),
    # --- the adaptation -------------------------------------------------------------------------------------
    _m(
        "c-adapt-cap",
        "controller: adaptation",
        "derive/functions/adaptation.py",
        'g = ca.if_else(ca.logic_and(informed, trace < 9.0), t["inv_forgetting"], 1.0)',
        'g = ca.if_else(informed, t["inv_forgetting"], 1.0)',
        "no covariance cap: at rest the forgetting inflates P without bound, the next motion jerks the "
        "estimate",
        "tests/test_adapt.py::test_covariance_cap_is_reached_and_the_c_agrees_beyond_it",
    ),
    _m(
        "py-adapt-cap",
        "reference: adaptation",
        "validate/loop/reference.py",
        "self.adapt_P = P_new / lam if np.sum(np.diag(P_new) / self.pi_sigma**2) < 9.0 else P_new",
        "self.adapt_P = P_new / lam",
        "the reference's cap removed (the C's unchanged): the reference's trace exceeds the prior's",
        "tests/test_adapt.py::test_covariance_cap_is_reached_and_the_c_agrees_beyond_it",
    ),
    _m(
        "c-adapt-fault-range",
        "controller: adaptation",
        "derive/functions/adaptation.py",
        'excess = ca.fmax(excess, ca.fabs(dev) - t["fault_" + kind])',
        'excess = ca.fmax(excess, ca.fabs(dev) - 1e6 * t["fault_" + kind])',
        "bit 6 practically never: a runaway estimate keeps driving the loop",
        "tests/test_adapt.py::test_adaptation_fault_when_the_estimate_runs_away",
    ),
    _m(
        "c-adapt-rate-limit",
        "controller: adaptation",
        "derive/functions/adaptation.py",
        "step = _between(target - pi_used[j], -rate[kind], rate[kind])",
        "step = ca.if_else(informed, target - pi_used[j], 0)",
        "the used estimate jumps to the raw one: no rate limit",
        "tests/test_adapt.py::test_c_matches_reference_with_adaptation_in_closed_loop",
    ),
    # --- the feedforward and the current-mode rate term
    # ----------------------------------------------------------
    _m(
        "c-ff-rate-sign",
        "controller: feedforward",
        C,
        "rate = -(length[n] - c->ff_length[n]) * {{ P }}_RATE / h[n];",
        "rate = (length[n] - c->ff_length[n]) * {{ P }}_RATE / h[n];",
        "the feedforward winds a string that must unwind",
        "tests/test_feedforward.py::test_c_feedforward_rate_is_the_target_lengths_rate_over_h",
    ),
    _m(
        "c-ff-tension-rate",
        "controller: feedforward",
        C,
        "/ {{ P }}_TORQUE_CONSTANT) + ({{ P }}_KW * tension_rate);",
        "/ {{ P }}_TORQUE_CONSTANT);",
        "C4's rate damping brakes every change of tension along the setpoint",
        "tests/test_zoo.py::test_current_mode_feedforward_lets_the_tensions_change",
    ),
    _m(
        "c-current-rate-term",
        "controller: current mode",
        C,
        "cmd -= {{ P }}_KW * (omega[i] - rate_kin[i]);",
        "cmd -= {{ P }}_KW * omega[i];",
        "C4's rate term damps the motor towards 0 instead of the joint's kinematic rate",
        f"{TC}::test_current_mode_matches_reference",
    ),
    # --- the external-torque observer (issue 31)
    # ------------------------------------------------------------------
    _m(
        "obs-drift-coriolis-sign",
        "observer: model",
        "derive/model/observer.py",
        "return D_dot * theta_dot - bias",
        "return D_dot * theta_dot + bias",
        "the momentum's drift with the bias torque of the wrong sign: the estimate moves with the joint's "
        "speed and its gravity",
        "tests/test_observer.py::test_the_drift_is_the_christoffel_form",
    ),
    _m(
        "c-observer-feedback",
        "controller: observer",
        C,
        "c->obs_integral[i] += {{ P }}_DT * (({{ P }}_C(0.5) * (c->obs_rhs[i] + rhs[i])) + c->obs_r[i]);",
        "c->obs_integral[i] += {{ P }}_DT * ({{ P }}_C(0.5) * (c->obs_rhs[i] + rhs[i]));",
        "the residual without its own feedback: r integrates the external torque instead of following it",
        "tests/test_observer.py::test_at_rest_the_estimate_is_the_torque_the_strings_do_not_balance",
    ),
    _m(
        "c-contact-hold-angle",
        "controller: observer",
        C,
        "            c->contact_hold[0] = m->theta[0];",
        "            c->contact_hold[0] = {{ P }}_C(0.0);",
        'on_contact = "stop" holds roll at 0 instead of where the contact was seen: the joint swings '
        "after a push",
        "tests/test_observer.py::test_stop_holds_the_angle_where_the_push_was_seen",
    ),
    _m(
        "c-comply-fade-back",
        "controller: observer",
        C,
        "c->comply_fade += ((c->contact != 0u) ? {{ P }}_DT : -{{ P }}_DT) / {{ P }}_COMPLY_TIME;",
        "c->comply_fade += ((c->contact != 0u) ? {{ P }}_DT : {{ P }}_C(0.0)) / {{ P }}_COMPLY_TIME;",
        "after clear_contact the position gains never come back: a complied joint stays limp",
        "tests/test_observer.py::test_clear_contact_fades_the_position_gains_back_in",
    ),
    _m(
        "c-reject-sign",
        "controller: observer",
        C,
        "        offset[0] -= c->obs_reject[0];",
        "        offset[0] += c->obs_reject[0];",
        "control.reject adds the external torque to the push instead of cancelling it",
        "tests/test_observer.py::test_rejection_shortens_what_the_load_costs",
    ),
    _m(
        "c-reject-unfiltered",
        "controller: observer",
        C,
        "c->obs_reject[i] += ({{ P }}_OBSERVER_GAIN * {{ P }}_DT) * (c->obs_r[i] - c->obs_reject[i]);",
        "c->obs_reject[i] = c->obs_r[i];",
        "C2 takes the residual itself, the rate estimate's noise with it (K_O D theta_dot): with the IMU "
        "estimator the healthy joint is shaken to a fault",
        "tests/test_observer.py::test_rejection_with_the_imu_estimator_keeps_a_healthy_run_healthy",
    ),
    # --- synthesis and certificate
    # -------------------------------------------------------------------------------
    _m(
        "cert-holds-threshold",
        "synthesis: certificate",
        "derive/synthesis/certificate.py",
        "holds = bool(worst < 1) and bool(points)",
        "holds = bool(worst < 1.1) and bool(points)",
        "a certificate that holds for a loop whose spectral radius exceeds 1 (the printed gains' 1.0174)",
        "tests/test_synthesis.py::test_certificate_of_the_printed_gains_does_not_hold",
    ),
    _m(
        "cert-worst-min",
        "synthesis: certificate",
        "derive/synthesis/certificate.py",
        "worst = max(worst, rho)",
        "worst = min(worst, rho)",
        "the certificate's figure is not the worst point's",
        "tests/test_synthesis.py::test_certificate_of_the_printed_gains_does_not_hold",
    ),
    _m(
        "synth-zoh-period",
        "synthesis: closed loop",
        "derive/synthesis/closed_loop.py",
        "phi = scipy.linalg.expm(aug * self.dt)",
        "phi = scipy.linalg.expm(aug * self.dt * 0.5)",
        "the zero-order hold over half a period: the certificate of another loop",
        "tests/test_synthesis.py::test_one_period_map_matches_nonlinear_integration",
    ),
    # --- identification
    # --------------------------------------------------------------------------------------
    _m(
        "ident-l2-shift",
        "identification",
        "validate/experiments/identify.py",
        "return m, c - np.array([0.0, 0.0, p.geometry.l2]), inertia, rms",
        "return m, c, inertia, rms",
        "the identified centre of mass stays about the pivot: l2 too high in the follower frame",
        "tests/test_identify.py::test_identification_with_the_follower_frame_above_the_pivot",
    ),
    _m(
        "ident-strings-model",
        "identification",
        "validate/experiments/identify.py",
        "return (kl * (lam - np.sqrt(np.maximum(lu**2 - (ts * rs) ** 2, 0.0))) - f).ravel()",
        "return (kl * (lam - np.sqrt(np.maximum(lu**2 - (ts * rs) ** 2 / 2, 0.0))) - f).ravel()",
        "eq. 1 misread in the string fit: K_L and r_s come out wrong",
        "tests/test_identify.py::test_identification_from_the_excite_run[mass_plus100]",
    ),
    # --- the chain model and its lumping
    # ------------------------------------------------------------------------
    _m(
        "chain-lump-com",
        "chain: lumping",
        "derive/targets/chain.py",
        "c = sum(s.follower.mass * z_com[k + j] for j, s in enumerate(bodies)) / m",
        "c = sum(s.follower.mass * z_com[k] for j, s in enumerate(bodies)) / m",
        "a segment's distal bodies lumped at its own centre of mass",
        "tests/test_chain.py::test_lumped_bodies_are_the_distal_followers_about_each_follower_frame",
    ),
    _m(
        "chain-lump-parallel-axis",
        "chain: lumping",
        "derive/targets/chain.py",
        "s.follower.mass * (d @ d * np.eye(3) - np.outer(d, d))",
        "s.follower.mass * (d @ d * np.eye(3))",
        "the parallel-axis term without its dyad: the lumped inertia too large about the arm's axis",
        "tests/test_chain.py::test_lumped_bodies_are_the_distal_followers_about_each_follower_frame",
    ),
    _m(
        "chain-rnea-coriolis",
        "chain: model",
        "derive/functions/chain.py",
        "moment = ca.mtimes(inertia, al2) + ca.cross(w2, ca.mtimes(inertia, w2))",
        "moment = ca.mtimes(inertia, al2)",
        "the chain's Newton-Euler without the gyroscopic moment",
        "tests/test_chain.py::test_chain_model_matches_pinocchio",
    ),
    # --- the arm's coupled certificate and its search
    # ----------------------------------------------------------
    _m(
        "coupled-features",
        "chain: coupled certificate",
        "derive/synthesis/coupled.py",
        "return np.array([g[0], g[0] * g[1], g[0] * g[2], g[0] * g[3], g[4]])",
        "return np.array([g[0], g[0] * g[1], g[2], g[0] * g[3], g[4]])",
        "the fast command rows with k_i's product wrong: the coupled map no longer the linearised step",
        "tests/test_coupled.py::test_fast_matrix_equals_casadis_linearisation",
        "tests/test_coupled.py::test_one_segment_arm_is_the_single_joint",
    ),
    _m(
        "coupled-chain-drive",
        "chain: coupled certificate",
        "derive/synthesis/coupled.py",
        "current = kpd * (cmd - omega) + blk[4] if len(blk) == 5 else cmd",
        "current = kpd * (cmd - omega) if len(blk) == 5 else cmd",
        "the arm's velocity-mode drives without their integral",
        "tests/test_coupled.py::test_one_segment_arm_is_the_single_joint",
    ),
    _m(
        "arm-windup-bound",
        "chain: coupled certificate",
        "derive/synthesis/arm_gains.py",
        "return math.exp(dt / WINDUP_HORIZON)",
        "return 1.0",
        "every windup combination must hold strictly: arm3's slow startup mode forces a search and new gains",
        "tests/test_coupled.py::test_arm3_keeps_its_segments_own_gains",
    ),
    # --- exports: MJCF, URDF, FMU
    # -----------------------------------------------------------------------------
    _m(
        "mjcf-follower-origin",
        "exports: MJCF",
        "templates/mjcf/model.xml.jinja",
        '<body name="follower" pos="0 0 {{ number(j.l1) }}">',
        '<body name="follower" pos="0 0 {{ number(j.l1 + j.l2) }}">',
        "the MJCF pivot l2 too high",
        "tests/test_engines.py::test_mujoco_agrees_with_the_generated_model",
    ),
    _m(
        "urdf-com-origin",
        "exports: URDF",
        "templates/urdf/model.urdf.jinja",
        '<origin xyz="{{ vec(j.com) }}" rpy="0 0 0"/>',
        '<origin xyz="0 0 {{ number(j.l2) }}" rpy="0 0 0"/>',
        "the URDF follower's centre of mass on the plate's centroid instead of the file's",
        "tests/test_engines.py::test_pinocchio_agrees_with_the_generated_model",
    ),
    _m(
        "export-com-l2",
        "exports: rigid body",
        "derive/targets/rigid_body.py",
        "com = (f.com[0], f.com[1], p.geometry.l2 + f.com[2])",
        "com = (f.com[0], f.com[1], f.com[2])",
        "the exported centre of mass about the pivot, not the follower frame",
        "tests/test_engines.py::test_mujoco_agrees_with_the_generated_model",
    ),
    _m(
        "fmu-input-scale",
        "exports: FMU",
        "templates/fmu/fmu_controller.c.jinja",
        "case {{ v.vr }}: {{ v.c_expr }} = ({{ p }}_real)x; return 1;",
        "case {{ v.vr }}: {{ v.c_expr }} = ({{ p }}_real)(x * 0.999); return 1;",
        "the FMU's inputs off by 0.1 %",
        "tests/test_fmu.py::test_fmu_equals_bundle",
    ),
    # --- Monte Carlo statistics
    # -----------------------------------------------------------------------------------
    _m(
        "mc-quantile-scale",
        "Monte Carlo",
        "validate/experiments/montecarlo.py",
        "float(np.quantile(err[ok], float(q) / 100))",
        "float(np.quantile(err[ok], float(q) / 1000))",
        "the quantiles at q / 1000: the 99 % quantile is the 9.9 % one",
        "tests/test_montecarlo.py::test_summary_tail_probabilities_and_quantiles_against_an_exact_count",
    ),
    _m(
        "mc-tail-faults",
        "Monte Carlo",
        "validate/experiments/montecarlo.py",
        '"p_error_above_1deg": float(np.mean(~ok | (err > ERROR_LIMIT_DEG))),',
        '"p_error_above_1deg": float(np.mean(ok & (err > ERROR_LIMIT_DEG))),',
        "faulted plants not counted above 1 deg",
        "tests/test_montecarlo.py::test_summary_tail_probabilities_and_quantiles_against_an_exact_count",
    ),
    # --- the report's numbers and names, measure()
    # ----------------------------------------------------------------
    _m(
        "report-columns",
        "report",
        "validate/report/report.html.jinja",
        "<td>{{ fmt(m.max_abs_error_deg) }}</td><td>{{ fmt(m.rms_error_deg) }}</td>",
        "<td>{{ fmt(m.rms_error_deg) }}</td><td>{{ fmt(m.max_abs_error_deg) }}</td>",
        "the report's max and rms columns swapped",
        "tests/test_report.py::test_scenario_table_cells_are_the_numbers_of_metrics_json",
    ),
    _m(
        "report-fault-bits",
        "report",
        "validate/report/page.py",
        "    return fault_names(bits)\n",
        "    return fault_names(bits & 0x3F)\n",
        "the report names bits 0-5 only: an adaptation fault prints as none",
        "tests/test_report.py::test_fault_names_cover_every_bit_of_the_fault_word",
    ),
    _m(
        "measure-zero-error",
        "report: measure()",
        "validate/experiments/runner.py",
        "[float(v) for v in np.max(np.abs(e), axis=0)] if measured else None",
        "[float(v) for v in np.max(np.abs(e), axis=0)] if measured else [0.0, 0.0]",
        "a run faulted before the settle time reports a max error of 0",
        "tests/test_validate.py::test_a_run_faulted_before_the_settle_time_has_no_max_error",
    ),
    _m(
        "bench-none-value",
        "bench",
        "bench/run.py",
        'value = None if g["value"] is None else float(g["value"])',
        'value = float(g["value"])',
        "the benchmark page crashes when the NumPy loop disagrees",
        "tests/test_bench.py::test_results_page_when_the_numpy_loop_disagrees",
    ),
    # --- the golden checker
    # ----------------------------------------------------------------------------------
    _m(
        "golden-prefix",
        "golden checker",
        "derive/golden.py",
        "if a == b:\n            continue",
        "if a[:3] == b[:3]:\n            continue",
        "check-generated compares the first three bytes only: a hand edit of generated/ passes",
        f"{TC}::test_golden_compare_reports_every_planted_difference",
    ),
    _m(
        "golden-missing",
        "golden checker",
        "derive/golden.py",
        "for name in sorted(old - new):",
        "for name in sorted(set()):",
        "a committed file no longer generated is not reported",
        f"{TC}::test_golden_compare_reports_every_planted_difference",
    ),
    _m(
        "golden-extra",
        "golden checker",
        "derive/golden.py",
        "for name in sorted(new - old):",
        "for name in sorted(set()):",
        "a generated file missing from the commit is not reported",
        f"{TC}::test_golden_compare_reports_every_planted_difference",
    ),
    _m(
        "chain-joint-torque-dropped",
        "model: dynamics",
        "derive/functions/chain.py",
        "        rnea(segments, spacing, q, qd, ca.SX.zeros(2 * n)) + joint_torques,",
        "        rnea(segments, spacing, q, qd, ca.SX.zeros(2 * n)),",
        "the arm's forward dynamics without its joints' own torques (a damping added in dynamics.py)",
        "tests/test_physics_terms.py::test_the_arm_takes_each_joints_damping_too",
    ),
    _m(
        "plant-bias-not-the-models",
        "model: dynamics",
        "derive/functions/plant.py",
        "    theta_ddot = forward_dynamics(D, m.bias, m.J, force)",
        "    theta_ddot = forward_dynamics(D, m.C @ theta_dot + m.G, m.J, force)",
        "the plant's forward dynamics rebuilt from C and G: a joint term added in dynamics.py never "
        "reaches it",
        "tests/test_physics_terms.py::test_a_joint_damping_added_in_dynamics_reaches_every_function",
    ),
    # --- the loader's validation
    # -------------------------------------------------------------------------------
    _m(
        "loader-positive",
        "loader",
        "derive/params/schema.py",
        "if kind == POS and value <= 0:",
        "if kind == POS and value < 0:",
        "a zero where a positive number is required (a mass, a stiffness) loads",
        "tests/test_params.py::test_invalid_params_name_key_value_expectation",
    ),
    _m(
        "loader-finite",
        "loader",
        "derive/params/schema.py",
        '        if not math.isfinite(value):\n            raise ParamsError(key, value, f"a finite '
        'number{unit_text}", source)',
        '        if False:\n            raise ParamsError(key, value, f"a finite number{unit_text}", source)',
        "an infinite or NaN parameter loads",
        "tests/test_params.py::test_invalid_params_name_key_value_expectation",
    ),
)

# The CI subset (make mutants-quick): across the areas, tests of seconds.
QUICK = (
    "coupled-features",
    "alloc-select-line2",
    "c-pretension-broken-string",
    "c-fault-encoder-jump",
    "c-slack-timer",
    "c-adapt-cap",
    "c-imu-window-full",
    "cert-holds-threshold",
    "chain-lump-com",
    "mc-quantile-scale",
    "report-fault-bits",
    "measure-zero-error",
    "golden-prefix",
    "loader-positive",
    "py-adapt-cap",
    "c-comply-fade-back",
    "plant-bias-not-the-models",
)
