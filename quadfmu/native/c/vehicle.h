/* One closed-loop quadcopter in C: quadfmu/core/vehicle.py's stepping logic over the generated
 * formulas of quad_model.c. Plain data, no allocation, no FMI. */
#ifndef QUAD_VEHICLE_H
#define QUAD_VEHICLE_H

#include <stddef.h>
#include "quad_model.h"

#define QUAD_MAX_STATE 13
#define QUAD_MESSAGE_SIZE 600

typedef enum { QUAD_OK = 0, QUAD_INPUT_ERROR, QUAD_PARAMETER_ERROR, QUAD_SINGULARITY, QUAD_DIVERGENCE } QuadResult;

typedef struct {
    int mode;
    double omega[4], eta_ref[3], thrust_ref, position_ref[3], efficiency[4];
} QuadInputs;

/* Everything that determines the future (Vehicle.snapshot). */
typedef struct {
    double state[QUAD_MAX_STATE];
    double t;
    long long steps;
    double integral[3];
    double rk45_h;
    int saturated, landed;
    double omega_applied[4], wrench[4];
    int has_held, held_saturated;
    double held_speeds[4];
} QuadSnapshot;

typedef struct {
    QuadParams p;
    double initial[12];
    double control_start_time, start_time;
    int quaternion, n;
    QuadSnapshot s;
    /* the open-loop command of the current advance() call */
    int has_open_loop, open_saturated;
    double open_speeds[4], open_wrench[4];
} QuadVehicle;

/* Params.validate, with its messages. */
QuadResult quad_validate_params(const QuadParams *p, char *message);
QuadResult quad_vehicle_init(QuadVehicle *v, const QuadParams *p, const double initial[12], double control_start_time,
                             double start_time, char *message);
void quad_vehicle_reset(QuadVehicle *v);
/* Vehicle.advance: on error the vehicle is as before the call and `message` says why. */
QuadResult quad_vehicle_advance(QuadVehicle *v, const QuadInputs *in, double duration, char *message);
/* Vehicle.set_params: tunable parameters only. */
QuadResult quad_vehicle_set_params(QuadVehicle *v, const QuadParams *p, char *message);
void quad_vehicle_outputs(const QuadVehicle *v, double out[QUAD_N_OUTPUTS]);
/* Python's repr of a double (shortest round-trip text), for messages that read like the core's. */
void quad_repr(double x, char *text, size_t size);

#endif
