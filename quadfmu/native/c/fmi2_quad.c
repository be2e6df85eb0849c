/* FMI 2.0 Co-Simulation API of quad_native.fmu (the Reference-FMUs' shape: the API glue once,
 * over a model that is a variable table plus generated formulas).
 *
 * Every variable lives in one array of doubles indexed by value reference (Integers and
 * Booleans are exact in a double). Statuses (docs/native.md):
 *   fmi2Error   a call that cannot be honoured: an unknown value reference or wrong type, an
 *               output or (after initialisation) a fixed parameter set, a call in the wrong
 *               state, a doStep that breaks the co-simulation rules (core/cosim.py: it does not
 *               continue from the last communication point, or ends after the stop time), an
 *               invalid setup at fmi2ExitInitializationMode (and every doStep after), a
 *               serialized state that is not a valid one of this build;
 *   fmi2Discard doStep could not advance (non-finite or out-of-range input, rejected parameter
 *               change, Euler singularity, divergence): the state is as before the call.
 * Every error or discard logs its reason (category logStatusError), whatever loggingOn says. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "cosim.h"
#include "quad_guid.h"

#define STATE_MAGIC 0x71756164u /* "quad" */

typedef enum { INSTANTIATED, INITIALISATION, STEPPING, TERMINATED } Phase;

/* The part of an instance that fmi2GetFMUstate saves: plain data, so serialising is a copy. */
typedef struct {
    unsigned magic, size;
    char guid[64];
    Phase phase;
    double values[QUAD_N_VARIABLES];
    QuadClock clock;
    int has_vehicle, params_dirty;
    QuadVehicle vehicle;
    char fault[QUAD_MESSAGE_SIZE + 32];
} Saved;

typedef struct {
    Saved s;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    int logging_on;
    int outputs_valid;
} Instance;

static void log_message(Instance *m, fmi2Status status, const char *category, const char *format, ...)
{
    char text[2 * QUAD_MESSAGE_SIZE];
    va_list args;
    if (!m->logger || (status == fmi2OK && !m->logging_on)) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    m->logger(m->environment, m->name, status, category, "%s", text);
}

#define ERROR(m, ...) (log_message((m), fmi2Error, "logStatusError", __VA_ARGS__), fmi2Error)
#define DISCARD(m, ...) (log_message((m), fmi2Error, "logStatusError", __VA_ARGS__), fmi2Discard)

static void start_values(Instance *m)
{
    for (int i = 0; i < QUAD_N_VARIABLES; ++i) m->s.values[i] = QUAD_VARIABLES[i].start;
}

static QuadResult build_vehicle(const Saved *s, QuadVehicle *v, char *message)
{
    QuadParams p;
    double initial[12];
    quad_params_from_values(s->values, &p);
    for (int i = 0; i < 12; ++i) initial[i] = s->values[QUAD_INITIAL_VRS[i]];
    return quad_vehicle_init(v, &p, initial, s->values[VR_control_start_time], s->clock.start_time, message);
}

/* Outputs are computed when read, from the vehicle (before initialisation: from the start values). */
static void refresh_outputs(Instance *m)
{
    double out[QUAD_N_OUTPUTS];
    if (m->outputs_valid) return;
    QuadVehicle scratch;
    const QuadVehicle *v = &m->s.vehicle;
    char message[QUAD_MESSAGE_SIZE];
    int ok = m->s.has_vehicle;
    if (!ok && m->s.phase != STEPPING && m->s.phase != TERMINATED) {
        ok = build_vehicle(&m->s, &scratch, message) == QUAD_OK;
        v = &scratch;
    }
    if (ok) quad_vehicle_outputs(v, out);
    for (int i = 0; i < QUAD_N_OUTPUTS; ++i) {
        const int vr = QUAD_OUTPUT_VRS[i];
        m->s.values[vr] = ok ? out[i] : (QUAD_VARIABLES[vr].type == QUAD_REAL ? NAN : 0.0);
    }
    m->outputs_valid = 1;
}

static const char *type_name(QuadType t)
{
    return t == QUAD_REAL ? "Real" : t == QUAD_INTEGER ? "Integer" : t == QUAD_BOOLEAN ? "Boolean" : "String";
}

static fmi2Status check_reference(Instance *m, fmi2ValueReference vr, QuadType type, const char *call)
{
    if (vr >= QUAD_N_VARIABLES) return ERROR(m, "%s: unknown value reference %u", call, vr);
    if (QUAD_VARIABLES[vr].type != type)
        return ERROR(m, "%s: value reference %u (%s) is of type %s", call, vr, QUAD_VARIABLES[vr].name,
                     type_name(QUAD_VARIABLES[vr].type));
    return fmi2OK;
}

static fmi2Status check_settable(Instance *m, fmi2ValueReference vr, const char *call)
{
    const QuadVariable *v = &QUAD_VARIABLES[vr];
    if (v->causality == QUAD_OUTPUT) return ERROR(m, "%s: %s is an output; it cannot be set", call, v->name);
    if (v->causality == QUAD_PARAMETER && v->fixed && m->s.phase != INSTANTIATED && m->s.phase != INITIALISATION)
        return ERROR(m, "%s: parameter %s is fixed after initialisation", call, v->name);
    if (m->s.phase == TERMINATED) return ERROR(m, "%s: the instance is terminated", call);
    return fmi2OK;
}

static void store(Instance *m, fmi2ValueReference vr, double value)
{
    m->s.values[vr] = value;
    if (m->s.phase == STEPPING && QUAD_VARIABLES[vr].causality == QUAD_PARAMETER) m->s.params_dirty = 1;
    if (!m->s.has_vehicle) m->outputs_valid = 0;
}

/* --- the API ------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    if (nCategories && !categories) return ERROR(m, "fmi2SetDebugLogging: %zu categories, no array", nCategories);
    for (size_t i = 0; i < nCategories; ++i)
        if (!categories[i] || (strcmp(categories[i], "logStatusWarning") && strcmp(categories[i], "logStatusError") &&
                               strcmp(categories[i], "logAll")))
            return ERROR(m, "fmi2SetDebugLogging: unknown log category %s", categories[i] ? categories[i] : "(null)");
    m->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    void *environment = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "quad_native";
    if (fmuType != fmi2CoSimulation) {
        if (logger) logger(environment, name, fmi2Error, "logStatusError", "%s",
                           "fmi2Instantiate: quad_native is a Co-Simulation FMU only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, QUAD_GUID)) {
        if (logger) logger(environment, name, fmi2Error, "logStatusError",
                           "fmi2Instantiate: GUID %s is not this build's %s", fmuGUID ? fmuGUID : "(null)", QUAD_GUID);
        return NULL;
    }
    Instance *m = (Instance *)calloc(1, sizeof *m);
    if (!m) return NULL;
    m->name = (char *)malloc(strlen(name) + 1);
    if (!m->name) { free(m); return NULL; }
    strcpy(m->name, name);
    m->logger = logger;
    m->environment = environment;
    m->logging_on = loggingOn != fmi2False;
    m->s.magic = STATE_MAGIC;
    m->s.size = (unsigned)sizeof(Saved);
    snprintf(m->s.guid, sizeof m->s.guid, "%s", QUAD_GUID);
    m->s.phase = INSTANTIATED;
    quad_clock_reset(&m->s.clock);
    start_values(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *m = (Instance *)c;
    if (!m) return;
    free(m->name);
    free(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *m = (Instance *)c;
    (void)toleranceDefined; (void)tolerance;
    if (!m) return fmi2Error;
    if (m->s.phase != INSTANTIATED)
        return ERROR(m, "fmi2SetupExperiment refused: only allowed before fmi2EnterInitializationMode");
    m->outputs_valid = 0;
    if (!quad_clock_setup(&m->s.clock, startTime, stopTimeDefined != fmi2False, stopTime))
        return ERROR(m, "fmi2SetupExperiment refused: %s", m->s.clock.fault);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    if (m->s.phase != INSTANTIATED) return ERROR(m, "fmi2EnterInitializationMode: only after instantiation or reset");
    m->s.phase = INITIALISATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    if (m->s.phase != INITIALISATION) return ERROR(m, "fmi2ExitInitializationMode: not in initialisation mode");
    m->s.phase = STEPPING;
    m->s.clock.time = m->s.clock.start_time;
    m->outputs_valid = 0;
    char message[QUAD_MESSAGE_SIZE];
    if (build_vehicle(&m->s, &m->s.vehicle, message) != QUAD_OK) {
        m->s.has_vehicle = 0;
        snprintf(m->s.fault, sizeof m->s.fault, QUAD_SETUP_FAULT, message);
        return ERROR(m, "%s", m->s.fault);
    }
    m->s.has_vehicle = 1;
    m->s.fault[0] = '\0';
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    m->s.phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    m->s.phase = INSTANTIATED;
    quad_clock_reset(&m->s.clock);
    m->s.has_vehicle = 0;
    m->s.params_dirty = 0;
    m->s.fault[0] = '\0';
    m->outputs_valid = 0;
    start_values(m);
    return fmi2OK;
}

#define GETTER(fn, ctype, qtype, convert)                                                                    \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ctype value[])                 \
    {                                                                                                         \
        Instance *m = (Instance *)c;                                                                          \
        if (!m) return fmi2Error;                                                                             \
        if (nvr && (!vr || !value)) return ERROR(m, #fn ": null arguments");                                 \
        for (size_t i = 0; i < nvr; ++i)                                                                      \
            if (check_reference(m, vr[i], qtype, #fn) != fmi2OK) return fmi2Error;                            \
        refresh_outputs(m);                                                                                   \
        for (size_t i = 0; i < nvr; ++i) value[i] = convert(m->s.values[vr[i]]);                              \
        return fmi2OK;                                                                                        \
    }

#define AS_REAL(x) (x)
#define AS_INTEGER(x) ((fmi2Integer)(x))
#define AS_BOOLEAN(x) ((x) != 0.0 ? fmi2True : fmi2False)
GETTER(fmi2GetReal, fmi2Real, QUAD_REAL, AS_REAL)
GETTER(fmi2GetInteger, fmi2Integer, QUAD_INTEGER, AS_INTEGER)
GETTER(fmi2GetBoolean, fmi2Boolean, QUAD_BOOLEAN, AS_BOOLEAN)

#define SETTER(fn, ctype, qtype, convert)                                                                    \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const ctype value[])           \
    {                                                                                                         \
        Instance *m = (Instance *)c;                                                                          \
        if (!m) return fmi2Error;                                                                             \
        if (nvr && (!vr || !value)) return ERROR(m, #fn ": null arguments");                                 \
        for (size_t i = 0; i < nvr; ++i)                                                                      \
            if (check_reference(m, vr[i], qtype, #fn) != fmi2OK || check_settable(m, vr[i], #fn) != fmi2OK)   \
                return fmi2Error;                                                                             \
        for (size_t i = 0; i < nvr; ++i) store(m, vr[i], convert(value[i]));                                  \
        return fmi2OK;                                                                                        \
    }

#define FROM_REAL(x) (x)
#define FROM_INTEGER(x) ((double)(x))
#define FROM_BOOLEAN(x) ((x) ? 1.0 : 0.0)
SETTER(fmi2SetReal, fmi2Real, QUAD_REAL, FROM_REAL)
SETTER(fmi2SetInteger, fmi2Integer, QUAD_INTEGER, FROM_INTEGER)
SETTER(fmi2SetBoolean, fmi2Boolean, QUAD_BOOLEAN, FROM_BOOLEAN)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *m = (Instance *)c;
    (void)value;
    if (!m) return fmi2Error;
    return nvr ? ERROR(m, "fmi2GetString: quad_native has no String variables (value reference %u)", vr ? vr[0] : 0)
               : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *m = (Instance *)c;
    (void)value;
    if (!m) return fmi2Error;
    return nvr ? ERROR(m, "fmi2SetString: quad_native has no String variables (value reference %u)", vr ? vr[0] : 0)
               : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *m = (Instance *)c;
    char message[QUAD_MESSAGE_SIZE];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!m) return fmi2Error;
    const double t = currentCommunicationPoint, dt = communicationStepSize;
    if (m->s.phase == TERMINATED) return ERROR(m, QUAD_STEP_REFUSED, t, dt, QUAD_TERMINATED);
    if (m->s.phase != STEPPING) return ERROR(m, QUAD_STEP_REFUSED, t, dt, QUAD_NOT_INITIALISED);
    if (quad_step_refused(&m->s.clock, t, dt, message)) return ERROR(m, QUAD_STEP_REFUSED, t, dt, message);
    if (!m->s.has_vehicle) return ERROR(m, "%s", m->s.fault[0] ? m->s.fault : "doStep without a valid model");
    QuadVehicle *v = &m->s.vehicle;
    if (m->s.params_dirty) {
        QuadParams p;
        quad_params_from_values(m->s.values, &p);
        m->s.params_dirty = 0;
        if (quad_vehicle_set_params(v, &p, message) != QUAD_OK) {
            quad_values_from_params(&v->p, m->s.values); /* keep the parameters the model still runs with */
            return DISCARD(m, QUAD_PARAMETER_CHANGE, message);
        }
        v->control_start_time = m->s.values[VR_control_start_time];
    }
    QuadInputs in;
    quad_inputs_from_values(m->s.values, &in);
    const QuadResult r = quad_vehicle_advance(v, &in, dt, message);
    m->outputs_valid = 0;
    if (r != QUAD_OK) return DISCARD(m, QUAD_STEP_FAILED, t, message);
    m->s.clock.time = t + dt;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    Instance *m = (Instance *)c;
    return m ? ERROR(m, "fmi2CancelStep: doStep is synchronous; nothing to cancel") : fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *m = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    return m ? ERROR(m, "fmi2SetRealInputDerivatives: canInterpolateInputs is false") : fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *m = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    return m ? ERROR(m, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0") : fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *m = (Instance *)c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return m ? ERROR(m, "fmi2GetDirectionalDerivative: providesDirectionalDerivative is false") : fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *call)
{
    Instance *m = (Instance *)c;
    return m ? (log_message(m, fmi2Discard, "logStatusWarning", "%s: doStep never runs asynchronously", call),
                fmi2Discard)
             : fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *m = (Instance *)c;
    if (m && s == fmi2LastSuccessfulTime && value) {
        *value = m->s.has_vehicle ? m->s.vehicle.s.t : m->s.clock.start_time;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

/* --- FMU state: a copy of Saved -------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    if (!state) return ERROR(m, "fmi2GetFMUstate: null state pointer");
    Saved *saved = *state ? (Saved *)*state : (Saved *)malloc(sizeof *saved);
    if (!saved) return ERROR(m, "fmi2GetFMUstate: out of memory");
    *saved = m->s;
    *state = saved;
    return fmi2OK;
}

static fmi2Status check_saved(Instance *m, const Saved *saved, const char *call)
{
    if (saved->magic != STATE_MAGIC || saved->size != sizeof(Saved) ||
        !quad_terminated_text(saved->guid, sizeof saved->guid) || strcmp(saved->guid, QUAD_GUID))
        return ERROR(m, "%s: not a state of this build of quad_native (GUID %s)", call, QUAD_GUID);
    return fmi2OK;
}

/* A state from bytes is untrusted input: every field is checked before it is used, and the
 * vehicle is rebuilt from the saved parameters (quad_vehicle_restore). */
static fmi2Status check_bytes(Instance *m, Saved *probe)
{
    char message[QUAD_MESSAGE_SIZE];
    const char *call = "fmi2DeSerializeFMUstate refused";
    if (check_saved(m, probe, call) != fmi2OK) return fmi2Error;
    if (probe->phase != INSTANTIATED && probe->phase != INITIALISATION && probe->phase != STEPPING &&
        probe->phase != TERMINATED)
        return ERROR(m, "%s: the state's phase %d is none of this FMU's", call, (int)probe->phase);
    if (!quad_terminated_text(probe->fault, sizeof probe->fault))
        return ERROR(m, "%s: the state's fault text is not terminated", call);
    if ((probe->has_vehicle != 0 && probe->has_vehicle != 1) || (probe->params_dirty != 0 && probe->params_dirty != 1))
        return ERROR(m, "%s: the state's flags are neither 0 nor 1", call);
    if (probe->has_vehicle && probe->phase != STEPPING && probe->phase != TERMINATED)
        return ERROR(m, "%s: the state has a vehicle before initialisation", call);
    if (quad_check_values(probe->values, message) || quad_clock_check(&probe->clock, message))
        return ERROR(m, "%s: %s", call, message);
    if (probe->has_vehicle) {
        QuadVehicle checked;
        if (quad_vehicle_restore(&checked, &probe->vehicle, message) != QUAD_OK)
            return ERROR(m, "%s: the saved vehicle is not valid: %s", call, message);
        probe->vehicle = checked;
    } else {
        memset(&probe->vehicle, 0, sizeof probe->vehicle);
    }
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    if (!state) return ERROR(m, "fmi2SetFMUstate: null state");
    if (check_saved(m, (const Saved *)state, "fmi2SetFMUstate") != fmi2OK) return fmi2Error;
    m->s = *(const Saved *)state;
    m->outputs_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    if (!c || !size) return fmi2Error;
    *size = sizeof(Saved);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    Instance *m = (Instance *)c;
    if (!m) return fmi2Error;
    if (!state || !bytes || size < sizeof(Saved)) return ERROR(m, "fmi2SerializeFMUstate: need %zu bytes", sizeof(Saved));
    memcpy(bytes, state, sizeof(Saved));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    Instance *m = (Instance *)c;
    Saved probe;
    if (!m) return fmi2Error;
    if (!bytes || !state || size != sizeof(Saved))
        return ERROR(m, "fmi2DeSerializeFMUstate refused: %zu bytes; a state of this build has %zu", size,
                     sizeof(Saved));
    memcpy(&probe, bytes, sizeof probe);
    if (check_bytes(m, &probe) != fmi2OK) return fmi2Error;
    Saved *saved = *state ? (Saved *)*state : (Saved *)malloc(sizeof *saved);
    if (!saved) return ERROR(m, "fmi2DeSerializeFMUstate: out of memory");
    *saved = probe;
    *state = saved;
    return fmi2OK;
}
