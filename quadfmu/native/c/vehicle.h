/* One closed-loop quadcopter in C: quadfmu/core/vehicle.py's stepping logic over the generated
 * formulas and rules of quad_model.c (its QuadInputs is core.vehicle.Inputs). Plain data, no
 * allocation, no FMI: the FMI 2.0 and 3.0 glue both call these. */
#ifndef QUAD_VEHICLE_H
#define QUAD_VEHICLE_H

#include <stddef.h>
#include "quad_model.h"
#include "pyrandom.h"

#define QUAD_MAX_STATE 13
#define QUAD_MESSAGE_SIZE 1024

typedef enum { QUAD_OK = 0, QUAD_INPUT_ERROR, QUAD_PARAMETER_ERROR, QUAD_SINGULARITY, QUAD_DIVERGENCE } QuadResult;

/* The noise stream of turbulence.noise_block: block n / BLOCK of Random((seed << 32) | block),
 * read in order; `next` is the grid step whose five normals come next. */
typedef struct {
    QuadRandom random;
    long long next;
    int has_spare;
    double spare;
} QuadNoiseStream;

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
    /* air: the air's velocity of the last step and its gust; the Dryden filter states (turbulence) of grid step turbulence_n */
    double wind[3], gust[3];
    long long turbulence_n;
    double turbulence[5];
    QuadNoiseStream turbulence_noise;
    /* sensors (SensorModel): the readings' noise state in model.SENSOR_STATE order, generator, last GPS fix */
    double sensors[QUAD_N_SENSOR_STATE];
    double gps_time;
    int has_gps;
    QuadRandom sensor_random;
} QuadSnapshot;

typedef struct {
    QuadParams p;
    double initial[12];
    double control_start_time, start_time;
    int quaternion, n;
    int air, has_turbulence, turbulence_seed; /* Vehicle._air, Vehicle.turbulence is not None and its seed */
    double turbulence_c[12];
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
/* A vehicle from a saved one that may be corrupt (deserialized bytes): every field is checked,
 * whatever derives from the parameters is derived again; on error `v` is untouched. */
QuadResult quad_vehicle_restore(QuadVehicle *v, const QuadVehicle *saved, char *message);
/* Python's repr of a double (shortest round-trip text), for messages that read like the core's. */
void quad_repr(double x, char *text, size_t size);

#endif
