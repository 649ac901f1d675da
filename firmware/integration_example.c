/*
 * The minimal integration a firmware engineer writes: a timer interrupt at control.rate
 * (TSA_RATE) that reads the sensors, steps the controller and writes the motors.
 * The three functions marked BOARD are stubs: replace them with your drivers.
 */
#include "tsa_controller.h"

static tsa_controller controller;             /* static allocation, one per joint */
static tsa_setpoint setpoint;                 /* written by your trajectory generator */

/* ---- BOARD: replace with your drivers ------------------------------------------ */
static void board_read_sensors(tsa_measurement *m) {
    int i;
    for (i = 0; i < 2; ++i) { m->theta[i] = TSA_C(0.0); m->theta_dot[i] = TSA_C(0.0); }   /* IMU / encoders */
    for (i = 0; i < 3; ++i) { m->force[i] = TSA_F_MIN; m->motor_angle[i] = TSA_C(0.0); }  /* load cells, motor encoders */
}
static void board_write_motors(const tsa_real command[3]) { (void)command; }           /* motor drivers */
static void board_stop_motors(void) {}                                                 /* safe state */
/* ------------------------------------------------------------------------------- */

void control_init(void) {
    tsa_controller_init(&controller);
    /* start the timer that calls control_timer_isr every TSA_DT seconds (1 / TSA_RATE) */
}

void control_timer_isr(void);
void control_timer_isr(void) {
    tsa_measurement m;
    tsa_output out;
    board_read_sensors(&m);
    if (tsa_controller_step(&controller, &setpoint, &m, &out) != 0u) {
        board_stop_motors();                  /* latched until control_init(): commands are 0 anyway */
        return;
    }
    board_write_motors(out.motor_command);
}
