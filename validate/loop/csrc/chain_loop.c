/*
 * The multi-segment arm in the loop (Section V-F, Fig. 27): the primary controller (generated
 * primary/, compiled in this library) and one generated segment bundle per joint (separate
 * libraries, called through function pointers) around the chain plant: the generated
 * plant/chain_host_model.c (the arm's rigid-body dynamics under every string's tension, eq. 7)
 * and, per segment, the same motors and drives as the single-joint loop (tsa_plant.h, motors only).
 *
 * Every `primary_periods` segment periods the primary turns the tip setpoint into one bus message per
 * segment (chain.primary_rate); each segment's firmware sets a message's torque offset as it arrives and,
 * every segment period, steps its controller on the setpoint arm_bus_setpoint gives for the periods since
 * that message, and on its own (ideal) sensors; the commands are held for the period while the plant
 * runs `substeps` semi-implicit Euler steps, one chain-plant evaluation each. Build: see
 * validate/loop/chain.py.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define TSA_PLANT_MOTORS_ONLY
#include "tsa_plant.h"
#include "chain_host_model.h"
#include "arm_primary.h"

#ifndef SIL_CTRL_REAL
#define SIL_CTRL_REAL double
#endif
typedef SIL_CTRL_REAL ctrl_real;

#define CHAIN_MAX 8

/* The segment bundles' API structs (a contract: the single-joint bundle's, unchanged). */
typedef struct { ctrl_real q[2], qd[2], qdd[2]; } seg_setpoint;
typedef struct { ctrl_real theta[2], theta_dot[2], force[3], motor_angle[3]; } seg_measurement;
typedef struct { ctrl_real motor_command[3], torque[2], force_setpoint[3]; uint32_t faults; uint8_t tracking[2];
                 uint8_t contact; ctrl_real external_torque[2]; } seg_output;   /* the bundles' PREFIX_output */
typedef uint32_t (*seg_step_fn)(void *ctl, const seg_setpoint *, const seg_measurement *, seg_output *);
typedef int (*seg_offset_fn)(void *ctl, const ctrl_real offset[2]);

typedef struct {
    int32_t n, substeps, log_every, primary_periods;
    double dt_control;
    tsa_plant_config motor[CHAIN_MAX];
    seg_step_fn step[CHAIN_MAX];
    seg_offset_fn offset[CHAIN_MAX];
    void *ctl[CHAIN_MAX];
    void *primary;
    void *engine;          /* SIL_ENGINE_MUJOCO: chain_mujoco_open's; else NULL */
} chain_config;

typedef struct {
    double q[2 * CHAIN_MAX], qd[2 * CHAIN_MAX];
    tsa_plant_state seg[CHAIN_MAX];   /* per segment: its motors (theta_s, omega, drive_integral) and tensions */
    arm_bus_message msg[CHAIN_MAX];   /* the primary's last messages, one per segment */
} chain_state;

/* Log: t, tip setpoint p[3], then per joint q_sp, q, torque_offset, per string force, motor angle, command,
 * per segment its faults. */
int chain_log_width(int n) { return 1 + 3 + 3 * (2 * n) + 3 * (3 * n) + n; }
int chain_max_segments(void) { return CHAIN_MAX; }
size_t chain_state_size(void) { return sizeof(chain_state); }
size_t chain_config_size(void) { return sizeof(chain_config); }
size_t chain_primary_size(void) { return arm_primary_size(); }
void chain_primary_init(void *a) { arm_primary_init((arm_primary *)a); }

#ifdef SIL_ENGINE_MUJOCO
#include <stdlib.h>
#include <mujoco/mujoco.h>

/* The arm in MuJoCo (its chain MJCF export): the rigid bodies' dynamics and the strings' lengths
 * (tendons); the TSAs' l_s and h (eq. 1, 7) from the generated chain_tsa; the stiffness per string. */
typedef struct { mjModel *m; mjData *d; double stiffness[3 * CHAIN_MAX]; int n; } chain_mujoco;

void *chain_mujoco_open(const char *mjcf, const double *stiffness, int n, char *error, int error_size) {
    chain_mujoco *e;
    int i;
    if (n < 1 || n > CHAIN_MAX) return NULL;
    e = (chain_mujoco *)calloc(1, sizeof *e);
    if (!e) return NULL;
    e->m = mj_loadXML(mjcf, NULL, error, error_size);
    if (!e->m || e->m->nv != 2 * n || e->m->ntendon != 3 * n) {
        if (e->m) mj_deleteModel(e->m);
        free(e);
        return NULL;
    }
    for (i = 0; i < e->m->njnt; ++i) e->m->jnt_limited[i] = 0;   /* no joint stop and no tension clamp: */
    for (i = 0; i < e->m->nu; ++i) {                               /* the compiled plant has neither */
        e->m->actuator_ctrllimited[i] = 0;
        e->m->actuator_forcelimited[i] = 0;
    }
    e->d = mj_makeData(e->m);
    e->n = n;
    for (i = 0; i < 3 * n; ++i) e->stiffness[i] = stiffness[i];
    return e;
}

void chain_mujoco_close(void *engine) {
    chain_mujoco *e = (chain_mujoco *)engine;
    if (!e) return;
    mj_deleteData(e->d);
    mj_deleteModel(e->m);
    free(e);
}

static void chain_eval(const chain_config *c, chain_state *x, double qdd[], double h[]) {
    chain_mujoco *e = (chain_mujoco *)c->engine;
    const double *arg[chain_tsa_SZ_ARG];
    double *res[chain_tsa_SZ_RES];
    int iw[chain_tsa_SZ_IW > 0 ? chain_tsa_SZ_IW : 1];
    double w[chain_tsa_SZ_W > 0 ? chain_tsa_SZ_W : 1];
    double theta_s[3 * CHAIN_MAX], l_s[3 * CHAIN_MAX];
    int k, i;
    for (k = 0; k < c->n; ++k)
        for (i = 0; i < 3; ++i) theta_s[3 * k + i] = x->seg[k].theta_s[i];
    arg[0] = theta_s; res[0] = l_s; res[1] = h;
    chain_tsa(arg, res, iw, w, 0);
    for (i = 0; i < 2 * c->n; ++i) { e->d->qpos[i] = x->q[i]; e->d->qvel[i] = x->qd[i]; }
    mj_fwdPosition(e->m, e->d);                    /* tendon lengths at q */
    for (k = 0; k < c->n; ++k)
        for (i = 0; i < 3; ++i) {
            const int j = 3 * k + i;
            const double slack = e->d->ten_length[j] - l_s[j];
            x->seg[k].force[i] = e->stiffness[j] * (slack > 0.0 ? slack : 0.0);
            e->d->ctrl[j] = x->seg[k].force[i];
        }
    mj_forwardSkip(e->m, e->d, mjSTAGE_POS, 1);
    for (i = 0; i < 2 * c->n; ++i) qdd[i] = e->d->qacc[i];
}
#else
static void chain_eval(const chain_config *c, chain_state *x, double qdd[], double h[]) {
    const double *arg[chain_plant_SZ_ARG];
    double *res[chain_plant_SZ_RES];
    int iw[chain_plant_SZ_IW > 0 ? chain_plant_SZ_IW : 1];
    double w[chain_plant_SZ_W > 0 ? chain_plant_SZ_W : 1];
    double theta_s[3 * CHAIN_MAX], intact[3 * CHAIN_MAX], force[3 * CHAIN_MAX], lam[3 * CHAIN_MAX];
    int k, i;
    for (k = 0; k < c->n; ++k)
        for (i = 0; i < 3; ++i) { theta_s[3 * k + i] = x->seg[k].theta_s[i]; intact[3 * k + i] = 1.0; }
    arg[0] = x->q; arg[1] = x->qd; arg[2] = theta_s; arg[3] = intact;
    res[0] = qdd; res[1] = force; res[2] = h; res[3] = lam;
    chain_plant(arg, res, iw, w, 0);
    for (k = 0; k < c->n; ++k)
        for (i = 0; i < 3; ++i) x->seg[k].force[i] = force[3 * k + i];
}
#endif

/* Run n_steps periods from step k0; tip setpoint rows (p, pd, pdd) x 3, row-major. Returns the steps run. */
int64_t chain_run(const chain_config *c, chain_state *x, int64_t k0, int64_t n_steps,
                  const double *p, const double *pd, const double *pdd, double *log) {
    const int n = c->n, width = chain_log_width(c->n);
    const double dt = c->dt_control / (double)c->substeps;
    double qdd[2 * CHAIN_MAX], h[3 * CHAIN_MAX], command[3 * CHAIN_MAX];
    arm_bus_message *msg = x->msg;
    seg_output out[CHAIN_MAX];
    double q_sp[2 * CHAIN_MAX];
    int64_t k, row = 0;
    int s, j, i;
    if (n != ARM_N_SEGMENTS || n > CHAIN_MAX || c->primary_periods < 1 || c->primary_periods != ARM_SEGMENT_PERIODS)
        return -1;
    for (k = 0; k < n_steps; ++k) {
        const uint32_t since = (uint32_t)((k0 + k) % c->primary_periods);   /* segment periods since the message */
        if (since == 0) {
            arm_tip_setpoint tsp;
            for (i = 0; i < 3; ++i) { tsp.p[i] = p[3 * k + i]; tsp.pd[i] = pd[3 * k + i]; tsp.pdd[i] = pdd[3 * k + i]; }
            arm_primary_step_tip((arm_primary *)c->primary, &tsp, msg);
        }
        chain_eval(c, x, qdd, h);                                   /* the sensors' state */
        for (j = 0; j < n; ++j) {
            seg_setpoint sp;
            seg_measurement m;
            arm_real bq[2], bqd[2], bqdd[2];
            arm_bus_setpoint(&msg[j], since, bq, bqd, bqdd);
            for (i = 0; i < 2; ++i) {
                sp.q[i] = (ctrl_real)bq[i]; sp.qd[i] = (ctrl_real)bqd[i]; sp.qdd[i] = (ctrl_real)bqdd[i];
                q_sp[2 * j + i] = (double)bq[i];
                m.theta[i] = (ctrl_real)x->q[2 * j + i];
                m.theta_dot[i] = (ctrl_real)x->qd[2 * j + i];
            }
            for (i = 0; i < 3; ++i) { m.force[i] = (ctrl_real)x->seg[j].force[i]; m.motor_angle[i] = (ctrl_real)x->seg[j].theta_s[i]; }
            if (since == 0) {                                       /* on the message's arrival */
                const ctrl_real off[2] = {(ctrl_real)msg[j].torque_offset[0], (ctrl_real)msg[j].torque_offset[1]};
                (void)c->offset[j](c->ctl[j], off);
            }
            c->step[j](c->ctl[j], &sp, &m, &out[j]);
            for (i = 0; i < 3; ++i) command[3 * j + i] = (double)out[j].motor_command[i];
        }
        for (s = 0; s < c->substeps; ++s) {
            if (s > 0) chain_eval(c, x, qdd, h);
            for (j = 0; j < n; ++j)
                for (i = 0; i < 3; ++i) tsa_plant_motor_update(&c->motor[j], &x->seg[j], i, command[3 * j + i], h[3 * j + i], dt);
            for (i = 0; i < 2 * n; ++i) { x->qd[i] += dt * qdd[i]; x->q[i] += dt * x->qd[i]; }
        }
        if (log && (k % c->log_every) == 0) {
            double *r = log + row * width;
            int o = 0;
            r[o++] = (double)(k0 + k + 1) * c->dt_control;
            for (i = 0; i < 3; ++i) r[o++] = p[3 * k + i];
            for (i = 0; i < 2 * n; ++i) r[o++] = q_sp[i];
            for (i = 0; i < 2 * n; ++i) r[o++] = x->q[i];
            for (j = 0; j < n; ++j) for (i = 0; i < 2; ++i) r[o++] = (double)msg[j].torque_offset[i];
            for (j = 0; j < n; ++j) for (i = 0; i < 3; ++i) r[o++] = x->seg[j].force[i];
            for (j = 0; j < n; ++j) for (i = 0; i < 3; ++i) r[o++] = x->seg[j].theta_s[i];
            for (i = 0; i < 3 * n; ++i) r[o++] = command[i];
            for (j = 0; j < n; ++j) r[o++] = (double)out[j].faults;
            ++row;
        }
    }
    return n_steps;
}
