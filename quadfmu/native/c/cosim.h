/* The co-simulation rules of quadfmu/core/cosim.py, for every FMI glue of quad_native (2.0 and
 * 3.0): the experiment's times, which steps may follow which, and the checks of a saved instance's
 * values. Numbers and words come from the generated quad_model.h. */
#ifndef QUAD_COSIM_H
#define QUAD_COSIM_H

#include "vehicle.h"

#define QUAD_FAULT_SIZE 256

typedef struct {
    double start_time, time, stop_time; /* time: where the next step must start */
    int has_stop;
    char fault[QUAD_FAULT_SIZE]; /* why the experiment cannot run ("" if it can) */
} QuadClock;

void quad_clock_reset(QuadClock *c);
/* cosim.experiment_refusal: on refusal the times are kept, c->fault says why, and 0 is returned */
int quad_clock_setup(QuadClock *c, double start, int has_stop, double stop);
/* cosim.step_refusal (and the experiment's fault): 0 when a step from t by dt may be taken,
 * else 1 with the reason in `message` */
int quad_step_refused(const QuadClock *c, double t, double dt, char *message);
/* a saved clock from untrusted bytes */
QuadResult quad_clock_check(const QuadClock *c, char *message);
/* saved variable values from untrusted bytes: Integers whole and 32-bit, Booleans 0 or 1 */
QuadResult quad_check_values(const double *values, char *message);
/* a NUL within a saved text field */
int quad_terminated_text(const char *text, size_t size);

#endif
