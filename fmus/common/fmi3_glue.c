/*
 * The FMI 3.0 function layer shared by every balsi model: each fmi3* function
 * checks its arguments, translates the FMI 3 types and calls the shared
 * instance code (instance.c). Model Exchange and Co-Simulation in one binary;
 * Scheduled Execution, clocks and the types no balsi model uses are refused
 * with fmi3Error (every function is exported, as the standard requires).
 */
#include "fmi3Functions.h"
#include "model.h"

#include <stdlib.h>
#include <string.h>

static void fmi3_log(ModelInstance *m, Status status, const char *category, const char *message) {
    fmi3LogMessageCallback callback = (fmi3LogMessageCallback)m->logCallback;
    if (callback) callback(m->logEnvironment, (fmi3Status)status, category, message);
}

#define INSTANCE(c) ((ModelInstance *)(c))
#define CHECK_INSTANCE(c)            \
    do {                             \
        if (!(c)) return fmi3Error;  \
    } while (0)

static fmi3Status st(Status s) { return (fmi3Status)s; }

static fmi3Status refuse(fmi3Instance instance, const char *function, const char *why) {
    CHECK_INSTANCE(instance);
    mi_log(INSTANCE(instance), StatusError, "logStatusError", "%s: %s", function, why);
    return fmi3Error;
}

static bool scalar_call(fmi3Instance instance, const char *function, size_t nvr, size_t nValues) {
    if (nvr == nValues) return true;
    mi_log(INSTANCE(instance), StatusError, "logStatusError",
           "%s: %u value references but %u values (this FMU has scalar variables only)", function, (unsigned)nvr,
           (unsigned)nValues);
    return false;
}

/* ---- common functions ---------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK_INSTANCE(instance);
    INSTANCE(instance)->loggingOn = loggingOn;
    return fmi3OK;
}

static fmi3Instance instantiate(InterfaceType type, fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                fmi3LogMessageCallback logMessage) {
    ModelInstance *m;
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3Instantiate: wrong instantiation token, expected " INSTANTIATION_TOKEN);
        return NULL;
    }
    if ((type == InterfaceCoSimulation && !MODEL_HAS_CS) || (type == InterfaceModelExchange && !MODEL_HAS_ME)) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3Instantiate: this FMU does not support the requested interface type");
        return NULL;
    }
    m = mi_create(type, instanceName, loggingOn, calloc, free);
    if (!m) return NULL;
    m->logEnvironment = instanceEnvironment;
    m->logCallback = (void (*)(void))logMessage;
    m->log = fmi3_log;
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate(InterfaceModelExchange, instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)eventModeUsed; /* hasEventMode="false": the FMU never asks for event mode */
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return instantiate(InterfaceCoSimulation, instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: Scheduled Execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (instance) mi_free(INSTANCE(instance));
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    CHECK_INSTANCE(instance);
    return st(mi_enter_initialization(INSTANCE(instance), startTime, stopTimeDefined, stopTime));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK_INSTANCE(instance);
    return st(mi_exit_initialization(INSTANCE(instance)));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    ModelInstance *m = INSTANCE(instance);
    CHECK_INSTANCE(instance);
    if (!mi_allowed(m, "fmi3EnterEventMode", ModeEvent | ModeContinuousTime)) return fmi3Error;
    m->v.mode = ModeEvent;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    ModelInstance *m = INSTANCE(instance);
    CHECK_INSTANCE(instance);
    if (!mi_allowed(m, "fmi3Terminate", ModeEvent | ModeContinuousTime | ModeStep | ModeError)) return fmi3Error;
    m->v.mode = ModeTerminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK_INSTANCE(instance);
    mi_reset(INSTANCE(instance));
    return fmi3OK;
}

/* ---- getting and setting values -------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    CHECK_INSTANCE(instance);
    if (!scalar_call(instance, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    return st(mi_get_real(INSTANCE(instance), valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    CHECK_INSTANCE(instance);
    if (!scalar_call(instance, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    return st(mi_set_real(INSTANCE(instance), valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    CHECK_INSTANCE(instance);
    if (!scalar_call(instance, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    return st(mi_get_integer(INSTANCE(instance), valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    CHECK_INSTANCE(instance);
    if (!scalar_call(instance, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    return st(mi_set_integer(INSTANCE(instance), valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    CHECK_INSTANCE(instance);
    if (!scalar_call(instance, "fmi3GetBoolean", nValueReferences, nValues)) return fmi3Error;
    return st(mi_get_boolean(INSTANCE(instance), valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    CHECK_INSTANCE(instance);
    if (!scalar_call(instance, "fmi3SetBoolean", nValueReferences, nValues)) return fmi3Error;
    return st(mi_set_boolean(INSTANCE(instance), valueReferences, nValueReferences, values));
}

/* Types no balsi model has: an empty request succeeds, anything else is an error. */
#define NO_SUCH_TYPE(fname, ctype, qualifier)                                                           \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],                 \
                     size_t nValueReferences, qualifier ctype values[], size_t nValues) {               \
        (void)valueReferences;                                                                          \
        (void)values;                                                                                   \
        (void)nValues;                                                                                  \
        CHECK_INSTANCE(instance);                                                                       \
        if (nValueReferences == 0) return fmi3OK;                                                       \
        return refuse(instance, #fname, "this FMU has no variables of this type");                      \
    }

#define EMPTY
NO_SUCH_TYPE(fmi3GetFloat32, fmi3Float32, EMPTY)
NO_SUCH_TYPE(fmi3GetInt8, fmi3Int8, EMPTY)
NO_SUCH_TYPE(fmi3GetUInt8, fmi3UInt8, EMPTY)
NO_SUCH_TYPE(fmi3GetInt16, fmi3Int16, EMPTY)
NO_SUCH_TYPE(fmi3GetUInt16, fmi3UInt16, EMPTY)
NO_SUCH_TYPE(fmi3GetUInt32, fmi3UInt32, EMPTY)
NO_SUCH_TYPE(fmi3GetInt64, fmi3Int64, EMPTY)
NO_SUCH_TYPE(fmi3GetUInt64, fmi3UInt64, EMPTY)
NO_SUCH_TYPE(fmi3GetString, fmi3String, EMPTY)
NO_SUCH_TYPE(fmi3SetFloat32, fmi3Float32, const)
NO_SUCH_TYPE(fmi3SetInt8, fmi3Int8, const)
NO_SUCH_TYPE(fmi3SetUInt8, fmi3UInt8, const)
NO_SUCH_TYPE(fmi3SetInt16, fmi3Int16, const)
NO_SUCH_TYPE(fmi3SetUInt16, fmi3UInt16, const)
NO_SUCH_TYPE(fmi3SetUInt32, fmi3UInt32, const)
NO_SUCH_TYPE(fmi3SetInt64, fmi3Int64, const)
NO_SUCH_TYPE(fmi3SetUInt64, fmi3UInt64, const)
NO_SUCH_TYPE(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK_INSTANCE(instance);
    if (nValueReferences == 0) return fmi3OK;
    return refuse(instance, "fmi3GetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK_INSTANCE(instance);
    if (nValueReferences == 0) return fmi3OK;
    return refuse(instance, "fmi3SetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    CHECK_INSTANCE(instance);
    if (nValueReferences == 0) return fmi3OK;
    return refuse(instance, "fmi3GetClock", "this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    CHECK_INSTANCE(instance);
    if (nValueReferences == 0) return fmi3OK;
    return refuse(instance, "fmi3SetClock", "this FMU has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return refuse(instance, "fmi3GetNumberOfVariableDependencies",
                  "not provided; the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return refuse(instance, "fmi3GetVariableDependencies",
                  "not provided; the dependencies are in modelDescription.xml");
}

/* ---- FMU state and derivatives ------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK_INSTANCE(instance);
    return st(mi_get_state(INSTANCE(instance), FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK_INSTANCE(instance);
    return st(mi_set_state(INSTANCE(instance), FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK_INSTANCE(instance);
    return st(mi_free_state(INSTANCE(instance), FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    CHECK_INSTANCE(instance);
    if (!size) return fmi3Error;
    *size = mi_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    CHECK_INSTANCE(instance);
    return st(mi_serialize(INSTANCE(instance), FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    CHECK_INSTANCE(instance);
    return st(mi_deserialize(INSTANCE(instance), serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    CHECK_INSTANCE(instance);
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return refuse(instance, "fmi3GetDirectionalDerivative", "nSeed must equal nKnowns and nSensitivity nUnknowns");
    return st(mi_directional_derivative(INSTANCE(instance), unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return refuse(instance, "fmi3GetAdjointDerivative", "not provided (providesAdjointDerivatives=false)");
}

/* ---- configuration mode and clocks: not used by balsi models ---------------------------- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return refuse(instance, "fmi3EnterConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return refuse(instance, "fmi3ExitConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return refuse(instance, "fmi3GetIntervalDecimal", "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return refuse(instance, "fmi3GetIntervalFraction", "this FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return refuse(instance, "fmi3GetShiftDecimal", "this FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return refuse(instance, "fmi3GetShiftFraction", "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return refuse(instance, "fmi3SetIntervalDecimal", "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return refuse(instance, "fmi3SetIntervalFraction", "this FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return refuse(instance, "fmi3SetShiftDecimal", "this FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return refuse(instance, "fmi3SetShiftFraction", "this FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return refuse(instance, "fmi3EvaluateDiscreteStates", "not provided (providesEvaluateDiscreteStates=false)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    ModelInstance *m = INSTANCE(instance);
    Status s;
    CHECK_INSTANCE(instance);
    if (!mi_allowed(m, "fmi3UpdateDiscreteStates", ModeEvent)) return fmi3Error;
    s = mi_event_iteration_step(m);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = m->v.newDiscreteStatesNeeded;
    if (terminateSimulation) *terminateSimulation = m->v.terminateSimulation;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = m->v.nominalsChanged;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = m->v.valuesChanged;
    if (nextEventTimeDefined) *nextEventTimeDefined = m->v.nextEventTimeDefined;
    if (nextEventTime) *nextEventTime = m->v.nextEventTime;
    return st(s);
}

/* ---- model exchange ----------------------------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    ModelInstance *m = INSTANCE(instance);
    CHECK_INSTANCE(instance);
    if (!mi_allowed(m, "fmi3EnterContinuousTimeMode", ModeEvent)) return fmi3Error;
    m->v.mode = ModeContinuousTime;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    ModelInstance *m = INSTANCE(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(instance);
    if (!enterEventMode || !terminateSimulation) return fmi3Error;
    {
        bool enter = false, terminate = false;
        Status s = mi_completed_integrator_step(m, &enter, &terminate);
        *enterEventMode = enter ? true : false;
        *terminateSimulation = terminate ? true : false;
        return st(s);
    }
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    CHECK_INSTANCE(instance);
    return st(mi_set_time(INSTANCE(instance), time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    CHECK_INSTANCE(instance);
    return st(mi_set_states(INSTANCE(instance), continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    CHECK_INSTANCE(instance);
    return st(mi_get_derivatives(INSTANCE(instance), derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    CHECK_INSTANCE(instance);
    return st(mi_get_event_indicators(INSTANCE(instance), eventIndicators, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    CHECK_INSTANCE(instance);
    return st(mi_get_states(INSTANCE(instance), continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    CHECK_INSTANCE(instance);
    return st(mi_get_nominals(INSTANCE(instance), nominals, nContinuousStates));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    CHECK_INSTANCE(instance);
    if (!nEventIndicators) return fmi3Error;
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    CHECK_INSTANCE(instance);
    if (!nContinuousStates) return fmi3Error;
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ---- co-simulation --------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return refuse(instance, "fmi3EnterStepMode", "this FMU has no event mode in co-simulation (hasEventMode=false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    CHECK_INSTANCE(instance);
    if (nValueReferences == 0) return fmi3OK;
    return refuse(instance, "fmi3GetOutputDerivatives", "not provided (maxOutputDerivativeOrder=0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    ModelInstance *m = INSTANCE(instance);
    bool terminate = false;
    Status s;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(instance);
    s = mi_do_step(m, currentCommunicationPoint, communicationStepSize, &terminate);
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (terminateSimulation) *terminateSimulation = terminate;
    if (earlyReturn) *earlyReturn = false;
    if (lastSuccessfulTime) *lastSuccessfulTime = m->v.time;
    return st(s);
}

/* ---- scheduled execution ------------------------------------------------------------------------ */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return refuse(instance, "fmi3ActivateModelPartition", "Scheduled Execution is not supported");
}
