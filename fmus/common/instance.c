/*
 * Shared instance code for every balsi FMU: variable access rules, the event
 * iteration, the co-simulation integrator and the FMU state. Independent of the
 * FMI version; fmi2_glue.c and fmi3_glue.c translate the FMI calls into these.
 */
#include "model.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define MAX_EVENT_ITERATIONS 100

static char *copy_string(ModelInstance *m, const char *s) {
    size_t n = strlen(s) + 1;
    char *out = (char *)m->allocate(n, 1);
    if (out) memcpy(out, s, n);
    return out;
}

static void set_start_values(ModelInstance *m) {
    unsigned vr;
    for (vr = 0; vr < N_VR; vr++) {
        const VariableInfo *info = &MODEL_VARIABLES[vr];
        m->v.r[vr] = 0.0;
        m->v.i[vr] = 0;
        m->v.b[vr] = false;
        if (!(info->flags & VAR_DEFINED)) continue;
        switch (info->type) {
        case TypeReal: m->v.r[vr] = info->start; break;
        case TypeInteger: m->v.i[vr] = (int32_t)info->start; break;
        case TypeBoolean: m->v.b[vr] = info->start != 0.0; break;
        }
    }
}

ModelInstance *mi_create(InterfaceType type, const char *instanceName, bool loggingOn,
                         void *(*allocate)(size_t, size_t), void (*release)(void *)) {
    ModelInstance *m;
    if (!allocate || !release) return NULL;
    m = (ModelInstance *)allocate(1, sizeof(ModelInstance));
    if (!m) return NULL;
    memset(m, 0, sizeof(*m));
    m->allocate = allocate;
    m->release = release;
    m->type = type;
    m->loggingOn = loggingOn;
    m->instanceName = copy_string(m, instanceName ? instanceName : MODEL_IDENTIFIER_STRING);
    if (!m->instanceName) {
        release(m);
        return NULL;
    }
    mi_reset(m);
    return m;
}

void mi_free(ModelInstance *m) {
    if (!m) return;
    m->release(m->instanceName);
    m->release(m);
}

void mi_reset(ModelInstance *m) {
    memset(&m->v, 0, sizeof(m->v));
    set_start_values(m);
    m->v.mode = ModeInstantiated;
    m->v.dirty = true;
}

void mi_log(ModelInstance *m, Status status, const char *category, const char *fmt, ...) {
    char message[1024];
    va_list args;
    if (!m || !m->log) return;
    /* Errors and warnings are always reported; the rest only with logging on. */
    if (!m->loggingOn && status == StatusOK) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof(message), fmt, args);
    va_end(args);
    m->log(m, status, category, message);
}

const char *mi_mode_name(Mode mode) {
    switch (mode) {
    case ModeInstantiated: return "Instantiated";
    case ModeInitialization: return "Initialization Mode";
    case ModeEvent: return "Event Mode";
    case ModeContinuousTime: return "Continuous-Time Mode";
    case ModeStep: return "Step Mode";
    case ModeTerminated: return "Terminated";
    case ModeError: return "Error";
    }
    return "unknown";
}

bool mi_allowed(ModelInstance *m, const char *function, int modes) {
    if (!m) return false;
    if ((int)m->v.mode & modes) return true;
    mi_log(m, StatusError, "logStatusError", "%s must not be called in %s", function, mi_mode_name(m->v.mode));
    return false;
}

void mi_evaluate(ModelInstance *m) {
    if (m->v.dirty) {
        model_evaluate(m);
        m->v.dirty = false;
    }
}

/* ---- variable access ------------------------------------------------------ */

bool mi_input_connected(const ModelInstance *m, unsigned vr) { return vr < N_VR && m->v.setInStep[vr]; }

static bool is_calculated(const VariableInfo *info) {
    return info->initial == InitialCalculated || info->causality == CausalityCalculatedParameter;
}

static Status check_vr(ModelInstance *m, unsigned vr, VarType type, const char *function) {
    static const char *type_names[] = {"Real (Float64)", "Integer (Int32)", "Boolean"};
    if (vr >= N_VR || !(MODEL_VARIABLES[vr].flags & VAR_DEFINED)) {
        mi_log(m, StatusError, "logStatusError", "%s: unknown value reference %u", function, vr);
        return StatusError;
    }
    if (MODEL_VARIABLES[vr].type != type) {
        mi_log(m, StatusError, "logStatusError", "%s: variable %s (value reference %u) is not of type %s",
               function, MODEL_VARIABLES[vr].name, vr, type_names[type]);
        return StatusError;
    }
    return StatusOK;
}

/* Whether variable vr may be set now (FMI 2.0 section 2.2.7, FMI 3.0 section 2.4.7). */
static Status check_settable(ModelInstance *m, unsigned vr, const char *function) {
    const VariableInfo *info = &MODEL_VARIABLES[vr];
    bool ok = false;
    if (info->causality == CausalityIndependent || info->variability == VariabilityConstant || is_calculated(info)) {
        ok = false;
    } else if (info->causality == CausalityInput) {
        ok = true;
    } else if (m->v.mode == ModeInstantiated) {
        ok = info->initial == InitialExact || info->initial == InitialApprox;
    } else if (m->v.mode == ModeInitialization) {
        ok = info->initial == InitialExact;
    } else if (info->causality == CausalityParameter && info->variability == VariabilityTunable) {
        ok = m->v.mode == ModeEvent || m->v.mode == ModeStep;
    }
    if (!ok) {
        mi_log(m, StatusError, "logStatusError", "%s: variable %s cannot be set in %s", function, info->name,
               mi_mode_name(m->v.mode));
        return StatusError;
    }
    return StatusOK;
}

/* After a tunable parameter changed: re-check the model, restore on failure. */
static bool tunable_changed(ModelInstance *m, unsigned vr) {
    const VariableInfo *info = &MODEL_VARIABLES[vr];
    return (m->v.mode == ModeEvent || m->v.mode == ModeStep) && info->causality == CausalityParameter;
}

#define GET_MODES (ModeInitialization | ModeEvent | ModeContinuousTime | ModeStep | ModeTerminated | ModeError)
#define SET_MODES (ModeInstantiated | ModeInitialization | ModeEvent | ModeContinuousTime | ModeStep)

Status mi_get_real(ModelInstance *m, const unsigned vr[], size_t n, double value[]) {
    size_t k;
    if (!mi_allowed(m, "getReal", GET_MODES)) return StatusError;
    if (n > 0 && (!vr || !value)) return StatusError;
    mi_evaluate(m);
    for (k = 0; k < n; k++) {
        if (vr[k] == 0 && (MODEL_VARIABLES[0].flags & VAR_DEFINED) && MODEL_VARIABLES[0].causality == CausalityIndependent) {
            value[k] = m->v.time;
            continue;
        }
        if (check_vr(m, vr[k], TypeReal, "getReal") != StatusOK) return StatusError;
        value[k] = m->v.r[vr[k]];
    }
    return StatusOK;
}

#define DEFINE_SETTER(fname, ctype, field, vtype, label)                                               \
    Status fname(ModelInstance *m, const unsigned vr[], size_t n, const ctype value[]) {               \
        size_t k;                                                                                      \
        if (!mi_allowed(m, label, SET_MODES)) return StatusError;                                      \
        if (n > 0 && (!vr || !value)) return StatusError;                                              \
        for (k = 0; k < n; k++) {                                                                      \
            ctype old;                                                                                 \
            if (check_vr(m, vr[k], vtype, label) != StatusOK) return StatusError;                      \
            if (check_settable(m, vr[k], label) != StatusOK) return StatusError;                       \
            old = m->v.field[vr[k]];                                                                   \
            m->v.field[vr[k]] = value[k];                                                              \
            m->v.dirty = true;                                                                         \
            if (m->v.mode == ModeStep || m->v.mode == ModeEvent || m->v.mode == ModeContinuousTime)    \
                m->v.setInStep[vr[k]] = true;                                                          \
            if (tunable_changed(m, vr[k]) && model_check(m) != StatusOK) {                             \
                m->v.field[vr[k]] = old;                                                               \
                return StatusError;                                                                    \
            }                                                                                          \
        }                                                                                              \
        return StatusOK;                                                                               \
    }

#define DEFINE_GETTER(fname, ctype, field, vtype, label)                                               \
    Status fname(ModelInstance *m, const unsigned vr[], size_t n, ctype value[]) {                     \
        size_t k;                                                                                      \
        if (!mi_allowed(m, label, GET_MODES)) return StatusError;                                      \
        if (n > 0 && (!vr || !value)) return StatusError;                                              \
        mi_evaluate(m);                                                                                \
        for (k = 0; k < n; k++) {                                                                      \
            if (check_vr(m, vr[k], vtype, label) != StatusOK) return StatusError;                      \
            value[k] = m->v.field[vr[k]];                                                              \
        }                                                                                              \
        return StatusOK;                                                                               \
    }

DEFINE_SETTER(mi_set_real, double, r, TypeReal, "setReal")
DEFINE_SETTER(mi_set_integer, int32_t, i, TypeInteger, "setInteger")
DEFINE_SETTER(mi_set_boolean, bool, b, TypeBoolean, "setBoolean")
DEFINE_GETTER(mi_get_integer, int32_t, i, TypeInteger, "getInteger")
DEFINE_GETTER(mi_get_boolean, bool, b, TypeBoolean, "getBoolean")

/* ---- initialisation and events --------------------------------------------- */

Status mi_enter_initialization(ModelInstance *m, double startTime, bool stopDefined, double stopTime) {
    if (!mi_allowed(m, "enterInitializationMode", ModeInstantiated)) return StatusError;
    m->v.startTime = startTime;
    m->v.time = startTime;
    m->v.stopTimeDefined = stopDefined;
    m->v.stopTime = stopTime;
    m->v.mode = ModeInitialization;
    m->v.dirty = true;
    return StatusOK;
}

static void record_indicator_domains(ModelInstance *m) {
#if N_EVENT_INDICATORS > 0
    size_t k;
    mi_evaluate(m);
    for (k = 0; k < N_EVENT_INDICATORS; k++) m->v.zPositive[k] = m->v.r[EVENT_INDICATOR_VRS[k]] > 0.0;
#else
    (void)m;
#endif
}

Status mi_event_iteration_step(ModelInstance *m) {
    m->v.newDiscreteStatesNeeded = false;
    m->v.terminateSimulation = false;
    m->v.nominalsChanged = false;
    m->v.valuesChanged = false;
    mi_evaluate(m);
    model_event_update(m);
    m->v.dirty = true;
    return m->v.mode == ModeError ? StatusError : StatusOK;
}

Status mi_event_iteration(ModelInstance *m) {
    int k;
    for (k = 0; k < MAX_EVENT_ITERATIONS; k++) {
        if (mi_event_iteration_step(m) != StatusOK) return StatusError;
        if (!m->v.newDiscreteStatesNeeded) {
            record_indicator_domains(m);
            return StatusOK;
        }
    }
    mi_log(m, StatusError, "logStatusError", "the event iteration at t = %.17g did not converge in %d steps",
           m->v.time, MAX_EVENT_ITERATIONS);
    return StatusError;
}

Status mi_exit_initialization(ModelInstance *m) {
    if (!mi_allowed(m, "exitInitializationMode", ModeInitialization)) return StatusError;
    m->v.dirty = true;
    if (model_check(m) != StatusOK) {
        m->v.mode = ModeError;
        return StatusError;
    }
    model_initialize(m);
    m->v.dirty = true;
    if (m->type == InterfaceCoSimulation) {
        /* A co-simulation FMU does its own initial event iteration. */
        if (mi_event_iteration(m) != StatusOK) {
            m->v.mode = ModeError;
            return StatusError;
        }
        m->v.mode = ModeStep;
    } else {
        m->v.mode = ModeEvent;
    }
    return StatusOK;
}

/* ---- model exchange --------------------------------------------------------- */

Status mi_set_time(ModelInstance *m, double t) {
    if (!mi_allowed(m, "setTime", ModeEvent | ModeContinuousTime)) return StatusError;
    m->v.time = t;
    m->v.dirty = true;
    return StatusOK;
}

static bool check_count(ModelInstance *m, const char *function, size_t given, size_t expected) {
    if (given == expected) return true;
    mi_log(m, StatusError, "logStatusError", "%s: expected %u values, got %u", function, (unsigned)expected,
           (unsigned)given);
    return false;
}

Status mi_set_states(ModelInstance *m, const double x[], size_t nx) {
    size_t k;
    if (!mi_allowed(m, "setContinuousStates", ModeEvent | ModeContinuousTime)) return StatusError;
    if (!check_count(m, "setContinuousStates", nx, N_STATES)) return StatusError;
    for (k = 0; k < nx; k++) m->v.r[STATE_VRS[k]] = x[k];
    m->v.dirty = true;
    return StatusOK;
}

#define READ_MODES (ModeInitialization | ModeEvent | ModeContinuousTime | ModeTerminated | ModeError)

Status mi_get_states(ModelInstance *m, double x[], size_t nx) {
    size_t k;
    if (!mi_allowed(m, "getContinuousStates", READ_MODES | ModeStep)) return StatusError;
    if (!check_count(m, "getContinuousStates", nx, N_STATES)) return StatusError;
    for (k = 0; k < nx; k++) x[k] = m->v.r[STATE_VRS[k]];
    return StatusOK;
}

Status mi_get_derivatives(ModelInstance *m, double dx[], size_t nx) {
    size_t k;
    if (!mi_allowed(m, "getDerivatives", READ_MODES)) return StatusError;
    if (!check_count(m, "getDerivatives", nx, N_STATES)) return StatusError;
    mi_evaluate(m);
    for (k = 0; k < nx; k++) dx[k] = m->v.r[DERIVATIVE_VRS[k]];
    return StatusOK;
}

Status mi_get_event_indicators(ModelInstance *m, double z[], size_t nz) {
    size_t k;
    if (!mi_allowed(m, "getEventIndicators", READ_MODES)) return StatusError;
    if (!check_count(m, "getEventIndicators", nz, N_EVENT_INDICATORS)) return StatusError;
    mi_evaluate(m);
    for (k = 0; k < nz; k++) z[k] = m->v.r[EVENT_INDICATOR_VRS[k]];
    return StatusOK;
}

Status mi_get_nominals(ModelInstance *m, double nominals[], size_t nx) {
    size_t k;
    if (!mi_allowed(m, "getNominalsOfContinuousStates", READ_MODES | ModeInstantiated)) return StatusError;
    if (!check_count(m, "getNominalsOfContinuousStates", nx, N_STATES)) return StatusError;
    for (k = 0; k < nx; k++) nominals[k] = 1.0;
    return StatusOK;
}

Status mi_directional_derivative(ModelInstance *m, const unsigned unknowns[], size_t nUnknowns,
                                 const unsigned knowns[], size_t nKnowns, const double seed[],
                                 double sensitivity[]) {
#if MODEL_HAS_DIRECTIONAL_DERIVATIVES
    double dseed[N_VR], sens[N_VR];
    size_t k;
    if (!mi_allowed(m, "getDirectionalDerivative", GET_MODES)) return StatusError;
    memset(dseed, 0, sizeof(dseed));
    memset(sens, 0, sizeof(sens));
    for (k = 0; k < nKnowns; k++) {
        unsigned vr = knowns[k];
        if (check_vr(m, vr, TypeReal, "getDirectionalDerivative") != StatusOK) return StatusError;
        if (!(MODEL_VARIABLES[vr].flags & VAR_STATE) && MODEL_VARIABLES[vr].causality != CausalityInput) {
            mi_log(m, StatusError, "logStatusError",
                   "getDirectionalDerivative: known %s is neither a continuous state nor an input",
                   MODEL_VARIABLES[vr].name);
            return StatusError;
        }
        dseed[vr] += seed[k];
    }
    mi_evaluate(m);
    model_directional_derivative(m, dseed, sens);
    for (k = 0; k < nUnknowns; k++) {
        unsigned vr = unknowns[k];
        const VariableInfo *info;
        if (check_vr(m, vr, TypeReal, "getDirectionalDerivative") != StatusOK) return StatusError;
        info = &MODEL_VARIABLES[vr];
        if (info->flags & VAR_STATE) {
            /* a state that is also an output: its derivative along the seed is the seed */
            sensitivity[k] = dseed[vr];
        } else if ((info->flags & (VAR_DERIVATIVE | VAR_EVENT_INDICATOR)) || info->causality == CausalityOutput) {
            sensitivity[k] = sens[vr];
        } else {
            mi_log(m, StatusError, "logStatusError",
                   "getDirectionalDerivative: unknown %s is not a derivative, output or event indicator",
                   info->name);
            return StatusError;
        }
    }
    return StatusOK;
#else
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)sensitivity;
    mi_log(m, StatusError, "logStatusError", "getDirectionalDerivative is not provided by this FMU");
    return StatusError;
#endif
}

Status mi_completed_integrator_step(ModelInstance *m, bool *enterEventMode, bool *terminate) {
    *enterEventMode = false;
    *terminate = false;
    if (!mi_allowed(m, "completedIntegratorStep", ModeContinuousTime)) return StatusError;
#if MODEL_HAS_COMPLETED_STEP
    mi_evaluate(m);
    model_completed_integrator_step(m, enterEventMode);
    m->v.dirty = true;
    *terminate = m->v.terminateSimulation;
#endif
    return StatusOK;
}

/* ---- co-simulation ------------------------------------------------------------ */

#if N_STATES > 0 && MODEL_HAS_CS && !MODEL_HAS_CUSTOM_DO_STEP
static void derivatives_at(ModelInstance *m, double t, const double x[], double dx[]) {
    size_t k;
    m->v.time = t;
    for (k = 0; k < N_STATES; k++) m->v.r[STATE_VRS[k]] = x[k];
    m->v.dirty = true;
    mi_evaluate(m);
    for (k = 0; k < N_STATES; k++) dx[k] = m->v.r[DERIVATIVE_VRS[k]];
}

/* One classical Runge-Kutta step of length h from (t, x0); inputs are held. */
static void rk4(ModelInstance *m, double t, const double x0[], double h, double x1[]) {
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], y[N_STATES];
    size_t j;
    derivatives_at(m, t, x0, k1);
    for (j = 0; j < N_STATES; j++) y[j] = x0[j] + 0.5 * h * k1[j];
    derivatives_at(m, t + 0.5 * h, y, k2);
    for (j = 0; j < N_STATES; j++) y[j] = x0[j] + 0.5 * h * k2[j];
    derivatives_at(m, t + 0.5 * h, y, k3);
    for (j = 0; j < N_STATES; j++) y[j] = x0[j] + h * k3[j];
    derivatives_at(m, t + h, y, k4);
    for (j = 0; j < N_STATES; j++) x1[j] = x0[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
}

static void load_state(ModelInstance *m, double t, const double x[]) {
    size_t k;
    m->v.time = t;
    for (k = 0; k < N_STATES; k++) m->v.r[STATE_VRS[k]] = x[k];
    m->v.dirty = true;
}

/* Whether an indicator left the sign domain (z > 0 or z <= 0) it had after the last step. */
static bool indicator_changed(ModelInstance *m) {
#if N_EVENT_INDICATORS > 0
    size_t k;
    mi_evaluate(m);
    for (k = 0; k < N_EVENT_INDICATORS; k++)
        if ((m->v.r[EVENT_INDICATOR_VRS[k]] > 0.0) != m->v.zPositive[k]) return true;
#else
    (void)m;
#endif
    return false;
}

#define MAX_EVENTS_PER_STEP 100000L

static Status too_many_events(ModelInstance *m) {
    mi_log(m, StatusError, "logStatusError", "more than %ld events in one communication step (t = %.17g)",
           MAX_EVENTS_PER_STEP, m->v.time);
    return StatusError;
}

/*
 * Integrate [t, t + h] with RK4 sub-steps no longer than cs_step. State events are
 * located by bisection on the sub-step length (each trial re-integrates one RK4
 * step from the sub-step start) to within 1e-13 (1 + |t|); the event is taken at the
 * right end, where the indicator is already in its new domain, as an ME importer
 * stopping on the root would. Time events end a sub-step exactly.
 */
static Status integrate(ModelInstance *m, double t_end) {
    double x[N_STATES], xn[N_STATES];
    double hmax = m->v.r[CS_STEP_VR];
    long events = 0;
    if (!(hmax > 0.0) || !isfinite(hmax)) {
        mi_log(m, StatusError, "logStatusError", "parameter cs_step must be positive and finite, got %g", hmax);
        return StatusError;
    }
    mi_get_states(m, x, N_STATES);
    if (indicator_changed(m)) {
        /* an input set at the communication point moved an indicator: event at t */
        if (mi_event_iteration(m) != StatusOK) return StatusError;
        mi_get_states(m, x, N_STATES);
    }
    while (m->v.time < t_end && !m->v.terminateSimulation) {
        double t = m->v.time, remaining = t_end - t, h;
        long nsub = (long)ceil(remaining / hmax - 1e-9);
        bool time_event = false;
        if (nsub < 1) nsub = 1;
        h = remaining / (double)nsub;
        if (m->v.nextEventTimeDefined && m->v.nextEventTime <= t + h && m->v.nextEventTime > t) {
            h = m->v.nextEventTime - t;
            time_event = true;
        } else if (m->v.nextEventTimeDefined && m->v.nextEventTime <= t) {
            time_event = true; /* due now */
            h = 0.0;
        }
        if (h > 0.0) {
            rk4(m, t, x, h, xn);
            load_state(m, t + h, xn);
            if (indicator_changed(m)) {
                double lo = 0.0, hi = h, tol = 1e-13 * (1.0 + fabs(t));
                while (hi - lo > tol) {
                    double mid = 0.5 * (lo + hi);
                    rk4(m, t, x, mid, xn);
                    load_state(m, t + mid, xn);
                    if (indicator_changed(m)) hi = mid; else lo = mid;
                }
                rk4(m, t, x, hi, xn);
                load_state(m, t + hi, xn);
                time_event = false;
                if (++events > MAX_EVENTS_PER_STEP) return too_many_events(m);
                if (mi_event_iteration(m) != StatusOK) return StatusError;
                mi_log(m, StatusOK, "logEvents", "state event at t = %.17g", m->v.time);
                mi_get_states(m, x, N_STATES);
                continue;
            }
            memcpy(x, xn, sizeof(x));
            /* the last sub-step lands exactly on the communication point */
            if (!time_event && nsub == 1) m->v.time = t_end;
            else if (time_event) m->v.time = m->v.nextEventTime;
        }
        if (time_event) {
            if (++events > MAX_EVENTS_PER_STEP) return too_many_events(m);
            load_state(m, m->v.time, x);
            if (mi_event_iteration(m) != StatusOK) return StatusError;
            mi_log(m, StatusOK, "logEvents", "time event at t = %.17g", m->v.time);
            mi_get_states(m, x, N_STATES);
        }
    }
    load_state(m, m->v.time, x);
    return StatusOK;
}
#elif !MODEL_HAS_CUSTOM_DO_STEP /* no continuous states, or no co-simulation interface */
/* No continuous states: only time events. */
static Status integrate(ModelInstance *m, double t_end) {
    while (m->v.nextEventTimeDefined && m->v.nextEventTime <= t_end && !m->v.terminateSimulation) {
        if (m->v.nextEventTime > m->v.time) m->v.time = m->v.nextEventTime;
        m->v.dirty = true;
        if (mi_event_iteration(m) != StatusOK) return StatusError;
    }
    m->v.time = t_end;
    m->v.dirty = true;
    return StatusOK;
}
#endif

Status mi_do_step(ModelInstance *m, double t, double h, bool *terminate) {
    Status status;
    if (!mi_allowed(m, "doStep", ModeStep)) return StatusError;
    if (!(h > 0.0) || !isfinite(h)) {
        mi_log(m, StatusError, "logStatusError", "doStep: communication step size must be positive, got %g", h);
        return StatusError;
    }
    if (fabs(t - m->v.time) > 1e-9 * (1.0 + fabs(t))) {
        mi_log(m, StatusError, "logStatusError", "doStep: currentCommunicationPoint %.17g does not match the FMU time %.17g",
               t, m->v.time);
        return StatusError;
    }
    m->v.time = t;
#if MODEL_HAS_CUSTOM_DO_STEP
    status = model_do_step(m, h);
    if (status == StatusOK) {
        m->v.time = t + h;
        m->v.dirty = true;
    }
#else
    status = integrate(m, t + h);
#endif
#if MODEL_HAS_CS_STEP_END
    if (status == StatusOK || status == StatusWarning) {
        model_cs_step_end(m);
        m->v.dirty = true;
    }
#endif
    if (status != StatusOK && status != StatusWarning) m->v.mode = ModeError;
    if (terminate) *terminate = m->v.terminateSimulation;
    return status;
}

/* ---- FMU state ------------------------------------------------------------------ */

#define STATE_MAGIC 0x42414c53u /* "BALS" */

typedef struct {
    uint32_t magic;
    uint32_t size;
    char token[64];
} StateHeader;

Status mi_get_state(ModelInstance *m, void **state) {
    if (!state) return StatusError;
    if (!*state) {
        *state = m->allocate(1, sizeof(ModelValues));
        if (!*state) {
            mi_log(m, StatusError, "logStatusError", "getFMUState: out of memory");
            return StatusError;
        }
    }
    memcpy(*state, &m->v, sizeof(ModelValues));
    return StatusOK;
}

Status mi_set_state(ModelInstance *m, const void *state) {
    if (!state) {
        mi_log(m, StatusError, "logStatusError", "setFMUState: the state is NULL");
        return StatusError;
    }
    memcpy(&m->v, state, sizeof(ModelValues));
    return StatusOK;
}

Status mi_free_state(ModelInstance *m, void **state) {
    if (state && *state) {
        m->release(*state);
        *state = NULL;
    }
    return StatusOK;
}

size_t mi_serialized_size(void) { return sizeof(StateHeader) + sizeof(ModelValues); }

Status mi_serialize(ModelInstance *m, const void *state, unsigned char buffer[], size_t size) {
    StateHeader header;
    if (!state || size < mi_serialized_size()) {
        mi_log(m, StatusError, "logStatusError", "serializeFMUState: buffer of %u bytes is too small", (unsigned)size);
        return StatusError;
    }
    memset(&header, 0, sizeof(header));
    header.magic = STATE_MAGIC;
    header.size = (uint32_t)sizeof(ModelValues);
    strncpy(header.token, INSTANTIATION_TOKEN, sizeof(header.token) - 1);
    memcpy(buffer, &header, sizeof(header));
    memcpy(buffer + sizeof(header), state, sizeof(ModelValues));
    return StatusOK;
}

Status mi_deserialize(ModelInstance *m, const unsigned char buffer[], size_t size, void **state) {
    StateHeader header;
    if (!buffer || size != mi_serialized_size()) {
        mi_log(m, StatusError, "logStatusError", "deserializeFMUState: expected %u bytes, got %u",
               (unsigned)mi_serialized_size(), (unsigned)size);
        return StatusError;
    }
    memcpy(&header, buffer, sizeof(header));
    if (header.magic != STATE_MAGIC || header.size != sizeof(ModelValues) ||
        strncmp(header.token, INSTANTIATION_TOKEN, sizeof(header.token) - 1) != 0) {
        mi_log(m, StatusError, "logStatusError", "deserializeFMUState: the data is not a state of this FMU");
        return StatusError;
    }
    if (!state) return StatusError;
    if (!*state) {
        *state = m->allocate(1, sizeof(ModelValues));
        if (!*state) return StatusError;
    }
    memcpy(*state, buffer + sizeof(header), sizeof(ModelValues));
    return StatusOK;
}
