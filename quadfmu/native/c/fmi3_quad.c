/* FMI 3.0 Co-Simulation API of quad_native: a thin layer over the FMI 2.0 API of fmi2_quad.c.
 *
 * Every call is translated to its FMI 2.0 twin, so both FMUs run the same checks, refusals and
 * stepping code and give the same doubles; the library exports both APIs (the FMI 2.0 FMU and
 * the FMI 3.0 FMU carry the same binary). What FMI 3.0 adds and quad_native has not (event
 * mode, early return, clocks, Model Exchange, Scheduled Execution, types other than Float64,
 * Int32 and Boolean) is refused with fmi3Error and a logged reason; fmi3DoStep never returns
 * early (canReturnEarlyAfterIntermediateUpdate is false). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "quad_model.h"

/* FMI 3.0's independent variable, after the model's: modelDescription.xml's `time` */
#define TIME_VR ((fmi3ValueReference)QUAD_N_VARIABLES)

/* fmi2Integer is the C int: Int32 arrays pass straight through */
typedef char int_is_32_bits[sizeof(fmi2Integer) == sizeof(fmi3Int32) ? 1 : -1];

typedef struct {
    fmi2Component inner;
    char *name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Instance3;

static void log3(const Instance3 *m, fmi3Status status, const char *format, ...)
{
    char text[1024];
    va_list args;
    if (!m->log) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    m->log(m->environment, status, "logStatusError", text);
}

/* fmi2_quad.c logs through an FMI 2.0 callback (printf-style); this passes its text on. */
static void forward_log(fmi2ComponentEnvironment environment, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    const Instance3 *m = (const Instance3 *)environment;
    char text[2048];
    va_list args;
    (void)instanceName;
    if (!m || !m->log) return;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    m->log(m->environment, status <= fmi2Fatal ? (fmi3Status)status : fmi3Warning, category, text);
}

static fmi3Status status3(fmi2Status s) { return s <= fmi2Fatal ? (fmi3Status)s : fmi3Error; }

#define INNER(instance) (((Instance3 *)(instance))->inner)
#define REFUSE(instance, ...) ((instance) ? (log3((Instance3 *)(instance), fmi3Error, __VA_ARGS__), fmi3Error) : fmi3Error)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    if (!instance) return fmi3Error;
    return status3(fmi2SetDebugLogging(INNER(instance), loggingOn ? fmi2True : fmi2False, nCategories, categories));
}

static void refuse_instantiation(fmi3LogMessageCallback log, fmi3InstanceEnvironment environment, const char *why)
{
    if (log) log(environment, fmi3Error, "logStatusError", why);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    refuse_instantiation(logMessage, instanceEnvironment,
                         "fmi3InstantiateModelExchange: quad_native is a Co-Simulation FMU only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    refuse_instantiation(logMessage, instanceEnvironment,
                         "fmi3InstantiateScheduledExecution: quad_native is a Co-Simulation FMU only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    /* earlyReturnAllowed only permits an early return; quad_native never takes one */
    (void)earlyReturnAllowed;
    if (eventModeUsed) {
        refuse_instantiation(logMessage, instanceEnvironment,
                             "fmi3InstantiateCoSimulation: quad_native has no event mode (hasEventMode is false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables) {
        refuse_instantiation(logMessage, instanceEnvironment,
                             "fmi3InstantiateCoSimulation: quad_native has no intermediate update "
                             "(providesIntermediateUpdate is false): required intermediate variables cannot be given");
        return NULL;
    }
    const char *name = instanceName ? instanceName : "quad_native";
    Instance3 *m = (Instance3 *)calloc(1, sizeof *m);
    if (!m) return NULL;
    m->name = (char *)malloc(strlen(name) + 1);
    if (!m->name) { free(m); return NULL; }
    strcpy(m->name, name);
    m->environment = instanceEnvironment;
    m->log = logMessage;
    const fmi2CallbackFunctions callbacks = {forward_log, calloc, free, NULL, m};
    m->inner = fmi2Instantiate(name, fmi2CoSimulation, instantiationToken, NULL, &callbacks,
                               visible ? fmi2True : fmi2False, loggingOn ? fmi2True : fmi2False);
    if (!m->inner) {
        free(m->name);
        free(m);
        return NULL;
    }
    return m;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance3 *m = (Instance3 *)instance;
    if (!m) return;
    fmi2FreeInstance(m->inner);
    free(m->name);
    free(m);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    if (!instance) return fmi3Error;
    const fmi2Status s = fmi2SetupExperiment(INNER(instance), toleranceDefined ? fmi2True : fmi2False, tolerance,
                                             startTime, stopTimeDefined ? fmi2True : fmi2False, stopTime);
    if (s > fmi2Warning) return status3(s);
    return status3(fmi2EnterInitializationMode(INNER(instance)));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return instance ? status3(fmi2ExitInitializationMode(INNER(instance))) : fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return instance ? status3(fmi2Terminate(INNER(instance))) : fmi3Error;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return instance ? status3(fmi2Reset(INNER(instance))) : fmi3Error;
}

/* Scalar variables only: one value per value reference. */
static fmi3Status check_counts(fmi3Instance instance, size_t nValueReferences, size_t nValues, const char *call)
{
    if (nValues != nValueReferences)
        return REFUSE(instance, "%s: %zu values for %zu value references (every variable is a scalar)", call, nValues,
                      nValueReferences);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    if (!instance || check_counts(instance, nValueReferences, nValues, "fmi3GetFloat64") != fmi3OK) return fmi3Error;
    size_t i = 0;
    while (i < nValueReferences && valueReferences && valueReferences[i] != TIME_VR) ++i;
    if (i == nValueReferences) return status3(fmi2GetReal(INNER(instance), valueReferences, nValueReferences, values));
    /* the list names `time`: one value at a time */
    for (i = 0; i < nValueReferences; ++i) {
        const fmi2Status s = valueReferences[i] == TIME_VR
            ? fmi2GetRealStatus(INNER(instance), fmi2LastSuccessfulTime, values + i)
            : fmi2GetReal(INNER(instance), valueReferences + i, 1, values + i);
        if (s != fmi2OK) return status3(s);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    if (!instance || check_counts(instance, nValueReferences, nValues, "fmi3SetFloat64") != fmi3OK) return fmi3Error;
    for (size_t i = 0; i < nValueReferences && valueReferences; ++i)
        if (valueReferences[i] == TIME_VR)
            return REFUSE(instance, "fmi3SetFloat64: time (value reference %u) is the independent variable; "
                                    "it cannot be set", TIME_VR);
    return status3(fmi2SetReal(INNER(instance), valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    if (!instance || check_counts(instance, nValueReferences, nValues, "fmi3GetInt32") != fmi3OK) return fmi3Error;
    return status3(fmi2GetInteger(INNER(instance), valueReferences, nValueReferences, (fmi2Integer *)values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    if (!instance || check_counts(instance, nValueReferences, nValues, "fmi3SetInt32") != fmi3OK) return fmi3Error;
    return status3(fmi2SetInteger(INNER(instance), valueReferences, nValueReferences, (const fmi2Integer *)values));
}

/* fmi3Boolean is a C bool, fmi2Boolean an int: converted in chunks. The checks of the whole call
 * come first (one FMI 2.0 call with no values), so a bad reference late in the list sets nothing. */
#define BOOLEAN_CHUNK 64

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    fmi2Boolean chunk[BOOLEAN_CHUNK];
    if (!instance || check_counts(instance, nValueReferences, nValues, "fmi3GetBoolean") != fmi3OK) return fmi3Error;
    if (nValueReferences && (!valueReferences || !values)) return REFUSE(instance, "fmi3GetBoolean: null arguments");
    for (size_t done = 0; done < nValueReferences; done += BOOLEAN_CHUNK) {
        const size_t n = nValueReferences - done < BOOLEAN_CHUNK ? nValueReferences - done : BOOLEAN_CHUNK;
        const fmi2Status s = fmi2GetBoolean(INNER(instance), valueReferences + done, n, chunk);
        if (s != fmi2OK) return status3(s);
        for (size_t i = 0; i < n; ++i) values[done + i] = chunk[i] != fmi2False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    fmi2Boolean chunk[BOOLEAN_CHUNK];
    if (!instance || check_counts(instance, nValueReferences, nValues, "fmi3SetBoolean") != fmi3OK) return fmi3Error;
    if (nValueReferences && (!valueReferences || !values)) return REFUSE(instance, "fmi3SetBoolean: null arguments");
    /* validate every reference before anything is set */
    for (size_t i = 0; i < nValueReferences; ++i) {
        fmi2Boolean current;
        const fmi2Status s = fmi2GetBoolean(INNER(instance), valueReferences + i, 1, &current);
        if (s != fmi2OK) return status3(s);
    }
    for (size_t done = 0; done < nValueReferences; done += BOOLEAN_CHUNK) {
        const size_t n = nValueReferences - done < BOOLEAN_CHUNK ? nValueReferences - done : BOOLEAN_CHUNK;
        for (size_t i = 0; i < n; ++i) chunk[i] = values[done + i] ? fmi2True : fmi2False;
        const fmi2Status s = fmi2SetBoolean(INNER(instance), valueReferences + done, n, chunk);
        if (s != fmi2OK) return status3(s);
    }
    return fmi3OK;
}

/* The types quad_native has no variables of. */
#define NO_VARIABLES(type, ctype)                                                                             \
    fmi3Status fmi3Get##type(fmi3Instance instance, const fmi3ValueReference valueReferences[],               \
                             size_t nValueReferences, ctype values[], size_t nValues)                         \
    {                                                                                                         \
        (void)values; (void)nValues;                                                                          \
        if (!nValueReferences) return instance ? fmi3OK : fmi3Error;                                          \
        return REFUSE(instance, "fmi3Get" #type ": quad_native has no " #type " variables (value reference %u)", \
                      valueReferences ? valueReferences[0] : 0u);                                             \
    }                                                                                                         \
    fmi3Status fmi3Set##type(fmi3Instance instance, const fmi3ValueReference valueReferences[],               \
                             size_t nValueReferences, const ctype values[], size_t nValues)                   \
    {                                                                                                         \
        (void)values; (void)nValues;                                                                          \
        if (!nValueReferences) return instance ? fmi3OK : fmi3Error;                                          \
        return REFUSE(instance, "fmi3Set" #type ": quad_native has no " #type " variables (value reference %u)", \
                      valueReferences ? valueReferences[0] : 0u);                                             \
    }

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences ? REFUSE(instance, "fmi3GetBinary: quad_native has no Binary variables")
                            : (instance ? fmi3OK : fmi3Error);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    return nValueReferences ? REFUSE(instance, "fmi3SetBinary: quad_native has no Binary variables")
                            : (instance ? fmi3OK : fmi3Error);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values;
    return REFUSE(instance, "fmi3GetClock: quad_native has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)valueReferences; (void)nValueReferences; (void)values;
    return REFUSE(instance, "fmi3SetClock: quad_native has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return REFUSE(instance, "fmi3GetNumberOfVariableDependencies: quad_native declares no dependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return REFUSE(instance, "fmi3GetVariableDependencies: quad_native declares no dependencies");
}

/* --- FMU state: the FMI 2.0 state, unchanged ----------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return instance ? status3(fmi2GetFMUstate(INNER(instance), FMUState)) : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return instance ? status3(fmi2SetFMUstate(INNER(instance), FMUState)) : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return instance ? status3(fmi2FreeFMUstate(INNER(instance), FMUState)) : fmi3Error;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    return instance ? status3(fmi2SerializedFMUstateSize(INNER(instance), FMUState, size)) : fmi3Error;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    return instance ? status3(fmi2SerializeFMUstate(INNER(instance), FMUState, (fmi2Byte *)serializedState, size))
                    : fmi3Error;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return instance
               ? status3(fmi2DeSerializeFMUstate(INNER(instance), (const fmi2Byte *)serializedState, size, FMUState))
               : fmi3Error;
}

/* --- what quad_native does not provide ------------------------------------------------------- */
/* a refusal needs none of the arguments its signature must have */
#pragma GCC diagnostic ignored "-Wunused-parameter"
#define NOT_PROVIDED(call, params, why)                                                                        \
    fmi3Status call params { return REFUSE(instance, #call ": " why); }

NOT_PROVIDED(fmi3GetDirectionalDerivative,
             (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
              const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
              fmi3Float64 sensitivity[], size_t nSensitivity),
             "providesDirectionalDerivatives is false")
NOT_PROVIDED(fmi3GetAdjointDerivative,
             (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
              const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
              fmi3Float64 sensitivity[], size_t nSensitivity),
             "providesAdjointDerivatives is false")
NOT_PROVIDED(fmi3EnterConfigurationMode, (fmi3Instance instance), "quad_native has no structural parameters")
NOT_PROVIDED(fmi3ExitConfigurationMode, (fmi3Instance instance), "quad_native has no structural parameters")
NOT_PROVIDED(fmi3GetIntervalDecimal,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3GetIntervalFraction,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3GetShiftDecimal,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3Float64 shifts[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3GetShiftFraction,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3SetIntervalDecimal,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3Float64 intervals[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3SetIntervalFraction,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3SetShiftDecimal,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3Float64 shifts[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3SetShiftFraction,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
             "quad_native has no clocks")
NOT_PROVIDED(fmi3EvaluateDiscreteStates, (fmi3Instance instance), "quad_native has no event mode")
NOT_PROVIDED(fmi3UpdateDiscreteStates,
             (fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
              fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
              fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime),
             "quad_native has no event mode")
NOT_PROVIDED(fmi3EnterEventMode, (fmi3Instance instance), "quad_native has no event mode (hasEventMode is false)")
NOT_PROVIDED(fmi3EnterStepMode, (fmi3Instance instance),
             "quad_native has no event mode: fmi3ExitInitializationMode enters step mode")
NOT_PROVIDED(fmi3EnterContinuousTimeMode, (fmi3Instance instance), "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3CompletedIntegratorStep,
             (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
              fmi3Boolean *terminateSimulation),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3SetTime, (fmi3Instance instance, fmi3Float64 time), "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3SetContinuousStates,
             (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetContinuousStateDerivatives,
             (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetEventIndicators, (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetContinuousStates,
             (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetNominalsOfContinuousStates,
             (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetNumberOfEventIndicators, (fmi3Instance instance, size_t *nEventIndicators),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetNumberOfContinuousStates, (fmi3Instance instance, size_t *nContinuousStates),
             "quad_native is a Co-Simulation FMU only")
NOT_PROVIDED(fmi3GetOutputDerivatives,
             (fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
              const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues),
             "maxOutputDerivativeOrder is 0")
NOT_PROVIDED(fmi3ActivateModelPartition,
             (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime),
             "quad_native is a Co-Simulation FMU only")

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    if (!instance) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return REFUSE(instance, "fmi3DoStep: null output arguments");
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    const fmi2Status s = fmi2DoStep(INNER(instance), currentCommunicationPoint, communicationStepSize,
                                    noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    fmi2Real reached = currentCommunicationPoint;
    if (fmi2GetRealStatus(INNER(instance), fmi2LastSuccessfulTime, &reached) != fmi2OK)
        reached = currentCommunicationPoint;
    *lastSuccessfulTime = reached;
    return status3(s);
}
