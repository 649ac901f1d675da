/*
 * Benchmark driver: one controller step (generated, and the hand-written baseline when
 * built with -DWITH_BASELINE) and each generated model function.
 *   bench_step time TARGET REPS CALLS   -> median ns per call over REPS repetitions
 *   bench_step count TARGET CALLS       -> runs CALLS calls (for callgrind instruction counts)
 *   bench_step list                     -> the targets
 * The step runs in tracking on both axes (the costlier path: all checks active).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "triad_model.h"
#include "triad_host_model.h"
#include "tsa_controller.h"

#ifdef WITH_BASELINE
void baseline_init(tsa_controller *c);
uint32_t baseline_step(tsa_controller *c, const tsa_setpoint *sp, const tsa_measurement *m, tsa_output *out);
#endif

typedef int (*model_fn)(const tsa_real **, tsa_real **, int *, tsa_real *, int);
typedef const int *(*sparsity_fn)(int);
typedef struct { const char *name; model_fn f; sparsity_fn sp_in; int n_in; } model_entry;

#define ENTRY(n) {#n, n, (sparsity_fn)n##_sparsity_in, 0}
static model_entry models[] = {
    ENTRY(triad_lambda), ENTRY(triad_jacobian), ENTRY(triad_mass), ENTRY(triad_coriolis), ENTRY(triad_gravity),
    ENTRY(triad_inverse_dynamics), ENTRY(triad_force_matrix), ENTRY(triad_controller_model), ENTRY(triad_cascade),
    ENTRY(triad_feedforward_col1),
    ENTRY(triad_forward_dynamics), ENTRY(triad_plant), ENTRY(tsa_string_length), ENTRY(tsa_transmission),
};
#define N_MODELS (sizeof(models) / sizeof(models[0]))

static volatile tsa_real sink;
static tsa_real in_buf[8][16], out_buf[8][16];
static int iw_buf[64];
static tsa_real w_buf[512];

static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }

typedef void (*runner)(long calls);

static tsa_controller ctl;
static tsa_setpoint sp;
static tsa_measurement meas;
static tsa_output outp;
typedef uint32_t (*step_fn)(tsa_controller *, const tsa_setpoint *, const tsa_measurement *, tsa_output *);

static void prepare_step(step_fn step, void (*init)(tsa_controller *)) {
    memset(&sp, 0, sizeof(sp));
    init(&ctl);
    meas.theta_dot[0] = (tsa_real)0.1; meas.theta_dot[1] = (tsa_real)0.05;
    meas.force[0] = (tsa_real)3.1; meas.force[1] = (tsa_real)3.4; meas.force[2] = (tsa_real)3.2;
    meas.motor_angle[0] = (tsa_real)78; meas.motor_angle[1] = (tsa_real)79; meas.motor_angle[2] = (tsa_real)77;
    meas.theta[0] = meas.theta[1] = (tsa_real)0.01; step(&ctl, &sp, &meas, &outp);
    meas.theta[0] = meas.theta[1] = (tsa_real)-0.01; step(&ctl, &sp, &meas, &outp);     /* both axes tracking */
}

static void run_steps(step_fn step, long calls) {
    long i;
    for (i = 0; i < calls; ++i) {
        /* healthy, changing readings: every load cell moves by >= 1 mN each period, no fault */
        meas.theta[0] = (tsa_real)(-0.01 + 1e-6 * (double)(i % 7));
        meas.force[0] = (tsa_real)(3.1 + 1e-3 * (double)(i % 5));
        meas.force[1] = (tsa_real)(3.4 + 1e-3 * (double)(i % 3));
        meas.force[2] = (tsa_real)(3.2 + 1e-3 * (double)(i % 2));
        sink = (tsa_real)step(&ctl, &sp, &meas, &outp);
    }
}

static model_entry *current;
static void run_model(long calls) {
    const tsa_real *arg[8];
    tsa_real *res[8];
    long i;
    int k;
    for (k = 0; k < 8; ++k) { arg[k] = in_buf[k]; res[k] = out_buf[k]; }
    for (i = 0; i < calls; ++i) {
        in_buf[0][0] = (tsa_real)(in_buf[0][0] + (tsa_real)1e-9);
        current->f(arg, res, iw_buf, w_buf, 0);
        sink = out_buf[0][0];
    }
}

static void prepare_model(model_entry *e) {
    int k, j;
    current = e;
    for (k = 0; k < 8; ++k)
        for (j = 0; j < 16; ++j) in_buf[k][j] = (tsa_real)(0.05 * (j + 1));
    if (strncmp(e->name, "tsa_", 4) == 0) in_buf[0][0] = (tsa_real)78;
    if (strcmp(e->name, "triad_plant") == 0 || strcmp(e->name, "triad_cascade") == 0)
        for (j = 0; j < 3; ++j) { in_buf[2][j] = (tsa_real)78; in_buf[3][j] = (tsa_real)1; }
    if (strcmp(e->name, "triad_cascade") == 0) {
        for (j = 0; j < 3; ++j) in_buf[3][j] = (tsa_real)78;
        in_buf[4][0] = TSA_F_MIN;                               /* online f_min */
        in_buf[5][0] = in_buf[5][1] = (tsa_real)0;              /* no torque offset */
    }
    if (strncmp(e->name, "triad_feedforward_col", 21) == 0) in_buf[3][0] = TSA_F_MIN;
}

static void step_generated(long calls) { run_steps(tsa_controller_step, calls); }
#ifdef WITH_BASELINE
static void step_baseline(long calls) { run_steps(baseline_step, calls); }
#endif

static runner select_target(const char *name) {
    size_t i;
    if (strcmp(name, "step") == 0) { prepare_step(tsa_controller_step, tsa_controller_init); return step_generated; }
#ifdef WITH_BASELINE
    if (strcmp(name, "baseline") == 0) { prepare_step(baseline_step, baseline_init); return step_baseline; }
#endif
    for (i = 0; i < N_MODELS; ++i)
        if (strcmp(name, models[i].name) == 0) { prepare_model(&models[i]); return run_model; }
    return 0;
}

static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }

int main(int argc, char **argv) {
    runner r;
    if (argc >= 2 && strcmp(argv[1], "list") == 0) {
        size_t i;
        printf("step\n");
#ifdef WITH_BASELINE
        printf("baseline\n");
#endif
        for (i = 0; i < N_MODELS; ++i) printf("%s\n", models[i].name);
        return 0;
    }
    if (argc < 4 || !(r = select_target(argv[2]))) { fprintf(stderr, "usage: bench_step time|count TARGET ...\n"); return 2; }
    if (strcmp(argv[1], "count") == 0) {
        r(atol(argv[3]));
        if (outp.faults) { fprintf(stderr, "the step faulted (0x%x): the benchmark would time the faulted path\n", (unsigned)outp.faults); return 1; }
        return 0;
    }
    {
        const int reps = atoi(argv[3]);
        const long calls = argc > 4 ? atol(argv[4]) : 100000L;
        double *t = malloc(sizeof(double) * (size_t)reps);
        int k;
        r(calls / 10);   /* warm up */
        if (outp.faults) { fprintf(stderr, "the step faulted (0x%x)\n", (unsigned)outp.faults); return 1; }
        for (k = 0; k < reps; ++k) { double t0 = now(); r(calls); t[k] = (now() - t0) / (double)calls * 1e9; }
        qsort(t, (size_t)reps, sizeof(double), cmp);
        printf("%.2f\n", t[reps / 2]);
        free(t);
    }
    return 0;
}
