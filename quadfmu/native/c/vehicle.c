/* quadfmu/core/vehicle.py's stepping logic (grid of internal steps, controller samples held
 * between them, open loop before control_start_time, RK45's step control, the singularity and
 * divergence checks) over the formulas generated from the core into quad_model.c.
 *
 * This file holds control flow only: every formula it evaluates is a generated quad_* call.
 * Comparisons and min/max are written as Python evaluates them (min(a, b) keeps a unless
 * b < a), so the C takes the same branches on the same doubles. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "vehicle.h"
#include "geodetic.h"

static QuadResult fail(char *message, QuadResult code, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    vsnprintf(message, QUAD_MESSAGE_SIZE, format, args);
    va_end(args);
    return code;
}

void quad_repr(double x, char *text, size_t size)
{
    /* Python's repr: the shortest digits that round-trip, positional for exponents -4..15,
     * else d.ddde+XX (at least two exponent digits) */
    char digits[40];
    int precision = 0, exponent;
    if (isnan(x)) { snprintf(text, size, "nan"); return; }
    if (isinf(x)) { snprintf(text, size, x > 0 ? "inf" : "-inf"); return; }
    for (precision = 0; precision <= 16; ++precision) {
        snprintf(digits, sizeof digits, "%.*e", precision, x);
        if (strtod(digits, NULL) == x) break;
    }
    exponent = atoi(strchr(digits, 'e') + 1);
    if (exponent < -4 || exponent >= 16) {
        char *e = strchr(digits, 'e');
        *e = '\0';
        snprintf(text, size, "%se%c%02d", digits, exponent < 0 ? '-' : '+', abs(exponent));
        return;
    }
    const int decimals = precision - exponent > 0 ? precision - exponent : 0;
    snprintf(text, size, "%.*f", decimals, x);
    if (!strchr(text, '.')) strncat(text, ".0", size - strlen(text) - 1);
}

static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

/* --- rules (core/limits.py), parameters and initial values ------------------------------------ */
static void value_text(int vr, double value, char *text, size_t size)
{
    /* as Python's repr of the value the core holds: a float, an int or a bool */
    if (QUAD_VARIABLES[vr].type == QUAD_REAL) quad_repr(value, text, size);
    else if (QUAD_VARIABLES[vr].type == QUAD_BOOLEAN) snprintf(text, size, "%s", value != 0.0 ? "True" : "False");
    else snprintf(text, size, "%d", (int)value);
}

static QuadResult variable_error(char *message, QuadResult code, int vr, double value, const char *reason)
{
    char text[40];
    value_text(vr, value, text, sizeof text);
    return fail(message, code, "%s %s=%s: %s", code == QUAD_PARAMETER_ERROR ? "parameter" : "input",
                QUAD_VARIABLES[vr].name, text, reason);
}

static QuadResult parameter_error(char *message, int vr, double value, const char *reason)
{
    return variable_error(message, QUAD_PARAMETER_ERROR, vr, value, reason);
}

static int rule_holds(const QuadRule *rule, double v)
{
    switch (rule->op) {
    case QUAD_RULE_FINITE: return isfinite(v);
    case QUAD_RULE_GT: return v > rule->bound[0];
    case QUAD_RULE_GE: return v >= rule->bound[0];
    case QUAD_RULE_LT: return v < rule->bound[0];
    case QUAD_RULE_LE: return v <= rule->bound[0];
    case QUAD_RULE_ONE_OF:
        for (int i = 0; i < rule->n_bound; ++i)
            if (v == rule->bound[i]) return 1;
        return 0;
    case QUAD_RULE_INTEGER_IN: return v == floor(v) && rule->bound[0] <= v && v < rule->bound[1];
    }
    return 0;
}

/* limits.check: the first rule of the table that `values` (by value reference) break */
static QuadResult check_rules(const QuadRule *rules, int n, const double *values, QuadResult code, char *message)
{
    for (int i = 0; i < n; ++i)
        if (!rule_holds(&rules[i], values[rules[i].vr]))
            return variable_error(message, code, rules[i].vr, values[rules[i].vr], rules[i].reason);
    return QUAD_OK;
}

QuadResult quad_validate_params(const QuadParams *p, char *message)
{
    double values[QUAD_N_VARIABLES];
    quad_values_from_params(p, values);
    QuadResult r = check_rules(QUAD_PARAM_RULES, QUAD_N_PARAM_RULES, values, QUAD_PARAMETER_ERROR, message);
    if (r) return r;
    /* params.validate's checks that relate two fields */
    double inertia[3] = {p->Ixx, p->Iyy, p->Izz}, sum = p->Ixx + p->Iyy + p->Izz;
    for (int i = 0; i < 3; ++i) {
        if (2.0 * inertia[i] > sum * (1.0 + QUAD_INERTIA_TOLERANCE)) {
            double largest = py_max(py_max(p->Ixx, p->Iyy), p->Izz);
            char a[40], b[40], c[40];
            quad_repr(p->Ixx, a, sizeof a); quad_repr(p->Iyy, b, sizeof b); quad_repr(p->Izz, c, sizeof c);
            return fail(message, QUAD_PARAMETER_ERROR, "parameter %s=(%s, %s, %s): %s", p->Izz >= largest ? "Izz" : "Ixx",
                        a, b, c, QUAD_INERTIA_REASON);
        }
    }
    if (!(p->motor_min < p->motor_max && p->motor_max <= 1.0)) {
        char reason[120], text[40];
        quad_repr(p->motor_min, text, sizeof text);
        snprintf(reason, sizeof reason, QUAD_MOTOR_RANGE_REASON, text);
        return parameter_error(message, VR_motor_max, p->motor_max, reason);
    }
    if (p->rotor_radius > 0.0 && !p->ground_contact)
        return parameter_error(message, VR_rotor_radius, p->rotor_radius, QUAD_GROUND_EFFECT_REASON);
    return QUAD_OK;
}

/* SensorConfig.__post_init__ */
static QuadResult validate_sensor_config(const QuadParams *p, char *message)
{
    double values[QUAD_N_VARIABLES];
    quad_values_from_params(p, values);
    return check_rules(QUAD_SENSOR_RULES, QUAD_N_SENSOR_RULES, values, QUAD_PARAMETER_ERROR, message);
}

static QuadResult input_error(char *message, const char *name, double value, const char *reason)
{
    char text[40];
    quad_repr(value, text, sizeof text);
    return fail(message, QUAD_INPUT_ERROR, "input %s=%s: %s", name, text, reason);
}

static QuadResult check_euler_regular(double theta, const double *theta_before, char *message)
{
    const double deg = 180.0 / QUAD_PI;
    if (theta_before && cos(*theta_before) * cos(theta) <= 0.0)
        return fail(message, QUAD_SINGULARITY, QUAD_CROSSED_POLE, *theta_before * deg, theta * deg);
    if (fabs(cos(theta)) < QUAD_SINGULARITY_COS)
        return fail(message, QUAD_SINGULARITY, QUAD_AT_POLE, fabs(cos(theta)), theta * deg);
    return QUAD_OK;
}

/* --- air: turbulence (turbulence.Turbulence) ------------------------------------------------ */
static int turbulence_enabled(const QuadParams *p)
{
    return p->turbulence_intensity > 0.0 || p->turbulence_intensity_z > 0.0;
}

static int air_enabled(const QuadParams *p)
{
    return p->rotor_drag > 0.0 || p->drag_area_x > 0.0 || p->drag_area_y > 0.0 || p->drag_area_z > 0.0 ||
           p->rotor_radius > 0.0;
}

/* the next standard normal of noise_block's Box-Muller pairs: radius first, then angle */
static double next_normal(QuadNoiseStream *stream)
{
    if (stream->has_spare) {
        stream->has_spare = 0;
        return stream->spare;
    }
    const double radius = sqrt(-2.0 * log(1.0 - quad_random(&stream->random)));
    const double angle = 2.0 * QUAD_PI * quad_random(&stream->random);
    stream->spare = radius * sin(angle);
    stream->has_spare = 1;
    return radius * cos(angle);
}

/* turbulence.step_noise(seed, n): the stream is read in order; asked for another step, it is
 * repositioned (reseeded for n's block and read up to n's row) */
static void step_noise(QuadNoiseStream *stream, int seed, long long n, double noise[5])
{
    const long long row = n % QUAD_TURBULENCE_BLOCK;
    if (n != stream->next || row == 0) {
        quad_random_seed(&stream->random, ((uint64_t)seed << 32) | (uint64_t)(n / QUAD_TURBULENCE_BLOCK));
        stream->has_spare = 0;
        for (long long i = 0; i < row * QUAD_TURBULENCE_NOISE_PER_STEP; ++i) next_normal(stream);
    }
    for (int i = 0; i < QUAD_TURBULENCE_NOISE_PER_STEP; ++i) noise[i] = next_normal(stream);
    stream->next = n + 1;
}

static void turbulence_reset(QuadVehicle *v)
{
    double noise[5];
    v->s.turbulence_n = 0;
    v->s.turbulence_noise.next = -1;
    step_noise(&v->s.turbulence_noise, v->turbulence_seed, 0, noise);
    quad_turbulence_stationary(&v->p, noise, v->s.turbulence);
}

/* Turbulence.states_at */
static void turbulence_states_at(QuadVehicle *v, long long n)
{
    while (v->s.turbulence_n < n) {
        double noise[5], z[5];
        v->s.turbulence_n += 1;
        step_noise(&v->s.turbulence_noise, v->turbulence_seed, v->s.turbulence_n, noise);
        quad_turbulence_step(&v->p, v->s.turbulence, noise, v->turbulence_c, z);
        memcpy(v->s.turbulence, z, sizeof z);
    }
}

/* Vehicle._setup_air */
static void setup_air(QuadVehicle *v)
{
    const QuadParams *p = &v->p;
    v->air = air_enabled(p);
    if (v->has_turbulence && v->turbulence_seed == p->turbulence_seed) {
        quad_turbulence_coefficients(p, v->turbulence_c);
    } else if (turbulence_enabled(p) || v->has_turbulence) { /* a new seed: its stream from now on */
        v->has_turbulence = 1;
        v->turbulence_seed = p->turbulence_seed;
        quad_turbulence_coefficients(p, v->turbulence_c);
        turbulence_reset(v);
        turbulence_states_at(v, v->s.steps);
    }
}

/* --- sensors (sensors.SensorModel) ---------------------------------------------------------- */
enum { ACCEL_BIAS = 0, GYRO_BIAS = 3, IMU_NOISE = 6, BARO_NOISE = 12, MAG_NOISE = 13, GPS = 16 };

/* SensorModel.sample: this step's noise over dt of IMU time, and a GPS fix if one is due at t */
static void sensors_sample(QuadVehicle *v, double t, double dt)
{
    const QuadParams *c = &v->p;
    QuadSnapshot *s = &v->s;
    QuadRandom *r = &s->sensor_random;
    double *x = s->sensors;
    if (c->sensor_noise && dt > 0.0) {
        const double root = sqrt(dt);
        for (int i = 0; i < 3; ++i) x[GYRO_BIAS + i] = x[GYRO_BIAS + i] + quad_gauss(r, 0.0, c->gyro_bias_walk * root);
        for (int i = 0; i < 3; ++i)
            x[ACCEL_BIAS + i] = x[ACCEL_BIAS + i] + quad_gauss(r, 0.0, c->accel_bias_walk * root);
        const double white_g = c->gyro_noise / root, white_a = c->accel_noise / root;
        for (int i = 0; i < 3; ++i) x[IMU_NOISE + i] = quad_gauss(r, 0.0, white_a);
        for (int i = 0; i < 3; ++i) x[IMU_NOISE + 3 + i] = quad_gauss(r, 0.0, white_g);
        x[BARO_NOISE] = quad_gauss(r, 0.0, c->baro_noise);
        for (int i = 0; i < 3; ++i) x[MAG_NOISE + i] = quad_gauss(r, 0.0, c->mag_noise);
    }
    const double period = 1.0 / c->gps_rate;
    if (!s->has_gps || t >= s->gps_time + period * (1.0 - 1e-9)) {
        if (!s->has_gps) s->gps_time = t;
        else {
            long long k = (long long)((t - s->gps_time) / period + 1e-9);
            s->gps_time = s->gps_time + period * (double)(k > 1 ? k : 1);
        }
        s->has_gps = 1;
        double px = s->state[0], py = s->state[1], pz = s->state[2], vx = s->state[3], vy = s->state[4],
               vz = s->state[5];
        if (c->sensor_noise) {
            px = px + quad_gauss(r, 0.0, c->gps_noise_h);
            py = py + quad_gauss(r, 0.0, c->gps_noise_h);
            pz = pz + quad_gauss(r, 0.0, c->gps_noise_v);
            vx = vx + quad_gauss(r, 0.0, c->gps_vel_noise);
            vy = vy + quad_gauss(r, 0.0, c->gps_vel_noise);
            vz = vz + quad_gauss(r, 0.0, c->gps_vel_noise);
        }
        quad_enu2geodetic(px, py, pz, c->home_lat, c->home_lon, c->home_alt, x + GPS);
        x[GPS + 3] = vy;
        x[GPS + 4] = vx;
        x[GPS + 5] = -vz;
    }
}

static void sensors_reset(QuadVehicle *v)
{
    memset(v->s.sensors, 0, sizeof v->s.sensors);
    v->s.has_gps = 0;
    v->s.gps_time = -INFINITY;
    const long long seed = v->p.seed;
    quad_random_seed(&v->s.sensor_random, (uint64_t)(seed < 0 ? -seed : seed));
}

void quad_vehicle_reset(QuadVehicle *v)
{
    memset(&v->s, 0, sizeof v->s);
    if (v->quaternion) quad_el_to_quat(&v->p, v->initial, v->s.state);
    else memcpy(v->s.state, v->initial, sizeof v->initial);
    v->s.t = v->start_time;
    v->s.rk45_h = v->p.h;
    if (v->p.ground_contact) {
        double landed, y[QUAD_MAX_STATE];
        if (v->quaternion) quad_ground_quat(&v->p, v->s.state, y, &landed);
        else quad_ground_el(&v->p, v->s.state, y, &landed);
        memcpy(v->s.state, y, sizeof y);
        v->s.landed = landed != 0.0;
    }
    if (v->has_turbulence) turbulence_reset(v);
    sensors_reset(v);
    sensors_sample(v, v->s.t, 0.0);
}

QuadResult quad_vehicle_init(QuadVehicle *v, const QuadParams *p, const double initial[12], double control_start_time,
                             double start_time, char *message)
{
    QuadResult r = validate_sensor_config(p, message); /* the FMU builds the SensorConfig first */
    if (r) return r;
    if ((r = quad_validate_params(p, message))) return r;
    memset(v, 0, sizeof *v);
    v->p = *p;
    v->quaternion = p->formulation == QUAD_FORMULATION_QUATERNION;
    v->n = v->quaternion ? 13 : 12;
    if (!isfinite(control_start_time)) return input_error(message, "control_start_time", control_start_time,
                                                          QUAD_FINITE_REASON);
    if (!isfinite(start_time)) return input_error(message, "start_time", start_time, QUAD_FINITE_REASON);
    for (int i = 0; i < 12; ++i)
        if (!isfinite(initial[i]))
            return input_error(message, QUAD_VARIABLES[QUAD_INITIAL_VRS[i]].name, initial[i], QUAD_INITIAL_REASON);
    if (!v->quaternion && (r = check_euler_regular(initial[7], NULL, message))) return r;
    memcpy(v->initial, initial, sizeof v->initial);
    v->control_start_time = control_start_time;
    v->start_time = start_time;
    setup_air(v);
    quad_vehicle_reset(v);
    return QUAD_OK;
}

QuadResult quad_vehicle_set_params(QuadVehicle *v, const QuadParams *p, char *message)
{
    QuadResult r = quad_validate_params(p, message);
    if (r) return r;
    double now[QUAD_N_VARIABLES], next[QUAD_N_VARIABLES];
    quad_values_from_params(&v->p, now);
    quad_values_from_params(p, next);
    for (int i = 0; i < QUAD_N_FIXED; ++i) {
        const int vr = QUAD_FIXED_VRS[i];
        if (next[vr] != now[vr]) return variable_error(message, QUAD_INPUT_ERROR, vr, next[vr], QUAD_FIXED_REASON);
    }
    const QuadParams before = v->p;
    v->p = *p;
    quad_keep_sensor_config(&before, &v->p); /* the sensors' configuration is the one they started with */
    setup_air(v);
    return QUAD_OK;
}

/* --- inputs ---------------------------------------------------------------------------------- */
static QuadResult validate_inputs(const QuadInputs *in, char *message)
{
    double values[QUAD_N_VARIABLES];
    quad_values_from_inputs(in, values);
    return check_rules(QUAD_INPUT_RULES, QUAD_N_INPUT_RULES, values, QUAD_INPUT_ERROR, message);
}

/* --- stepping -------------------------------------------------------------------------------- */
static void rhs(const QuadVehicle *v, const double *y, const double *u, double *dy)
{
    if (v->quaternion) quad_rhs_quat(&v->p, y, u, dy);
    else quad_rhs_el(&v->p, y, u, dy);
}

static void dopri(const QuadVehicle *v, const double *y, const double *u, double h, const double *k1, double rtol,
                  double atol, double *y_new, double *k7, double *scale)
{
    if (v->quaternion) quad_dopri_quat(&v->p, y, u, h, k1, rtol, atol, y_new, k7, scale);
    else quad_dopri_el(&v->p, y, u, h, k1, rtol, atol, y_new, k7, scale);
}

/* integrators.rk45_advance: exactly over `span` in adaptive steps <= h; the guess in v->s.rk45_h */
static QuadResult rk45_advance(QuadVehicle *v, double *y, const double *u, double span, char *message)
{
    const double h_max = v->p.h, rtol = v->p.rtol, atol = rtol * 1e-3, unit = py_max(1.0, span);
    double t = 0.0, h = py_min(v->s.rk45_h, h_max);
    double k1[QUAD_MAX_STATE], y_new[QUAD_MAX_STATE], k7[QUAD_MAX_STATE], scale;
    long n_ok = 0, n_bad = 0;
    const size_t bytes = (size_t)v->n * sizeof(double);
    rhs(v, y, u, k1);
    while (span - t > 1e-15 * unit) {
        if (n_ok + n_bad >= QUAD_RK45_MAX_STEPS)
            return fail(message, QUAD_DIVERGENCE, QUAD_RK45_TOO_MANY);
        const int last = h >= span - t;
        const double step = last ? span - t : h;
        dopri(v, y, u, step, k1, rtol, atol, y_new, k7, &scale);
        if (!isfinite(scale)) scale = 1e10;
        const double factor = scale == 0.0 ? 5.0 : py_min(5.0, py_max(0.2, 0.9 * pow(scale, -0.2)));
        if (scale <= 1.0) {
            t = last ? span : t + step;
            memcpy(y, y_new, bytes);
            memcpy(k1, k7, bytes);
            ++n_ok;
            /* a last step shortened to hit the end says little about the next one: keep h */
            if (!(last && step < h)) h = py_min(h_max, step * factor);
        } else {
            ++n_bad;
            h = step * factor;
            if (h < 1e-14 * unit) return fail(message, QUAD_DIVERGENCE, QUAD_RK45_UNDERFLOW);
        }
    }
    v->s.rk45_h = h;
    return QUAD_OK;
}

/* Vehicle._check */
static QuadResult check_state(const QuadVehicle *v, const double *s, char *message)
{
    for (int i = 0; i < v->n; ++i) {
        if (!isfinite(s[i])) {
            char text[QUAD_MESSAGE_SIZE]; /* Python's repr of the state tuple */
            size_t used = 0;
            text[used++] = '(';
            for (int j = 0; j < v->n && used < sizeof text - 40; ++j) {
                char number[40];
                quad_repr(s[j], number, sizeof number);
                used += (size_t)snprintf(text + used, sizeof text - used, j ? ", %s" : "%s", number);
            }
            snprintf(text + used, sizeof text - used, ")");
            return fail(message, QUAD_DIVERGENCE, QUAD_NOT_FINITE, v->s.t, text);
        }
    }
    for (int i = 0; i < 3; ++i)
        if (fabs(s[i]) > QUAD_MAX_POSITION || fabs(s[3 + i]) > QUAD_MAX_SPEED)
            return fail(message, QUAD_DIVERGENCE, QUAD_BEYOND_BOUNDS, v->s.t);
    const double *rates = v->quaternion ? s + 10 : s + 9;
    for (int i = 0; i < 3; ++i)
        if (fabs(rates[i]) > QUAD_MAX_RATE) return fail(message, QUAD_DIVERGENCE, QUAD_RATE_BEYOND, v->s.t);
    return QUAD_OK;
}

static void euler_state(const QuadVehicle *v, double el[12])
{
    if (v->quaternion) quad_quat_to_el(&v->p, v->s.state, el);
    else memcpy(el, v->s.state, 12 * sizeof(double));
}

/* Vehicle._control: position hold (mode 2) around the attitude PID */
static void control(QuadVehicle *v, const QuadInputs *in, double speeds[4], int *saturated)
{
    double s[12], eta_ref[3], thrust, sat, integral[3], command[4];
    euler_state(v, s);
    if (in->mode == QUAD_MODE_POSITION) {
        double setpoints[3];
        quad_position_setpoints(&v->p, s, s + 3, s + 6, in->position_ref, setpoints);
        eta_ref[0] = setpoints[0]; eta_ref[1] = setpoints[1]; eta_ref[2] = in->eta_ref[2];
        thrust = setpoints[2];
    } else {
        memcpy(eta_ref, in->eta_ref, sizeof eta_ref);
        thrust = in->thrust_ref;
    }
    quad_attitude_control(&v->p, s + 6, s + 9, eta_ref, thrust, v->s.integral, v->p.h, speeds, &sat, integral, command);
    memcpy(v->s.integral, integral, sizeof integral);
    *saturated = sat != 0.0;
}

static int lagged(const QuadParams *p) { return p->motor_tau_up > 0.0 || p->motor_tau_down > 0.0; }

static int open_loop_mode(int mode) { return mode == QUAD_MODE_ROTOR_SPEEDS || mode == QUAD_MODE_MOTORS; }

/* Vehicle._substep: one internal step of length h */
static QuadResult substep(QuadVehicle *v, const QuadInputs *in, double h, int *any_saturated, char *message)
{
    const QuadParams *p = &v->p;
    double speeds[4], wrench[4], y[QUAD_MAX_STATE], u[8];
    int saturated;
    if (open_loop_mode(in->mode) || v->s.t < v->control_start_time - 1e-9 * p->h) {
        /* open loop: the command depends on the inputs only, so once per advance() call */
        if (!v->has_open_loop) {
            double sat;
            if (in->mode == QUAD_MODE_MOTORS) quad_motor_speeds(p, in->motors, v->open_speeds, &sat);
            else quad_clamp_rotor_speeds(p, in->omega, v->open_speeds, &sat);
            quad_rotor_wrench(p, v->open_speeds, in->efficiency, v->open_wrench);
            v->open_saturated = sat != 0.0;
            v->has_open_loop = 1;
        }
        memcpy(speeds, v->open_speeds, sizeof speeds);
        memcpy(wrench, v->open_wrench, sizeof wrench);
        saturated = v->open_saturated;
        v->s.has_held = 0;
    } else {
        if (v->s.t - (v->start_time + (double)v->s.steps * p->h) <= 1e-9 * p->h || !v->s.has_held) {
            /* the controller samples on the grid only; in between, its command is held */
            control(v, in, v->s.held_speeds, &v->s.held_saturated);
            v->s.has_held = 1;
        }
        memcpy(speeds, v->s.held_speeds, sizeof speeds);
        saturated = v->s.held_saturated;
        quad_rotor_wrench(p, speeds, in->efficiency, wrench);
    }
    if (lagged(p)) { /* the applied speeds follow the commanded ones (motors.lagged_speeds) */
        double applied[4];
        quad_lagged_speeds(p, v->s.omega_applied, speeds, h, applied);
        memcpy(speeds, applied, sizeof speeds);
        quad_rotor_wrench(p, speeds, in->efficiency, wrench);
    }
    memcpy(v->s.omega_applied, speeds, sizeof speeds);
    memcpy(v->s.wrench, wrench, sizeof wrench);
    /* the rhs input (Vehicle._rhs_input): the wrench, the air's velocity, the sum of the rotor speeds */
    memcpy(u, wrench, sizeof wrench);
    if (v->has_turbulence || v->air) { /* Vehicle._air_velocity: input wind plus this grid step's gust */
        double wx = in->wind[0], wy = in->wind[1], wz = in->wind[2];
        if (v->has_turbulence) {
            turbulence_states_at(v, v->s.steps);
            quad_gust(p, v->s.turbulence, wx, wy, v->s.gust);
            wx = wx + v->s.gust[0]; wy = wy + v->s.gust[1]; wz = wz + v->s.gust[2];
        }
        v->s.wind[0] = wx; v->s.wind[1] = wy; v->s.wind[2] = wz;
    }
    memcpy(u + 4, v->s.wind, sizeof v->s.wind);
    u[7] = 0.0 + speeds[0] + speeds[1] + speeds[2] + speeds[3];
    memcpy(y, v->s.state, sizeof y);
    switch (p->integrator) {
    case QUAD_INTEGRATOR_EULER:
        if (v->quaternion) quad_euler_quat(p, v->s.state, u, h, y); else quad_euler_el(p, v->s.state, u, h, y);
        break;
    case QUAD_INTEGRATOR_SEMI_IMPLICIT_EULER:
        if (v->quaternion) quad_semi_implicit_quat(p, v->s.state, u, h, y);
        else quad_semi_implicit_el(p, v->s.state, u, h, y);
        break;
    case QUAD_INTEGRATOR_RK4:
        if (v->quaternion) quad_rk4_quat(p, v->s.state, u, h, y); else quad_rk4_el(p, v->s.state, u, h, y);
        break;
    default:
        if (h > 0.0) {
            QuadResult r = rk45_advance(v, y, u, h, message);
            if (r) return r;
        }
    }
    if (v->quaternion) {
        double normalised[QUAD_MAX_STATE];
        quad_normalise_quat(p, y, normalised);
        memcpy(y, normalised, sizeof y);
    } else {
        QuadResult r = check_state(v, y, message);
        if (r) {
            /* near the pole the Euler-Lagrange equations themselves blow up (W^-1 ~ 1/cos theta): that is
             * the gimbal singularity, whatever the numbers look like */
            const double theta = v->s.state[7], reach = fabs(v->s.state[10]) * h;
            if (fabs(remainder(theta - 0.5 * QUAD_PI, QUAD_PI)) - reach < QUAD_NEAR_POLE) {
                char error[QUAD_MESSAGE_SIZE];
                memcpy(error, message, sizeof error);
                return fail(message, QUAD_SINGULARITY, QUAD_NEAR_POLE_MESSAGE, theta * (180.0 / QUAD_PI), v->s.t, error);
            }
            return r;
        }
        if ((r = check_euler_regular(y[7], &v->s.state[7], message))) return r;
    }
    memcpy(v->s.state, y, sizeof y);
    if (p->ground_contact) {
        double landed;
        if (v->quaternion) quad_ground_quat(p, y, v->s.state, &landed);
        else quad_ground_el(p, y, v->s.state, &landed);
        v->s.landed = landed != 0.0;
    }
    *any_saturated |= saturated;
    return QUAD_OK;
}

/* Vehicle._advance: internal steps on the grid start_time + n h; a point off the grid gets a
 * shortened step to it, and the next call steps back onto the grid. */
static QuadResult advance(QuadVehicle *v, const QuadInputs *in, double duration, char *message)
{
    const double h = v->p.h, end = v->s.t + duration, slack = 1e-9 * h;
    int saturated = 0;
    QuadResult r;
    v->has_open_loop = 0;
    while (end - v->s.t > slack) {
        const int open_loop = open_loop_mode(in->mode) || v->s.t < v->control_start_time - slack;
        if (v->p.integrator == QUAD_INTEGRATOR_RK45 && open_loop && !lagged(&v->p) && !v->has_turbulence) { /* gusts need the grid */
            /* open loop, RK45 takes its own steps (<= h) up to the end or the controller's start */
            const double target = open_loop_mode(in->mode) ? end : py_min(end, v->control_start_time);
            if ((r = substep(v, in, target - v->s.t, &saturated, message))) return r;
            v->s.t = target;
            v->s.steps = (long long)((v->s.t - v->start_time) / h + 1e-9);
            continue;
        }
        const double grid = v->start_time + (double)(v->s.steps + 1) * h;
        if (grid <= end + slack) {
            if ((r = substep(v, in, grid - v->s.t, &saturated, message))) return r;
            v->s.t = grid;
            v->s.steps += 1;
        } else {
            if ((r = substep(v, in, end - v->s.t, &saturated, message))) return r;
            v->s.t = end;
        }
    }
    v->s.saturated = saturated;
    return QUAD_OK;
}

QuadResult quad_vehicle_advance(QuadVehicle *v, const QuadInputs *in, double duration, char *message)
{
    if (!(isfinite(duration) && duration >= 0.0))
        return input_error(message, "step size", duration, QUAD_STEP_SIZE_REASON);
    if (duration > QUAD_MAX_SUBSTEPS * v->p.h) { /* Vehicle.advance's cap on the work of one call */
        char reason[200];
        snprintf(reason, sizeof reason, QUAD_STEP_CAP_REASON, v->p.h);
        return input_error(message, "step size", duration, reason);
    }
    QuadResult r = validate_inputs(in, message);
    if (r) return r;
    const QuadSnapshot before = v->s;
    r = advance(v, in, duration, message);
    if (!r) r = check_state(v, v->s.state, message);
    if (r) v->s = before;
    else sensors_sample(v, v->s.t, duration);
    return r;
}

void quad_vehicle_outputs(const QuadVehicle *v, double out[QUAD_N_OUTPUTS])
{
    const QuadSnapshot *s = &v->s;
    const double air[6] = {s->wind[0], s->wind[1], s->wind[2], s->gust[0], s->gust[1], s->gust[2]};
    if (v->quaternion)
        quad_outputs_quat(&v->p, s->state, s->wrench, s->omega_applied, s->saturated, s->landed, s->sensors, air, out);
    else quad_outputs_el(&v->p, s->state, s->wrench, s->omega_applied, s->saturated, s->landed, s->sensors, air, out);
}

/* --- a saved vehicle from untrusted bytes ------------------------------------------------------ */
static QuadResult bad_field(char *message, const char *name, double value, const char *reason)
{
    char text[40];
    quad_repr(value, text, sizeof text);
    return fail(message, QUAD_PARAMETER_ERROR, "the state's %s = %s: %s", name, text, reason);
}

static int is_flag(int x) { return x == 0 || x == 1; }

static QuadResult check_finite(char *message, const char *name, const double *x, int n)
{
    for (int i = 0; i < n; ++i)
        if (!isfinite(x[i])) return bad_field(message, name, x[i], QUAD_FINITE_REASON);
    return QUAD_OK;
}

static QuadResult check_random(char *message, const char *name, const QuadRandom *r)
{
    if (r->index < 0 || r->index > QUAD_MT_N) return bad_field(message, name, r->index, "generator index out of range");
    if (!is_flag(r->has_gauss_next)) return bad_field(message, name, r->has_gauss_next, "must be 0 or 1");
    if (!isfinite(r->gauss_next)) return bad_field(message, name, r->gauss_next, QUAD_FINITE_REASON);
    return QUAD_OK;
}

QuadResult quad_vehicle_restore(QuadVehicle *v, const QuadVehicle *saved, char *message)
{
    /* What derives from the parameters is derived again, never read: a vehicle built afresh from
     * the saved parameters, initial values and times (validated as at initialisation) ... */
    QuadVehicle fresh;
    QuadResult r = quad_vehicle_init(&fresh, &saved->p, saved->initial, saved->control_start_time, saved->start_time,
                                     message);
    if (r) return r;
    /* ... which keeps the turbulence stream once it was on (Vehicle._setup_air) ... */
    if (!is_flag(saved->has_turbulence)) return bad_field(message, "has_turbulence", saved->has_turbulence, "must be 0 or 1");
    if (saved->has_turbulence) {
        if (saved->turbulence_seed != fresh.p.turbulence_seed)
            return bad_field(message, "turbulence_seed", saved->turbulence_seed, "is not the parameter's");
        fresh.has_turbulence = 1;
        fresh.turbulence_seed = saved->turbulence_seed;
        quad_turbulence_coefficients(&fresh.p, fresh.turbulence_c);
    } else if (fresh.has_turbulence) {
        return bad_field(message, "has_turbulence", 0.0, "turbulence is on in the parameters");
    }
    /* ... and takes the saved snapshot only after checking every field of it */
    const QuadSnapshot *s = &saved->s;
    if ((r = check_finite(message, "state", s->state, fresh.n))) return r;
    if ((r = check_state(&fresh, s->state, message))) return r;
    if (!fresh.quaternion && (r = check_euler_regular(s->state[7], NULL, message))) return r;
    if (!isfinite(s->t)) return bad_field(message, "t", s->t, QUAD_FINITE_REASON);
    const double grid = (s->t - fresh.start_time) / fresh.p.h;
    if (s->steps < 0 || !(fabs(grid - (double)s->steps) <= 1.0 + 1e-6))
        return bad_field(message, "steps", (double)s->steps, "does not match the time t");
    if ((r = check_finite(message, "integral", s->integral, 3))) return r;
    if (!(isfinite(s->rk45_h) && s->rk45_h > 0.0)) return bad_field(message, "rk45_h", s->rk45_h, "must be > 0");
    if (!is_flag(s->saturated) || !is_flag(s->landed) || !is_flag(s->has_held) || !is_flag(s->held_saturated) ||
        !is_flag(s->has_gps) || !is_flag(s->turbulence_noise.has_spare))
        return bad_field(message, "flags", 0.0, "a flag that is neither 0 nor 1");
    if ((r = check_finite(message, "omega_applied", s->omega_applied, 4))) return r;
    if ((r = check_finite(message, "wrench", s->wrench, 4))) return r;
    if ((r = check_finite(message, "held_speeds", s->held_speeds, 4))) return r;
    if ((r = check_finite(message, "wind", s->wind, 3))) return r;
    if ((r = check_finite(message, "gust", s->gust, 3))) return r;
    if ((r = check_finite(message, "turbulence", s->turbulence, 5))) return r;
    if ((r = check_finite(message, "sensors", s->sensors, QUAD_N_SENSOR_STATE))) return r;
    if (s->has_gps ? !isfinite(s->gps_time) : s->gps_time != -INFINITY)
        return bad_field(message, "gps_time", s->gps_time, "does not match has_gps");
    if ((r = check_random(message, "sensor generator", &s->sensor_random))) return r;
    if (fresh.has_turbulence) {
        /* the filter follows the grid: a step count far ahead would make the next step replay it */
        if (s->turbulence_n < s->steps - 1 || s->turbulence_n > s->steps)
            return bad_field(message, "turbulence_n", (double)s->turbulence_n, "does not match the step count");
        if ((r = check_random(message, "turbulence generator", &s->turbulence_noise.random))) return r;
        if (!isfinite(s->turbulence_noise.spare))
            return bad_field(message, "turbulence spare", s->turbulence_noise.spare, QUAD_FINITE_REASON);
    }
    fresh.s = *s;
    for (int i = fresh.n; i < QUAD_MAX_STATE; ++i) fresh.s.state[i] = 0.0;
    *v = fresh;
    return QUAD_OK;
}
