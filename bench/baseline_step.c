/*
 * Hand-written baseline of one controller step, for the benchmark only: the same
 * semantics as the generated tsa_controller_step (see the bundle README), with the
 * model written out by hand from the derivation's closed forms for the special case
 * of params/paper.toml (l2 = 0, rho = 0, diagonal inertia, so G = 0):
 *
 *   lambda_n^2 from eq. 4 with l2 = 0, J = d lambda / d theta = (d lambda^2 / d theta) / (2 lambda),
 *   D = diag(I33 + (I22 - I33) c2^2, I11), C theta_dot = (-2 a s2 c2 td1 td2, a s2 c2 td1^2), a = I22 - I33.
 *
 * Compiled against the generated tsa_config.h for its constants (and checked equal to the
 * generated step by tests/test_bench.py). Written once, by hand: not generated.
 */
#include <math.h>
#include <string.h>

#include "tsa_controller.h"

#define SQRT3 1.7320508075688772

static int fin(double x) { return (x - x) == (x - x); }

static void model(const double th[2], const double td[2], const double u[2], const double ma[3],
                  double tau[2], double F[9], double det[3], double tension[3]) {
    const double l1 = TSA_L1, r = TSA_R, r2 = r * r;
    const double s1 = sin(th[0]), c1 = cos(th[0]), s2 = sin(th[1]), c2 = cos(th[1]);
    const double l1r = l1 * r;
    double lam[3], J[6], dl[6];
    int n, i;
    /* lambda_n^2 (eq. 4, l2 = 0) and its partial derivatives */
    const double q1 = l1 * l1 + 2 * l1r * s2 * c1 - 2 * r2 * c2 + 2 * r2;
    const double common = l1 * l1 - l1r * s2 * c1 - 1.5 * r2 * c1 - 0.5 * r2 * c2 + 2 * r2;
    const double odd = SQRT3 * l1r * s1 - 0.5 * SQRT3 * r2 * s1 * s2;
    const double q[3] = {q1, common + odd, common - odd};
    dl[0] = -2 * l1r * s2 * s1;                                   /* d lambda1^2 / d theta1 */
    dl[1] = 2 * l1r * c2 * c1 + 2 * r2 * s2;                      /* d lambda1^2 / d theta2 */
    {
        const double ce1 = l1r * s2 * s1 + 1.5 * r2 * s1, oe1 = SQRT3 * l1r * c1 - 0.5 * SQRT3 * r2 * c1 * s2;
        const double ce2 = -l1r * c2 * c1 + 0.5 * r2 * s2, oe2 = -0.5 * SQRT3 * r2 * s1 * c2;
        dl[2] = ce1 + oe1; dl[3] = ce2 + oe2;
        dl[4] = ce1 - oe1; dl[5] = ce2 - oe2;
    }
    for (n = 0; n < 3; ++n) {
        lam[n] = sqrt(q[n]);
        J[0 + 2 * n] = dl[2 * n] / (2 * lam[n]);                  /* column-major 2x3: (i, n) */
        J[1 + 2 * n] = dl[2 * n + 1] / (2 * lam[n]);
    }
    {   /* C2: tau = D u + C theta_dot */
        const double a = TSA_INERTIA_11 - TSA_INERTIA_22;
        const double sc = s2 * c2;
        tau[0] = (TSA_INERTIA_22 + a * c2 * c2) * u[0] - 2 * a * sc * td[0] * td[1];
        tau[1] = TSA_INERTIA_00 * u[1] + a * sc * td[0] * td[0];
    }
    {   /* C3: column i has f_i = f_min, the other two solve J[:, (j, k)] f = -(J[:, i] f_min + tau) */
        static const int others[3][2] = {{1, 2}, {0, 2}, {0, 1}};
        for (i = 0; i < 3; ++i) {
            const int j = others[i][0], k = others[i][1];
            const double a00 = J[0 + 2 * j], a01 = J[0 + 2 * k], a10 = J[1 + 2 * j], a11 = J[1 + 2 * k];
            const double b0 = J[0 + 2 * i] * TSA_F_MIN + tau[0], b1 = J[1 + 2 * i] * TSA_F_MIN + tau[1];
            const double d = a00 * a11 - a01 * a10;
            const double inv = fabs(d) > 1e-12 ? 1.0 / d : 0.0;
            det[i] = d;
            F[i + 3 * i] = TSA_F_MIN;
            F[j + 3 * i] = -(a11 * b0 - a01 * b1) * inv;
            F[k + 3 * i] = -(-a10 * b0 + a00 * b1) * inv;
        }
    }
    for (n = 0; n < 3; ++n) {   /* model tensions: K_L (lambda - l_s), eq. 1 */
        const double x = TSA_STRING_RADIUS * ma[n];
        tension[n] = TSA_STRING_STIFFNESS * (lam[n] - sqrt((TSA_UNWOUND_LENGTH - x) * (TSA_UNWOUND_LENGTH + x)));
    }
}

static int admissible(const double F[9], int col) {
    int n, ok = 1;
    for (n = 0; n < 3; ++n) ok &= fin(F[n + 3 * col]) && F[n + 3 * col] >= TSA_F_MIN * (1.0 - TSA_F_MIN_RTOL);
    return ok;
}

static int select_column(const double F[9]) {
    int s[3] = {1, 1, 1}, chosen = -1, i;
    if (F[1 + 3 * 2] > TSA_F_MIN) s[1] = 0; else s[2] = 0;
    if (F[2 + 3 * 0] > TSA_F_MIN) s[2] = 0; else s[0] = 0;
    if (F[0 + 3 * 1] >= TSA_F_MIN) s[0] = 0; else s[1] = 0;
    for (i = 0; i < 3; ++i) if (s[i]) chosen = i;
    if (chosen < 0) {
        double best = 0.0;
        for (i = 0; i < 3; ++i) {
            const double total = F[3 * i] + F[1 + 3 * i] + F[2 + 3 * i];
            if (admissible(F, i) && (chosen < 0 || total < best)) { chosen = i; best = total; }
        }
    }
    return chosen;
}

#if TSA_OUTPUT_MODE == TSA_OUTPUT_VELOCITY
static double deadband(double c) {
    const double b = TSA_DEADBAND, h = TSA_DEADBAND_H;
    if (b <= 0.0) return c;
    if (c >= h && c < b) return b;
    if (c > -b && c <= -h) return -b;
    if (c > -h && c < h) return 0.0;
    return c;
}
#endif

size_t baseline_size(void) { return sizeof(tsa_controller); }
void baseline_init(tsa_controller *c) { memset(c, 0, sizeof(*c)); }

uint32_t baseline_step(tsa_controller *c, const tsa_setpoint *sp, const tsa_measurement *m, tsa_output *out) {
    double u[2], tau[2], F[9], det[3], model_t[3];
    int i, col = -1, ok = 1;
    memset(out, 0, sizeof(*out));
    for (i = 0; i < 2; ++i) ok &= fin(sp->q[i]) & fin(sp->qd[i]) & fin(sp->qdd[i]) & fin(m->theta[i]) & fin(m->theta_dot[i]);
    for (i = 0; i < 3; ++i) ok &= fin(m->force[i]) & fin(m->motor_angle[i]);
    if (!ok) c->faults |= TSA_FAULT_NONFINITE;
    if (c->faults == 0u) {
        int tracking;
        for (i = 0; i < 2; ++i) {   /* C1 */
            const double e = sp->q[i] - m->theta[i], ep = c->prev_error[i];
            double kp, ki, kd;
            if (c->started && !c->tracking[i] && e * ep <= 0.0) {
                /* C1's bumpless transfer, as the bundle README states it: k_i,t I_new = k_i,w I_old, clamped */
                c->tracking[i] = 1u;
                c->integral[i] = TSA_TRACKING_KI > 0.0 ? c->integral[i] * (TSA_WINDUP_KI / TSA_TRACKING_KI) : 0.0;
                if (c->integral[i] > TSA_INTEGRAL_LIMIT) c->integral[i] = TSA_INTEGRAL_LIMIT;
                if (c->integral[i] < -TSA_INTEGRAL_LIMIT) c->integral[i] = -TSA_INTEGRAL_LIMIT;
            }
            c->integral[i] += TSA_DT * (e + ep) * 0.5;
            /* C1's anti-windup, as the bundle README states it: |integral| <= TSA_INTEGRAL_LIMIT */
            if (c->integral[i] > TSA_INTEGRAL_LIMIT) c->integral[i] = TSA_INTEGRAL_LIMIT;
            if (c->integral[i] < -TSA_INTEGRAL_LIMIT) c->integral[i] = -TSA_INTEGRAL_LIMIT;
            if (c->tracking[i]) { kp = TSA_TRACKING_KP; ki = TSA_TRACKING_KI; kd = TSA_TRACKING_KD; }
            else { kp = TSA_WINDUP_KP; ki = TSA_WINDUP_KI; kd = TSA_WINDUP_KD; }
            u[i] = sp->qdd[i] + kp * e + ki * c->integral[i] + kd * (sp->qd[i] - m->theta_dot[i]);
            c->prev_error[i] = e;
        }
        c->started = 1u;
        model(m->theta, m->theta_dot, u, m->motor_angle, tau, F, det, model_t);
        tracking = c->tracking[0] && c->tracking[1];
        for (i = 0; i < 2; ++i) if (fabs(m->theta[i]) > TSA_JOINT_ANGLE_LIMIT) c->faults |= TSA_FAULT_JOINT_ANGLE;
        for (i = 0; i < 3; ++i) {
            if (m->motor_angle[i] > TSA_MOTOR_ANGLE_MAX || (tracking && m->motor_angle[i] < TSA_MOTOR_ANGLE_MIN))
                c->faults |= TSA_FAULT_MOTOR_ANGLE;
            if (c->have_prev && fabs(m->motor_angle[i] - c->prev_motor_angle[i]) > TSA_MOTOR_STEP_MAX)
                c->faults |= TSA_FAULT_MOTOR_ANGLE;
            c->prev_motor_angle[i] = m->motor_angle[i];
        }
        c->have_prev = 1u;
        if (!tracking) {
            c->stuck_count[0] = c->stuck_count[1] = c->stuck_count[2] = 0u;
        } else {
            for (i = 0; i < 3; ++i) {
                if (c->stuck_count[i] == 0u || m->force[i] < TSA_SLACK_FORCE || fabs(m->force[i] - c->stuck_force[i]) > TSA_STUCK_FORCE) {
                    c->stuck_count[i] = 1u; c->stuck_force[i] = m->force[i]; c->stuck_model[i] = model_t[i];
                    continue;
                }
                if (c->stuck_count[i] < TSA_SLACK_STEPS) ++c->stuck_count[i];
                if (c->stuck_count[i] >= TSA_SLACK_STEPS && fabs(model_t[i] - c->stuck_model[i]) > TSA_STUCK_CHANGE)
                    c->faults |= TSA_FAULT_LOAD_CELL;
            }
        }
        for (i = 0; i < 3; ++i) {
            if (tracking && m->force[i] < TSA_SLACK_FORCE) {
                if (c->slack_count[i] < TSA_SLACK_STEPS) ++c->slack_count[i];
                if (c->slack_count[i] >= TSA_SLACK_STEPS || model_t[i] >= 0.5 * TSA_F_MIN) c->faults |= TSA_FAULT_SLACK;
            } else {
                c->slack_count[i] = 0u;
            }
        }
        col = select_column(F);
        if (col < 0 || !(fabs(det[col]) > TSA_DET_MIN) || !fin(tau[0]) || !fin(tau[1]) || !admissible(F, col))
            c->faults |= TSA_FAULT_ALLOCATION;
    }
    if (c->faults == 0u) {
        out->torque[0] = tau[0];
        out->torque[1] = tau[1];
        for (i = 0; i < 3; ++i) {
            const double f = F[i + 3 * col];
            double cmd = TSA_KPS * (f - m->force[i]);
            out->force_setpoint[i] = f;
#if TSA_OUTPUT_MODE == TSA_OUTPUT_VELOCITY
            cmd = deadband(cmd);
            cmd = cmd > TSA_MAX_VELOCITY ? TSA_MAX_VELOCITY : (cmd < -TSA_MAX_VELOCITY ? -TSA_MAX_VELOCITY : cmd);
#else
            cmd = cmd > TSA_MAX_CURRENT ? TSA_MAX_CURRENT : (cmd < -TSA_MAX_CURRENT ? -TSA_MAX_CURRENT : cmd);
#endif
            out->motor_command[i] = fin(cmd) ? cmd : 0.0;
        }
    }
    out->faults = c->faults;
    out->tracking[0] = c->tracking[0];
    out->tracking[1] = c->tracking[1];
    return out->faults;
}
