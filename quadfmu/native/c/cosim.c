/* quadfmu/core/cosim.py's rules in C (see cosim.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "cosim.h"

static double py_max(double a, double b) { return b > a ? b : a; }

void quad_clock_reset(QuadClock *c)
{
    memset(c, 0, sizeof *c);
}

int quad_clock_setup(QuadClock *c, double start, int has_stop, double stop)
{
    char text[40];
    c->fault[0] = '\0';
    if (!isfinite(start)) {
        quad_repr(start, text, sizeof text);
        snprintf(c->fault, sizeof c->fault, QUAD_START_NOT_FINITE, text);
    } else if (has_stop && !(stop >= start)) {
        snprintf(c->fault, sizeof c->fault, QUAD_STOP_BEFORE_START, stop, start);
    }
    if (c->fault[0]) return 0;
    c->start_time = start;
    c->has_stop = has_stop;
    c->stop_time = has_stop ? stop : 0.0;
    return 1;
}

int quad_step_refused(const QuadClock *c, double t, double dt, char *message)
{
    if (c->fault[0]) {
        snprintf(message, QUAD_MESSAGE_SIZE, "%s", c->fault);
        return 1;
    }
    const double slack = QUAD_COSIM_SLACK * py_max(py_max(1.0, fabs(c->time)), fabs(dt));
    if (!isfinite(t) || fabs(t - c->time) > slack) {
        snprintf(message, QUAD_MESSAGE_SIZE, QUAD_NOT_CONTINUING, c->time);
        return 1;
    }
    if (c->has_stop && isfinite(dt) && t + dt > c->stop_time + slack) {
        snprintf(message, QUAD_MESSAGE_SIZE, QUAD_AFTER_STOP, c->stop_time);
        return 1;
    }
    return 0;
}

int quad_terminated_text(const char *text, size_t size)
{
    return memchr(text, '\0', size) != NULL;
}

QuadResult quad_clock_check(const QuadClock *c, char *message)
{
    if (!isfinite(c->start_time) || !isfinite(c->time) || (c->has_stop && !isfinite(c->stop_time)) ||
        (c->has_stop != 0 && c->has_stop != 1) || !quad_terminated_text(c->fault, sizeof c->fault)) {
        snprintf(message, QUAD_MESSAGE_SIZE, "the state's experiment times are not a valid experiment");
        return QUAD_PARAMETER_ERROR;
    }
    return QUAD_OK;
}

QuadResult quad_check_values(const double *values, char *message)
{
    for (int vr = 0; vr < QUAD_N_VARIABLES; ++vr) {
        const double x = values[vr];
        const QuadType type = QUAD_VARIABLES[vr].type;
        const int integer_ok = type != QUAD_INTEGER || (x == floor(x) && x >= -2147483648.0 && x <= 2147483647.0);
        const int boolean_ok = type != QUAD_BOOLEAN || x == 0.0 || x == 1.0;
        if (!integer_ok || !boolean_ok) {
            char text[40];
            quad_repr(x, text, sizeof text);
            snprintf(message, QUAD_MESSAGE_SIZE, "the state's %s = %s is not a%s", QUAD_VARIABLES[vr].name, text,
                     type == QUAD_INTEGER ? " 32-bit Integer" : " Boolean");
            return QUAD_PARAMETER_ERROR;
        }
    }
    return QUAD_OK;
}
