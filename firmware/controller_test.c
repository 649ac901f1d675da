/*
 * Firmware test: the float bundle's tsa_controller_step on recorded input vectors (a
 * closed-loop run of the validation harness, generated into test_vectors.h), each output
 * compared with the host's double-precision result. Prints one line through semihosting,
 *   PASS n=<vectors> max_rel_err=<value> ... max_cmd_err_over_tol=<value> ...   or   FAIL ...
 * (force setpoints within 1e-3 relative; each motor command within its own absolute tolerance; with
 * TSA_OBSERVER, the external-torque estimate within its absolute tolerance and the contact flag equal
 * away from the threshold).
 * and exits with 0 or 1. Step cost is measured with SysTick; under QEMU's -icount shift=0
 * one instruction takes 1 ns of virtual time, so ticks convert to instructions.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "tsa_controller.h"
#include "test_vectors.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static tsa_controller ctl;
static tsa_imu_estimator est;

static float rel_err(float got, float want, float scale) {
    const float s = fmaxf(fabsf(want), scale);
    return fabsf(got - want) / s;
}

int main(void) {
    float worst = 0.0f, worst_cmd = 0.0f;   /* force setpoints: relative; commands: error / absolute tolerance */
    float worst_est = 0.0f;                 /* the joint-angle estimator: error / absolute tolerance */
    float worst_ext = 0.0f;                 /* the external-torque observer: error / absolute tolerance */
    int failures = 0, compared = 0, n;
    uint32_t ticks = 0u;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 0x5u;                              /* enable, processor clock, no interrupt */
    for (n = 0; n < TV_COUNT; ++n) {
        const tv_vector *v = &tv_vectors[n];
        tsa_setpoint sp;
        tsa_measurement m;
        tsa_output out;
        uint32_t t0, t1;
        int i;
        for (i = 0; i < 2; ++i) {
            sp.q[i] = v->in[i]; sp.qd[i] = v->in[2 + i]; sp.qdd[i] = v->in[4 + i];
            m.theta[i] = v->in[6 + i]; m.theta_dot[i] = v->in[8 + i];
        }
        for (i = 0; i < 3; ++i) { m.force[i] = v->in[10 + i]; m.motor_angle[i] = v->in[13 + i]; }
        if (v->init) { tsa_controller_init(&ctl); tsa_imu_estimator_init(&est); }
        {
            tsa_real est_theta[2], est_rate[2];
            tsa_imu_estimator_step(&est, m.theta, est_theta, est_rate);
            for (i = 0; i < 2; ++i) {
                worst_est = fmaxf(worst_est, fabsf(est_theta[i] - v->est[i]) / v->est_tol[i]);
                worst_est = fmaxf(worst_est, fabsf(est_rate[i] - v->est[2 + i]) / v->est_tol[2 + i]);
            }
        }
        if (v->set_f_min > 0.0f && tsa_controller_set_f_min(&ctl, v->set_f_min) != 0) ++failures;   /* online f_min */
        t0 = SYST_CVR;
        tsa_controller_step(&ctl, &sp, &m, &out);
        t1 = SYST_CVR;
        ticks += (t0 - t1) & 0x00FFFFFFu;         /* counts down */
        if (out.faults != v->faults) { ++failures; continue; }
        for (i = 0; i < 3; ++i) {
            /* Commands: an absolute tolerance from the float precision of the command's own inputs
             * (computed on the host with the vector: validate/experiments/firmware.py, command_tolerance). */
            const float ef = rel_err(out.force_setpoint[i], v->force_setpoint[i], TSA_F_MIN);
            const float ec = v->edge ? 0.0f : fabsf(out.motor_command[i] - v->motor_command[i]) / v->command_tol[i];
            worst = fmaxf(worst, ef);
            worst_cmd = fmaxf(worst_cmd, ec);
        }
#if TSA_OBSERVER
        for (i = 0; i < 2; ++i) worst_ext = fmaxf(worst_ext, fabsf(out.external_torque[i] - v->ext[i]) / v->ext_tol);
        if (!v->contact_edge && out.contact != v->contact) ++failures;
#endif
        ++compared;
    }
    {
        const int ok = failures == 0 && worst <= 1e-3f && worst_cmd <= 1.0f && worst_est <= 1.0f && worst_ext <= 1.0f;
        printf("%s n=%d max_rel_err=%.3g compared=%d fault_mismatches=%d max_cmd_err_over_tol=%.3g "
               "max_est_err_over_tol=%.3g max_ext_err_over_tol=%.3g systick_ticks_per_step=%lu\n", ok ? "PASS" : "FAIL",
               TV_COUNT, (double)worst, compared, failures, (double)worst_cmd, (double)worst_est, (double)worst_ext,
               (unsigned long)(ticks / (uint32_t)TV_COUNT));
        exit(ok ? 0 : 1);
    }
}
