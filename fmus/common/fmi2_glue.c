/*
 * The FMI 2.0 function layer shared by every balsi model: each fmi2* function
 * checks its arguments, translates the FMI 2 types and calls the shared
 * instance code (instance.c). Model Exchange and Co-Simulation in one binary.
 */
#include "fmi2Functions.h"
#include "model.h"

#include <string.h>

static void fmi2_log(ModelInstance *m, Status status, const char *category, const char *message) {
    const fmi2CallbackFunctions *f = (const fmi2CallbackFunctions *)m->env;
    if (f && f->logger) f->logger(f->componentEnvironment, m->instanceName, (fmi2Status)status, category, "%s", message);
}

#define INSTANCE(c) ((ModelInstance *)(c))
#define CHECK_INSTANCE(c)            \
    do {                             \
        if (!(c)) return fmi2Error;  \
    } while (0)

static fmi2Status st(Status s) { return (fmi2Status)s; }

/* ---- common functions ---------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    CHECK_INSTANCE(c);
    INSTANCE(c)->loggingOn = loggingOn ? true : false;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ModelInstance *m;
    InterfaceType type = fmuType == fmi2CoSimulation ? InterfaceCoSimulation : InterfaceModelExchange;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: wrong GUID %s, expected %s", fmuGUID ? fmuGUID : "(null)",
                              INSTANTIATION_TOKEN);
        return NULL;
    }
    if ((type == InterfaceCoSimulation && !MODEL_HAS_CS) || (type == InterfaceModelExchange && !MODEL_HAS_ME)) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: this FMU does not support the requested interface type");
        return NULL;
    }
    m = mi_create(type, instanceName, loggingOn ? true : false, functions->allocateMemory, functions->freeMemory);
    if (!m) return NULL;
    m->env = functions;
    m->log = fmi2_log;
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) mi_free(INSTANCE(c));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ModelInstance *m = INSTANCE(c);
    (void)toleranceDefined;
    (void)tolerance;
    CHECK_INSTANCE(c);
    if (!mi_allowed(m, "fmi2SetupExperiment", ModeInstantiated)) return fmi2Error;
    m->v.startTime = startTime;
    m->v.time = startTime;
    m->v.stopTimeDefined = stopTimeDefined ? true : false;
    m->v.stopTime = stopTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ModelInstance *m = INSTANCE(c);
    CHECK_INSTANCE(c);
    return st(mi_enter_initialization(m, m->v.startTime, m->v.stopTimeDefined, m->v.stopTime));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    return st(mi_exit_initialization(INSTANCE(c)));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ModelInstance *m = INSTANCE(c);
    CHECK_INSTANCE(c);
    if (!mi_allowed(m, "fmi2Terminate", ModeEvent | ModeContinuousTime | ModeStep | ModeError)) return fmi2Error;
    m->v.mode = ModeTerminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_INSTANCE(c);
    mi_reset(INSTANCE(c));
    return fmi2OK;
}

/* ---- getting and setting values -------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK_INSTANCE(c);
    return st(mi_get_real(INSTANCE(c), vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    int32_t buffer[N_VR];
    size_t k;
    Status s;
    CHECK_INSTANCE(c);
    if (nvr > N_VR) return fmi2Error;
    s = mi_get_integer(INSTANCE(c), vr, nvr, buffer);
    if (s == StatusOK)
        for (k = 0; k < nvr; k++) value[k] = (fmi2Integer)buffer[k];
    return st(s);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    bool buffer[N_VR];
    size_t k;
    Status s;
    CHECK_INSTANCE(c);
    if (nvr > N_VR) return fmi2Error;
    s = mi_get_boolean(INSTANCE(c), vr, nvr, buffer);
    if (s == StatusOK)
        for (k = 0; k < nvr; k++) value[k] = buffer[k] ? fmi2True : fmi2False;
    return st(s);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    CHECK_INSTANCE(c);
    if (nvr == 0) return fmi2OK;
    mi_log(INSTANCE(c), StatusError, "logStatusError", "fmi2GetString: this FMU has no String variables");
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK_INSTANCE(c);
    return st(mi_set_real(INSTANCE(c), vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    int32_t buffer[N_VR];
    size_t k;
    CHECK_INSTANCE(c);
    if (nvr > N_VR) return fmi2Error;
    for (k = 0; k < nvr; k++) buffer[k] = (int32_t)value[k];
    return st(mi_set_integer(INSTANCE(c), vr, nvr, buffer));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    bool buffer[N_VR];
    size_t k;
    CHECK_INSTANCE(c);
    if (nvr > N_VR) return fmi2Error;
    for (k = 0; k < nvr; k++) buffer[k] = value[k] != fmi2False;
    return st(mi_set_boolean(INSTANCE(c), vr, nvr, buffer));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    CHECK_INSTANCE(c);
    if (nvr == 0) return fmi2OK;
    mi_log(INSTANCE(c), StatusError, "logStatusError", "fmi2SetString: this FMU has no String variables");
    return fmi2Error;
}

/* ---- FMU state ---------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    return st(mi_get_state(INSTANCE(c), FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK_INSTANCE(c);
    return st(mi_set_state(INSTANCE(c), FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    return st(mi_free_state(INSTANCE(c), FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK_INSTANCE(c);
    if (!size) return fmi2Error;
    *size = mi_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    CHECK_INSTANCE(c);
    return st(mi_serialize(INSTANCE(c), FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    return st(mi_deserialize(INSTANCE(c), (const unsigned char *)serializedState, size, FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    CHECK_INSTANCE(c);
    return st(mi_directional_derivative(INSTANCE(c), vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown));
}

/* ---- model exchange ------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ModelInstance *m = INSTANCE(c);
    CHECK_INSTANCE(c);
    if (!mi_allowed(m, "fmi2EnterEventMode", ModeEvent | ModeContinuousTime)) return fmi2Error;
    m->v.mode = ModeEvent;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    ModelInstance *m = INSTANCE(c);
    Status s;
    CHECK_INSTANCE(c);
    if (!eventInfo || !mi_allowed(m, "fmi2NewDiscreteStates", ModeEvent)) return fmi2Error;
    s = mi_event_iteration_step(m);
    eventInfo->newDiscreteStatesNeeded = m->v.newDiscreteStatesNeeded ? fmi2True : fmi2False;
    eventInfo->terminateSimulation = m->v.terminateSimulation ? fmi2True : fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = m->v.nominalsChanged ? fmi2True : fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = m->v.valuesChanged ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = m->v.nextEventTimeDefined ? fmi2True : fmi2False;
    eventInfo->nextEventTime = m->v.nextEventTime;
    return st(s);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ModelInstance *m = INSTANCE(c);
    CHECK_INSTANCE(c);
    if (!mi_allowed(m, "fmi2EnterContinuousTimeMode", ModeEvent)) return fmi2Error;
    m->v.mode = ModeContinuousTime;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ModelInstance *m = INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c);
    if (!enterEventMode || !terminateSimulation) return fmi2Error;
    {
        bool enter = false, terminate = false;
        Status s = mi_completed_integrator_step(m, &enter, &terminate);
        *enterEventMode = enter ? fmi2True : fmi2False;
        *terminateSimulation = terminate ? fmi2True : fmi2False;
        return st(s);
    }
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK_INSTANCE(c);
    return st(mi_set_time(INSTANCE(c), time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK_INSTANCE(c);
    return st(mi_set_states(INSTANCE(c), x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK_INSTANCE(c);
    return st(mi_get_derivatives(INSTANCE(c), derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    CHECK_INSTANCE(c);
    return st(mi_get_event_indicators(INSTANCE(c), eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK_INSTANCE(c);
    return st(mi_get_states(INSTANCE(c), x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    CHECK_INSTANCE(c);
    return st(mi_get_nominals(INSTANCE(c), x_nominal, nx));
}

/* ---- co-simulation ----------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    CHECK_INSTANCE(c);
    if (nvr == 0) return fmi2OK;
    mi_log(INSTANCE(c), StatusError, "logStatusError",
           "fmi2SetRealInputDerivatives: inputs are held constant over a step (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    CHECK_INSTANCE(c);
    if (nvr == 0) return fmi2OK;
    mi_log(INSTANCE(c), StatusError, "logStatusError",
           "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    ModelInstance *m = INSTANCE(c);
    bool terminate = false;
    Status s;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    CHECK_INSTANCE(c);
    s = mi_do_step(m, currentCommunicationPoint, communicationStepSize, &terminate);
    if (s == StatusOK && terminate) return fmi2Discard;
    return st(s);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK_INSTANCE(c);
    mi_log(INSTANCE(c), StatusError, "logStatusError", "fmi2CancelStep: doStep never runs asynchronously");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    CHECK_INSTANCE(c);
    if (!value) return fmi2Error;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK_INSTANCE(c);
    if (!value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = INSTANCE(c)->v.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    CHECK_INSTANCE(c);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_INSTANCE(c);
    if (!value) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = INSTANCE(c)->v.terminateSimulation ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    CHECK_INSTANCE(c);
    return fmi2Discard;
}
