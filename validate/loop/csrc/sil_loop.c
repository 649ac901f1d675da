/*
 * Software-in-the-loop closed loop: the plant (universal joint + three TSAs +
 * motor drives + sensors) integrated in compiled code around the generated
 * controller bundle, which is called through a function pointer so that the
 * controller library (controller parameters) and this one (plant parameters,
 * linked with its own generated plant/triad_host_model.c) stay separate.
 *
 * Build: gcc -O2 -shared -fPIC -DSIL_CTRL_REAL=double|float -I <plant>/c -I <plant>/plant sil_loop.c <plant>/plant/triad_host_model.c
 * With -DSIL_ENGINE_MUJOCO (and MuJoCo's headers and library) the joint's dynamics come from MuJoCo
 * instead of the generated triad_plant: the MJCF export of the plant's parameter file, its tendon
 * lengths for Lambda and its forward dynamics under the string tensions; the TSAs (eq. 1, 7), motors,
 * drives, sensors and the integrator stay exactly as below. With -DSIL_PARAMETRIC the joint and strings
 * are the generated triad_plant_parametric at the config's plant_params (one build, any sample).
 * The plant's physics is the generated tsa_plant.h; this file adds sensors, fault events,
 * the zero-order hold around the controller and the log.
 *
 * Integration: semi-implicit (symplectic) Euler with `substeps` steps per
 * control period; the step is chosen by validate/plant.py from the plant's
 * fastest mode. Motor friction: Coulomb with Karnopp sticking. Controller:
 * zero-order hold at the control rate.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#ifdef SIL_PARAMETRIC
#define TSA_PLANT_NO_EVAL
#endif
#include "tsa_plant.h"

#ifndef SIL_CTRL_REAL
#define SIL_CTRL_REAL double
#endif
typedef SIL_CTRL_REAL ctrl_real;

/* The controller bundle's API structs (a contract: fields in exactly this order and these types). */
typedef struct { ctrl_real q[2], qd[2], qdd[2]; } sil_setpoint;
typedef struct { ctrl_real theta[2], theta_dot[2], force[3], motor_angle[3]; } sil_measurement;
typedef struct { ctrl_real motor_command[3], torque[2], force_setpoint[3]; uint32_t faults; uint8_t tracking[2];
                 uint8_t contact; ctrl_real external_torque[2]; } sil_output;   /* the bundle's PREFIX_output */
typedef uint32_t (*sil_step_fn)(void *ctl, const sil_setpoint *, const sil_measurement *, sil_output *);
typedef void (*sil_estimator_fn)(void *est, const ctrl_real raw[2], ctrl_real theta[2], ctrl_real theta_dot[2]);
typedef int (*sil_set_f_min_fn)(void *ctl, ctrl_real f_min);
typedef int (*sil_pretensioned_fn)(const void *ctl);

/* Fault injection kinds (validate/faults.py). */
enum { SIL_EVENT_NONE = 0, SIL_EVENT_STRING_BREAK = 1, SIL_EVENT_LOAD_CELL_STUCK = 2, SIL_EVENT_LOAD_CELL_NAN = 3,
       SIL_EVENT_IMU_DROPOUT = 4, SIL_EVENT_ENCODER_JUMP = 5,
       SIL_EVENT_SET_F_MIN = 6,     /* not a fault: the bundle's set_f_min(value) before the step at start */
       SIL_EVENT_SUPPORT = 7,       /* not a fault: the joint held still from start until the controller's
                                     * pretension has ended (pretensioned_fn) */
       SIL_EVENT_EXTERNAL_TORQUE = 8,    /* not a fault: value N m on joint axis `channel` over [start, stop) */
       SIL_EVENT_WALL = 9 };             /* not a fault: an obstacle at joint angle `value` (rad) on axis `channel`,
                                          * beyond it (on the side of value's sign) the one-sided spring-damper
                                          * -stiffness (theta - value) - damping theta_dot that only pushes */
#define SIL_MAX_EVENTS 4
#define SIL_MAX_DELAY 4

typedef struct { int32_t kind, channel; int64_t start, stop; double value, stiffness, damping; } sil_event;

typedef struct {
    double motor_inertia, coulomb_friction, torque_constant;   /* kg m^2, N m, N m/A */
    double max_velocity, max_acceleration, max_current;         /* rad/s, rad/s^2, A */
    double motor_angle_stop;                                    /* rad: string at l_min, a hard stop */
    double drive_kp, drive_ki, drive_deadband;                  /* A/(rad/s), A/rad, rad/s */
    double dt_control;                                          /* s */
    double angle_noise, angle_quantum;                          /* rad (std), rad (step); 0 = off */
    double force_noise, force_quantum;                          /* N (std), N (step); 0 = off */
    double stop_motor_angle;                                    /* rad, stop rule once tracking; <0 = off */
    int32_t velocity_mode, substeps, smoothing, log_every, drive_first_order;
    uint64_t seed;
    int32_t n_events;
    sil_event events[SIL_MAX_EVENTS];
    void *engine;                                               /* SIL_ENGINE_MUJOCO: sil_mujoco_open's; else NULL */
    sil_estimator_fn estimator_fn;   /* the bundle's imu_estimator_step and its state: theta, theta_dot from */
    void *estimator;                 /* the measured angle (NULL: the measured angle, the plant's true rate) */
    sil_set_f_min_fn set_f_min_fn;   /* the bundle's controller_set_f_min (SIL_EVENT_SET_F_MIN) */
    double plant_params[16];         /* SIL_PARAMETRIC: triad_plant_parametric's plant vector */
    int32_t command_delay;           /* control periods between a command and the drive (0..SIL_MAX_DELAY): a bus,
                                      * or a co-simulation master that exchanges values at communication points */
    sil_pretensioned_fn pretensioned_fn;   /* the bundle's controller_pretensioned (SIL_EVENT_SUPPORT's release) */
} sil_config;

typedef tsa_plant_state sil_state;   /* the plant's state (tsa_plant.h) */

/* Log columns, one row per logged control step. */
enum { L_T, L_Q0, L_Q1, L_TH0, L_TH1, L_THM0, L_THM1, L_THD0, L_THD1, L_F0, L_F1, L_F2, L_FS0, L_FS1, L_FS2,
       L_MA0, L_MA1, L_MA2, L_CMD0, L_CMD1, L_CMD2, L_TAU0, L_TAU1, L_FAULTS, L_TR0, L_TR1, L_W0, L_W1, L_W2,
       L_FM0, L_FM1, L_FM2, L_TEXT0, L_TEXT1, L_REXT0, L_REXT1, L_CONTACT, L_WIDTH };
       /* L_TEXT: the external torque applied (N m); L_REXT: the bundle's estimate of it; L_CONTACT: its flag */   /* L_FM: the load cells as the controller read them */

int sil_log_width(void) { return L_WIDTH; }

static double sil_uniform(uint64_t *s) {                        /* xorshift64* in [0, 1) */
    uint64_t x = *s;
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    *s = x;
    return (double)((x * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

static double sil_gauss(uint64_t *s) {                          /* Box-Muller */
    double u1 = sil_uniform(s), u2 = sil_uniform(s);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

#ifdef SIL_ENGINE_MUJOCO
#include <stdlib.h>
#include <mujoco/mujoco.h>

/* The joint in MuJoCo: its model and data, the string stiffness K_L for the tensions, and the external
 * torque of the period (applied as MuJoCo's generalized force qfrc_applied on the two hinges). */
typedef struct { mjModel *m; mjData *d; double stiffness; double tau_ext[2]; } sil_mujoco;

/* The string's l_s (eq. 1) and h (eq. 7): the plant folder's firmware model functions, whose
 * names (the bundle's prefix) the build passes as SIL_TSA_STRING_LENGTH and SIL_TSA_TRANSMISSION. */
#define SIL_W 64   /* real work of either function: checked by validate/loop/sil_mujoco.py */
typedef int (*sil_casadi_fn)(const double **, double **, int *, double *, int);
int SIL_TSA_STRING_LENGTH(const double **arg, double **res, int *iw, double *w, int mem);
int SIL_TSA_TRANSMISSION(const double **arg, double **res, int *iw, double *w, int mem);

static double sil_casadi1(sil_casadi_fn f, double x) {
    const double *arg[1];
    double y = 0.0, *res[1];
    int iw[1];
    double w[SIL_W];
    arg[0] = &x; res[0] = &y;
    f(arg, res, iw, w, 0);
    return y;
}

/* The export's joint ranges and pull-only actuator ranges off: the compiled plant has no joint stop
 * and applies every tension the strings carry, so the harness's MuJoCo plant must not clamp them. */
static void sil_mujoco_unlimit(mjModel *m) {
    int i;
    for (i = 0; i < m->njnt; ++i) m->jnt_limited[i] = 0;
    for (i = 0; i < m->nu; ++i) { m->actuator_ctrllimited[i] = 0; m->actuator_forcelimited[i] = 0; }
}

void *sil_mujoco_open(const char *mjcf, double stiffness, char *error, int error_size) {
    sil_mujoco *e = (sil_mujoco *)calloc(1, sizeof *e);
    (void)tsa_plant_eval;                       /* the generated joint is not used in this build */
    if (!e) return NULL;
    e->m = mj_loadXML(mjcf, NULL, error, error_size);
    if (!e->m) { free(e); return NULL; }
    sil_mujoco_unlimit(e->m);
    e->d = mj_makeData(e->m);
    e->stiffness = stiffness;
    return e;
}

void sil_mujoco_close(void *engine) {
    sil_mujoco *e = (sil_mujoco *)engine;
    if (!e) return;
    mj_deleteData(e->d);
    mj_deleteModel(e->m);
    free(e);
}

/* tsa_plant_eval's contract with MuJoCo as the multibody engine: tensions
 * f_n = intact_n K_L max(0, lambda_n - l_s(theta_s,n)) with lambda_n MuJoCo's tendon length,
 * theta_ddot MuJoCo's forward dynamics under them (the actuators apply -J_Lambda^T f), h of eq. 7. */
static void sil_mujoco_eval(sil_mujoco *e, tsa_plant_state *x, const double intact[3], double theta_ddot[2],
                            double h[3]) {
    mjData *d = e->d;
    int i;
    for (i = 0; i < 2; ++i) { d->qpos[i] = x->theta[i]; d->qvel[i] = x->theta_dot[i]; d->qfrc_applied[i] = e->tau_ext[i]; }
    mj_fwdPosition(e->m, d);
    for (i = 0; i < 3; ++i) {
        const double slack = d->ten_length[i] - sil_casadi1(SIL_TSA_STRING_LENGTH, x->theta_s[i]);
        x->force[i] = intact[i] * e->stiffness * (slack > 0.0 ? slack : 0.0);
        d->ctrl[i] = x->force[i];
        h[i] = sil_casadi1(SIL_TSA_TRANSMISSION, x->theta_s[i]);
    }
    mj_forwardSkip(e->m, d, mjSTAGE_POS, 1);
    for (i = 0; i < 2; ++i) theta_ddot[i] = d->qacc[i];
}
#define SIL_PLANT_EVAL(x, intact, theta_ddot, h) sil_mujoco_eval((sil_mujoco *)c->engine, x, intact, theta_ddot, h)
#define SIL_SET_EXTERNAL(tau) do { ((sil_mujoco *)c->engine)->tau_ext[0] = (tau)[0]; \
                                   ((sil_mujoco *)c->engine)->tau_ext[1] = (tau)[1]; } while (0)
#define SIL_ADD_EXTERNAL(x, tau, theta_ddot) ((void)0)
#elif defined(SIL_PARAMETRIC)
/* The parametric plant (validate montecarlo): triad_plant_parametric with the config's plant_params. */
static void sil_parametric_eval(const double plant[], sil_state *x, const double intact[3], double theta_ddot[2], double h[3]) {
    const double *arg[triad_plant_parametric_SZ_ARG];
    double *res[triad_plant_parametric_SZ_RES];
    int iw[triad_plant_parametric_SZ_IW > 0 ? triad_plant_parametric_SZ_IW : 1];
    double w[triad_plant_parametric_SZ_W > 0 ? triad_plant_parametric_SZ_W : 1];
    double lam[3];
    arg[0] = x->theta; arg[1] = x->theta_dot; arg[2] = x->theta_s; arg[3] = intact; arg[4] = plant;
    res[0] = theta_ddot; res[1] = x->force; res[2] = h; res[3] = lam;
    triad_plant_parametric(arg, res, iw, w, 0);
}
#define SIL_PLANT_EVAL(x, intact, theta_ddot, h) sil_parametric_eval(c->plant_params, x, intact, theta_ddot, h)
#define SIL_SET_EXTERNAL(tau) ((void)(tau))       /* validate/loop/sil.py refuses external torques here */
#define SIL_ADD_EXTERNAL(x, tau, theta_ddot) ((void)0)
#else
#define SIL_PLANT_EVAL(x, intact, theta_ddot, h) tsa_plant_eval(x, intact, theta_ddot, h)
#define SIL_SET_EXTERNAL(tau) ((void)(tau))
/* The generated plant's D^-1 tau_ext (triad_external_acceleration) added to the joint's acceleration. */
static void sil_add_external(const tsa_plant_state *x, const double tau[2], double theta_ddot[2]) {
    const double *arg[triad_external_acceleration_SZ_ARG];
    double *res[triad_external_acceleration_SZ_RES];
    int iw[triad_external_acceleration_SZ_IW > 0 ? triad_external_acceleration_SZ_IW : 1];
    double w[triad_external_acceleration_SZ_W > 0 ? triad_external_acceleration_SZ_W : 1];
    double a[2];
    if (tau[0] == 0.0 && tau[1] == 0.0) return;
    arg[0] = x->theta; arg[1] = tau;
    res[0] = a;
    triad_external_acceleration(arg, res, iw, w, 0);
    theta_ddot[0] += a[0];
    theta_ddot[1] += a[1];
}
#define SIL_ADD_EXTERNAL(x, tau, theta_ddot) sil_add_external(x, tau, theta_ddot)
#endif

static int event_active(const sil_event *e, int64_t k) { return k >= e->start && (e->stop < 0 || k < e->stop); }

/*
 * Run n_steps control periods from state x (updated in place). Setpoints q, qd,
 * qdd: n_steps x 2, row-major. Log: (n_steps / log_every) x L_WIDTH, row-major.
 * Returns the number of steps run (less than n_steps when the stop rule fired).
 */
int64_t sil_run(const sil_config *c, sil_state *x, sil_step_fn step, void *ctl, int64_t k0, int64_t n_steps,
                const double *q, const double *qd, const double *qdd, double *log) {
    const double dt = c->dt_control / (double)c->substeps;
    const tsa_plant_config pc = {c->motor_inertia, c->coulomb_friction, c->torque_constant, c->max_velocity,
                                 c->max_acceleration, c->max_current, c->motor_angle_stop, c->drive_kp, c->drive_ki,
                                 c->drive_deadband, c->velocity_mode, c->drive_first_order};
    double intact[3] = {1.0, 1.0, 1.0}, theta_ddot[2], h[3], command[3];
    double held_force[3] = {0.0, 0.0, 0.0};
    double ring[2][11];
    int ring_n = 0, ring_i = 0;
    uint64_t rng = c->seed ? c->seed : 0x9E3779B97F4A7C15ULL;
    sil_setpoint sp;
    sil_measurement m;
    sil_output out;
    int64_t k, row = 0;
    int i, s, e, held = 0;
    double tau_ext[2] = {0.0, 0.0};      /* the period's external torque on the joint, N m */
    const int delay = c->command_delay < 0 ? 0 : (c->command_delay > SIL_MAX_DELAY ? SIL_MAX_DELAY : c->command_delay);
    double pending[SIL_MAX_DELAY][3];   /* the commands on their way, oldest at pending_i */
    int pending_i = 0;

    /* A step that leaves a field unwritten (the Python reference sets no observer fields) logs zeros,
       not the stack's leftovers. */
    memset(&out, 0, sizeof out);

    memset(ring, 0, sizeof(ring));
    memset(pending, 0, sizeof(pending));
    for (k = 0; k < n_steps; ++k) {
        const int64_t kk = k0 + k;
        double meas_theta[2];
        /* --- events that act on the plant or the sensors --- */
        for (e = 0; e < c->n_events; ++e) {
            const sil_event *ev = &c->events[e];
            if (ev->kind == SIL_EVENT_STRING_BREAK && event_active(ev, kk)) intact[ev->channel] = 0.0;
            /* A hand or a latch holds the follower until its strings are taut: the firmware's startup asks
               controller_pretensioned after each step and lets go once it says so, for good. */
            if (ev->kind == SIL_EVENT_SUPPORT && kk == ev->start) held = 1;
            if (ev->kind == SIL_EVENT_SUPPORT && held && k > 0 && c->pretensioned_fn && c->pretensioned_fn(ctl))
                held = 0;
        }
        tau_ext[0] = tau_ext[1] = 0.0;
        for (e = 0; e < c->n_events; ++e)
        {
            const sil_event *ev = &c->events[e];
            if (ev->kind == SIL_EVENT_EXTERNAL_TORQUE && event_active(ev, kk)) tau_ext[ev->channel] += ev->value;
            if (ev->kind == SIL_EVENT_WALL && event_active(ev, kk)) {
                const double th = x->theta[ev->channel], pen = th - ev->value;
                const double push = -ev->stiffness * pen - ev->damping * x->theta_dot[ev->channel];
                if (ev->value >= 0.0 && pen > 0.0 && push < 0.0) tau_ext[ev->channel] += push;
                if (ev->value < 0.0 && pen < 0.0 && push > 0.0) tau_ext[ev->channel] += push;
            }
        }
        SIL_SET_EXTERNAL(tau_ext);
        SIL_PLANT_EVAL(x, intact, theta_ddot, h);
        SIL_ADD_EXTERNAL(x, tau_ext, theta_ddot);
        /* --- sensors --- */
        for (i = 0; i < 2; ++i) {
            double th = x->theta[i];
            if (c->angle_noise > 0.0) th += c->angle_noise * sil_gauss(&rng);
            if (c->angle_quantum > 0.0) th = c->angle_quantum * floor(th / c->angle_quantum + 0.5);
            meas_theta[i] = th;
        }
        if (c->smoothing) {   /* causal Savitzky-Golay, window 11, order 1, evaluated at the newest sample */
            for (i = 0; i < 2; ++i) ring[i][ring_i] = meas_theta[i];
            ring_i = (ring_i + 1) % 11;
            if (ring_n < 11) ++ring_n;
            if (ring_n == 11) {
                for (i = 0; i < 2; ++i) {
                    double acc = 0.0;
                    int j;
                    for (j = 0; j < 11; ++j) {                 /* sample age a = 10..0, x = -a, mean -5, Sxx = 110 */
                        const int idx = (ring_i + j) % 11;     /* oldest first */
                        const double xj = (double)(j - 10);
                        acc += ring[i][idx] * (1.0 / 11.0 + (xj + 5.0) * 5.0 / 110.0);
                    }
                    meas_theta[i] = acc;
                }
            }
        }
        for (i = 0; i < 2; ++i) {
            sp.q[i] = (ctrl_real)q[2 * k + i];
            sp.qd[i] = (ctrl_real)qd[2 * k + i];
            sp.qdd[i] = (ctrl_real)qdd[2 * k + i];
            m.theta[i] = (ctrl_real)meas_theta[i];
            m.theta_dot[i] = (ctrl_real)x->theta_dot[i];
        }
        if (c->estimator_fn) {
            ctrl_real raw[2];
            raw[0] = m.theta[0]; raw[1] = m.theta[1];
            c->estimator_fn(c->estimator, raw, m.theta, m.theta_dot);
        }
        for (i = 0; i < 3; ++i) {
            double f = x->force[i];
            if (c->force_noise > 0.0) f += c->force_noise * sil_gauss(&rng);
            if (c->force_quantum > 0.0) f = c->force_quantum * floor(f / c->force_quantum + 0.5);
            m.force[i] = (ctrl_real)f;
            m.motor_angle[i] = (ctrl_real)x->theta_s[i];
        }
        for (e = 0; e < c->n_events; ++e) {
            const sil_event *ev = &c->events[e];
            const int ch = ev->channel;
            if (!event_active(ev, kk)) continue;
            switch (ev->kind) {
            case SIL_EVENT_LOAD_CELL_STUCK: m.force[ch] = (ctrl_real)held_force[ch]; break;
            case SIL_EVENT_LOAD_CELL_NAN: m.force[ch] = (ctrl_real)NAN; break;
            case SIL_EVENT_IMU_DROPOUT: m.theta[0] = m.theta[1] = (ctrl_real)NAN; break;
            case SIL_EVENT_ENCODER_JUMP: m.motor_angle[ch] = (ctrl_real)(x->theta_s[ch] + ev->value); break;
            default: break;
            }
        }
        for (i = 0; i < 3; ++i) {
            int stuck = 0;
            for (e = 0; e < c->n_events; ++e)
                stuck |= c->events[e].kind == SIL_EVENT_LOAD_CELL_STUCK && c->events[e].channel == i && event_active(&c->events[e], kk);
            if (!stuck) held_force[i] = x->force[i];
        }
        /* --- controller, held for one period --- */
        for (e = 0; e < c->n_events; ++e)
            if (c->events[e].kind == SIL_EVENT_SET_F_MIN && c->events[e].start == kk && c->set_f_min_fn)
                (void)c->set_f_min_fn(ctl, (ctrl_real)c->events[e].value);
        step(ctl, &sp, &m, &out);
        /* --- plant: the command of `command_delay` periods ago (0 before the first) --- */
        for (i = 0; i < 3; ++i) {
            if (delay == 0) {
                command[i] = (double)out.motor_command[i];
            } else {
                command[i] = pending[pending_i][i];
                pending[pending_i][i] = (double)out.motor_command[i];
            }
        }
        if (delay > 0) pending_i = (pending_i + 1) % delay;
        for (s = 0; s < c->substeps; ++s) {
            if (s > 0) {
                SIL_PLANT_EVAL(x, intact, theta_ddot, h);
                SIL_ADD_EXTERNAL(x, tau_ext, theta_ddot);
            }
            if (held) {
                for (i = 0; i < 2; ++i) theta_ddot[i] = x->theta_dot[i] = 0.0;
            }
            tsa_plant_substep(&pc, x, command, theta_ddot, h, dt);
        }
        /* --- log --- */
        if (log && (k % c->log_every) == 0) {
            double *r = log + row * L_WIDTH;
            r[L_T] = (double)(kk + 1) * c->dt_control;
            r[L_Q0] = q[2 * k]; r[L_Q1] = q[2 * k + 1];
            r[L_TH0] = x->theta[0]; r[L_TH1] = x->theta[1];
            r[L_THM0] = (double)m.theta[0]; r[L_THM1] = (double)m.theta[1];
            r[L_THD0] = x->theta_dot[0]; r[L_THD1] = x->theta_dot[1];
            for (i = 0; i < 3; ++i) {
                r[L_F0 + i] = x->force[i];
                r[L_FS0 + i] = (double)out.force_setpoint[i];
                r[L_MA0 + i] = x->theta_s[i];
                r[L_CMD0 + i] = (double)out.motor_command[i];
                r[L_W0 + i] = x->omega[i];
                r[L_FM0 + i] = (double)m.force[i];
            }
            r[L_TAU0] = (double)out.torque[0]; r[L_TAU1] = (double)out.torque[1];
            r[L_FAULTS] = (double)out.faults;
            r[L_TR0] = out.tracking[0]; r[L_TR1] = out.tracking[1];
            r[L_TEXT0] = tau_ext[0]; r[L_TEXT1] = tau_ext[1];
            r[L_REXT0] = (double)out.external_torque[0]; r[L_REXT1] = (double)out.external_torque[1];
            r[L_CONTACT] = out.contact;
            ++row;
        }
        if (c->stop_motor_angle >= 0.0 && out.tracking[0] && out.tracking[1]) {
            for (i = 0; i < 3; ++i)
                if (x->theta_s[i] <= c->stop_motor_angle) return k + 1;
        }
    }
    return n_steps;
}
