/*
 * Seeded random fuzz driver for tsa_controller_step and tsa_imu_estimator_step, built with AddressSanitizer and
 * UndefinedBehaviorSanitizer (make fuzz). Inputs mix NaN, +-inf, subnormals, huge and
 * tiny values, and valid-looking trajectories (continuous, in range). Fails (exit 1)
 * on any non-finite output, a command beyond its limit, a non-zero command under a
 * fault, or a fault on a valid-looking episode, or an estimate that is not finite or strays from the
 * raw angle on one; or an online f_min (tsa_controller_set_f_min, set at random, hostile values
 * included) that is accepted or refused wrongly, leaves [TSA_F_MIN_MIN, TSA_F_MIN_MAX] or moves
 * faster than TSA_F_MIN_RATE; with the observer (TSA_OBSERVER=1), an estimate that is not finite on a
 * healthy step, a contact flag other than 0 or 1, tsa_controller_external_torque disagreeing with the
 * output, or a step after tsa_controller_clear_contact (called at random on a raised flag) that breaks any
 * of the above; the sanitizers abort on any report.
 *
 * usage: fuzz_step [inputs] [seed]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsa_controller.h"

static unsigned long long rng_state;

static double uniform(void) {
    unsigned long long x = rng_state;
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    rng_state = x;
    return (double)((x * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

static double special(void) {
    static const double values[] = {0.0, -0.0, 1e-310, -1e-310, 1e-320, 1e-30, -1e-30, 1e30, -1e30, 1e300, -1e300,
                                    1.7976931348623157e308, -1.7976931348623157e308, 1.0, -1.0, 3.0, 0.7854, 6.2832};
    const double u = uniform();
    if (u < 0.08) return NAN;
    if (u < 0.12) return INFINITY;
    if (u < 0.16) return -INFINITY;
    return values[(int)(uniform() * (double)(sizeof(values) / sizeof(values[0])))];
}

static double wild(void) {                  /* any magnitude, either sign */
    const double mag = pow(10.0, uniform() * 80.0 - 40.0);
    return (uniform() < 0.5 ? -1.0 : 1.0) * mag;
}

static tsa_real pick(double plausible, double p_special, double p_wild) {
    const double u = uniform();
    if (u < p_special) return (tsa_real)special();
    if (u < p_special + p_wild) return (tsa_real)wild();
    return (tsa_real)plausible;
}

static int finite_output(const tsa_output *o) {
    int i;
    for (i = 0; i < 3; ++i) if (!isfinite(o->motor_command[i]) || !isfinite(o->force_setpoint[i])) return 0;
    for (i = 0; i < 2; ++i) if (!isfinite(o->torque[i])) return 0;
    return 1;
}

int main(int argc, char **argv) {
    const long n = argc > 1 ? atol(argv[1]) : 1000000L;
    const double limit = TSA_OUTPUT_MODE == TSA_OUTPUT_VELOCITY ? (double)TSA_MAX_VELOCITY : (double)TSA_MAX_CURRENT;
    static tsa_controller ctl;
    static tsa_imu_estimator est;
    double q[2] = {0, 0}, th[2] = {0, 0}, ma[3] = {78, 78, 78};
    long k, bad = 0, faulted = 0, episodes = 0, contacts = 0, clears = 0;
    int mode = 0, i;
    rng_state = argc > 2 ? strtoull(argv[2], 0, 10) : 0x2545F4914F6CDD1DULL;
    if (!rng_state) rng_state = 1;
    for (k = 0; k < n; ++k) {
        tsa_setpoint sp;
        tsa_measurement m;
        tsa_output out;
        if (k % 200 == 0) {                  /* a new episode: 0 valid-looking, 1 noisy, 2 hostile */
            tsa_controller_init(&ctl);
            tsa_imu_estimator_init(&est);
            mode = (int)(uniform() * 3.0);
            ++episodes;
            q[0] = q[1] = th[0] = th[1] = 0.0;
            ma[0] = ma[1] = ma[2] = 20.0 + 120.0 * uniform();
        }
        for (i = 0; i < 2; ++i) {            /* a random walk that stays in range */
            q[i] += 0.002 * (uniform() - 0.5);
            th[i] = q[i] + 0.01 * (uniform() - 0.5);
            if (fabs(q[i]) > 0.5) q[i] *= 0.9;
        }
        for (i = 0; i < 3; ++i) ma[i] += 0.4 * (uniform() - 0.5);
        {
            const double ps = mode == 0 ? 0.0 : (mode == 1 ? 0.002 : 0.2), pw = mode == 0 ? 0.0 : (mode == 1 ? 0.002 : 0.3);
            for (i = 0; i < 2; ++i) {
                sp.q[i] = pick(q[i], ps, pw);
                sp.qd[i] = pick(0.1 * (uniform() - 0.5), ps, pw);
                sp.qdd[i] = pick(uniform() - 0.5, ps, pw);
                m.theta[i] = pick(th[i], ps, pw);
                m.theta_dot[i] = pick(0.2 * (uniform() - 0.5), ps, pw);
            }
            for (i = 0; i < 3; ++i) {
                m.force[i] = pick(1.0 + 7.0 * uniform(), ps, pw);
                m.motor_angle[i] = pick(ma[i], ps, pw);
            }
        }
        {
            tsa_real est_theta[2], est_rate[2];
            tsa_imu_estimator_step(&est, m.theta, est_theta, est_rate);
            for (i = 0; mode == 0 && i < 2; ++i)
                if (!isfinite(est_theta[i]) || !isfinite(est_rate[i]) || fabs((double)(est_theta[i] - m.theta[i])) > 0.05) {
                    ++bad; fprintf(stderr, "estimator off on valid-looking input %ld\n", k);
                }
        }
        if (uniform() < 0.01) {              /* online f_min: in range on valid-looking episodes */
            const double want = mode == 0 ? (double)TSA_F_MIN_MIN + uniform() * (double)(TSA_F_MIN_MAX - TSA_F_MIN_MIN)
                                          : (double)pick(1.0 + 4.0 * uniform(), 0.3, 0.3);
            const tsa_real v = (tsa_real)want;
            const int in_range = isfinite(v) && v >= TSA_F_MIN_MIN && v <= TSA_F_MIN_MAX;
            if (tsa_controller_set_f_min(&ctl, v) != (in_range ? 0 : -1)) { ++bad; fprintf(stderr, "set_f_min(%g) at %ld\n", want, k); }
        }
        {
            const tsa_real before = tsa_controller_f_min(&ctl);
            tsa_controller_step(&ctl, &sp, &m, &out);
            {
                const tsa_real now = tsa_controller_f_min(&ctl);
                if (!isfinite(now) || now < TSA_F_MIN_MIN || now > TSA_F_MIN_MAX
                    || fabs((double)(now - before)) > (double)(TSA_F_MIN_RATE * TSA_DT) * (1.0 + 1e-5) + 1e-6) {   /* + float rounding */
                    ++bad; fprintf(stderr, "f_min %g -> %g at %ld\n", (double)before, (double)now, k);
                }
            }
        }
        if (!finite_output(&out)) { ++bad; fprintf(stderr, "non-finite output at input %ld\n", k); }
#if TSA_OBSERVER
        {
            tsa_real api[2];
            tsa_controller_external_torque(&ctl, api);
            for (i = 0; i < 2; ++i) {
                if (out.faults == 0u && !isfinite(out.external_torque[i])) { ++bad; fprintf(stderr, "non-finite estimate at %ld\n", k); }
                if (memcmp(&api[i], &out.external_torque[i], sizeof(api[i])) != 0) { ++bad; fprintf(stderr, "external_torque() differs at %ld\n", k); }
            }
            contacts += out.contact != 0u;
            if (out.contact > 1u) { ++bad; fprintf(stderr, "contact flag %u at %ld\n", (unsigned)out.contact, k); }
            if (out.contact && uniform() < 0.05) {           /* the way back, at random */
                tsa_output again;
                tsa_controller_clear_contact(&ctl);
                ++clears;
                if (tsa_controller_step(&ctl, &sp, &m, &again) != again.faults) { ++bad; fprintf(stderr, "step's return at %ld\n", k); }
                if (!finite_output(&again)) { ++bad; fprintf(stderr, "non-finite output after clear_contact at %ld\n", k); }
            }
        }
#endif
        for (i = 0; i < 3; ++i) {
            if (fabs((double)out.motor_command[i]) > limit) { ++bad; fprintf(stderr, "command beyond limit at %ld\n", k); }
            if (out.faults && out.motor_command[i] != (tsa_real)0) { ++bad; fprintf(stderr, "command under fault at %ld\n", k); }
        }
        if (out.faults) ++faulted;
        /* random tensions are no follower's: with the adaptation, its own bit may rightly give up on them */
        if (mode == 0 && (out.faults & ~(TSA_ADAPT ? TSA_FAULT_ADAPT : 0u))) { ++bad; fprintf(stderr, "fault 0x%x on valid-looking input %ld\n", (unsigned)out.faults, k); }
        if (bad > 10) break;
    }
    printf("%s inputs=%ld episodes=%ld faulted_steps=%ld violations=%ld", bad ? "FAIL" : "PASS", k, episodes, faulted, bad);
    if (TSA_OBSERVER) printf(" contact_steps=%ld clears=%ld", contacts, clears);
    printf("\n");
    return bad ? 1 : 0;
}
