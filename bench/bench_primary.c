/* make bench: the arm's primary controller step (arm_primary_step_tip) on a moving tip setpoint.
 * usage: bench_primary count CALLS   (run under callgrind; the difference of two call counts is per step) */
#include <stdlib.h>

#include "arm_primary.h"

int main(int argc, char **argv) {
    static arm_primary a;
    arm_tip_setpoint sp = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    arm_bus_message msg[ARM_N_SEGMENTS];
    const long calls = argc > 2 ? atol(argv[2]) : 0;
    long i;
    volatile float sink = 0.0f;
    arm_primary_init(&a);
    {   /* start at the resting tip */
        const arm_real q0[ARM_N_JOINTS] = {0};
        const arm_real *arg[ARM_SZ_ARG];
        arm_real *res[ARM_SZ_RES];
        arg[0] = q0; res[0] = sp.p;
        arm_tip(arg, res, a.iw, a.w, 0);
    }
    for (i = 0; i < calls; ++i) {
        sp.p[0] += (arm_real)1e-6;          /* 1 mm/s sideways */
        sp.pd[0] = (arm_real)1e-3;
        arm_primary_step_tip(&a, &sp, msg);
        sink += msg[0].q[0];
    }
    (void)argv;
    return sink > 1e9f ? 1 : 0;
}
