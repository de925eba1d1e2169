/*
 * The interface between one model file (model.c) and the shared FMI layers.
 *
 * A model is written once, against this header only: it reads and writes its
 * variables through the R(), I() and B() macros (arrays indexed by value
 * reference), and implements the model_* functions declared below. The FMI 2
 * glue (fmi2_glue.c), the FMI 3 glue (fmi3_glue.c) and the shared instance code
 * (instance.c: variable access rules, event iteration, the co-simulation
 * integrator, FMU state) are compiled with every model unchanged.
 *
 * model_config.h is generated from the model's model.toml by balsi's FMU build
 * (balsi.fmi.build): value references (vr_<name>), counts and the variable table.
 * The same file generates modelDescription.xml, so the two cannot disagree.
 */
#ifndef BALSI_FMU_MODEL_H
#define BALSI_FMU_MODEL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef enum { StatusOK = 0, StatusWarning = 1, StatusDiscard = 2, StatusError = 3, StatusFatal = 4 } Status;

typedef enum { TypeReal, TypeInteger, TypeBoolean } VarType;

typedef enum {
    CausalityParameter,
    CausalityCalculatedParameter,
    CausalityInput,
    CausalityOutput,
    CausalityLocal,
    CausalityIndependent
} Causality;

typedef enum {
    VariabilityConstant,
    VariabilityFixed,
    VariabilityTunable,
    VariabilityDiscrete,
    VariabilityContinuous
} Variability;

typedef enum { InitialNone, InitialExact, InitialApprox, InitialCalculated } Initial;

/* Flags of VariableInfo.flags. */
#define VAR_DEFINED 1u         /* the value reference names a variable */
#define VAR_STATE 2u           /* a continuous state */
#define VAR_DERIVATIVE 4u      /* the derivative of a continuous state */
#define VAR_EVENT_INDICATOR 8u /* an event indicator */

typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    Variability variability;
    Initial initial;
    double start; /* Integer and Boolean start values too (exactly representable) */
    unsigned flags;
} VariableInfo;

/* Modes of an instance; bit flags so that a function can list where it is allowed. */
typedef enum {
    ModeInstantiated = 1 << 0,
    ModeInitialization = 1 << 1,
    ModeEvent = 1 << 2,
    ModeContinuousTime = 1 << 3,
    ModeStep = 1 << 4,
    ModeTerminated = 1 << 5,
    ModeError = 1 << 6
} Mode;

typedef enum { InterfaceModelExchange, InterfaceCoSimulation } InterfaceType;

#include "model_config.h"

#if N_STATES > 0
#define STATE_ARRAY_SIZE N_STATES
#else
#define STATE_ARRAY_SIZE 1
#endif
#if N_EVENT_INDICATORS > 0
#define INDICATOR_ARRAY_SIZE N_EVENT_INDICATORS
#else
#define INDICATOR_ARRAY_SIZE 1
#endif

/* Generated tables (model_config.c). */
extern const VariableInfo MODEL_VARIABLES[N_VR];
extern const unsigned STATE_VRS[STATE_ARRAY_SIZE];
extern const unsigned DERIVATIVE_VRS[STATE_ARRAY_SIZE];
extern const unsigned EVENT_INDICATOR_VRS[INDICATOR_ARRAY_SIZE];

/*
 * Everything that makes up the FMU state: get/set FMU state copy this struct
 * with memcpy, so it (and the model's ModelData) must not contain pointers.
 */
typedef struct {
    double time;
    double r[N_VR];
    int32_t i[N_VR];
    bool b[N_VR];
    Mode mode;
    bool dirty; /* calculated variables must be re-evaluated */
    /* event information (FMI 2 fmi2EventInfo / FMI 3 fmi3UpdateDiscreteStates) */
    bool newDiscreteStatesNeeded;
    bool terminateSimulation;
    bool nominalsChanged;
    bool valuesChanged;
    bool nextEventTimeDefined;
    double nextEventTime;
    /* experiment */
    double startTime;
    bool stopTimeDefined;
    double stopTime;
    /* co-simulation: the sign domain (z > 0) of each event indicator after the last step */
    bool zPositive[INDICATOR_ARRAY_SIZE];
    /* inputs set by the host since exitInitializationMode (a connected input) */
    bool setInStep[N_VR];
    ModelData data;
} ModelValues;

typedef struct ModelInstance ModelInstance;
typedef void (*LogFunction)(ModelInstance *m, Status status, const char *category, const char *message);

struct ModelInstance {
    ModelValues v;
    /* environment, not part of the FMU state */
    InterfaceType type;
    char *instanceName;
    bool loggingOn;
    LogFunction log;          /* set by the FMI glue */
    const void *env;          /* FMI 2: the callback functions */
    void *logEnvironment;     /* FMI 3: the instance environment */
    void (*logCallback)(void); /* FMI 3: the log message callback (cast back before the call) */
    void *(*allocate)(size_t nobj, size_t size);
    void (*release)(void *obj);
};

#define R(name) (m->v.r[vr_##name])
#define I(name) (m->v.i[vr_##name])
#define B(name) (m->v.b[vr_##name])

/* ---- implemented by each model (model.c) ---------------------------------- */

/* Check the parameters, without changing any value (called by
 * exitInitializationMode and after a tunable parameter changes; the change is
 * undone on failure). Return StatusError with a message via mi_log if invalid.
 * Initial discrete states are set by the initial event iteration. */
Status model_check(ModelInstance *m);

/* Set the initial values of calculated discrete variables (exitInitializationMode,
 * after model_check, before the initial event iteration). */
void model_initialize(ModelInstance *m);

/* Compute every calculated variable (derivatives, outputs, event indicators,
 * calculated parameters) from time, states, inputs, parameters and discrete states. */
void model_evaluate(ModelInstance *m);

/* One step of the event iteration at m->v.time: update discrete states and
 * re-initialise continuous states; set m->v.newDiscreteStatesNeeded,
 * m->v.valuesChanged and m->v.nextEventTime(Defined). */
void model_event_update(ModelInstance *m);

#if MODEL_HAS_DIRECTIONAL_DERIVATIVES
/* Directional derivative of the calculated variables: seed[vr] is the direction
 * of each known (continuous state or input; zero elsewhere); write d(vr) into
 * sens[vr] for every derivative, output and event indicator. Called with the
 * instance evaluated at the current point. */
void model_directional_derivative(ModelInstance *m, const double seed[N_VR], double sens[N_VR]);
#endif

#if MODEL_HAS_COMPLETED_STEP
/* Model Exchange: the importer's integrator accepted a step ending at the current
 * time and states (completedIntegratorStep). Set *enterEventMode for a step event;
 * set m->v.terminateSimulation to end the simulation. */
void model_completed_integrator_step(ModelInstance *m, bool *enterEventMode);
#endif

#if MODEL_HAS_CS_STEP_END
/* Co-simulation: called at the end of every successful doStep (inputs still those of the step). */
void model_cs_step_end(ModelInstance *m);
#endif

#if MODEL_HAS_CUSTOM_DO_STEP
/* Advance a co-simulation instance from m->v.time by h (inputs held). */
Status model_do_step(ModelInstance *m, double h);
#endif

/* ---- shared instance code (instance.c), used by the glue and by models ---- */

ModelInstance *mi_create(InterfaceType type, const char *instanceName, bool loggingOn,
                         void *(*allocate)(size_t, size_t), void (*release)(void *));
void mi_free(ModelInstance *m);
void mi_reset(ModelInstance *m);
void mi_log(ModelInstance *m, Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
bool mi_allowed(ModelInstance *m, const char *function, int modes);
const char *mi_mode_name(Mode mode);
void mi_evaluate(ModelInstance *m);
/* Whether the host set input vr since the end of initialisation (it is connected). */
bool mi_input_connected(const ModelInstance *m, unsigned vr);

Status mi_get_real(ModelInstance *m, const unsigned vr[], size_t n, double value[]);
Status mi_set_real(ModelInstance *m, const unsigned vr[], size_t n, const double value[]);
Status mi_get_integer(ModelInstance *m, const unsigned vr[], size_t n, int32_t value[]);
Status mi_set_integer(ModelInstance *m, const unsigned vr[], size_t n, const int32_t value[]);
Status mi_get_boolean(ModelInstance *m, const unsigned vr[], size_t n, bool value[]);
Status mi_set_boolean(ModelInstance *m, const unsigned vr[], size_t n, const bool value[]);

Status mi_enter_initialization(ModelInstance *m, double startTime, bool stopDefined, double stopTime);
Status mi_exit_initialization(ModelInstance *m);
Status mi_event_iteration_step(ModelInstance *m);
Status mi_event_iteration(ModelInstance *m);

Status mi_set_time(ModelInstance *m, double t);
Status mi_set_states(ModelInstance *m, const double x[], size_t nx);
Status mi_get_states(ModelInstance *m, double x[], size_t nx);
Status mi_get_derivatives(ModelInstance *m, double dx[], size_t nx);
Status mi_get_event_indicators(ModelInstance *m, double z[], size_t nz);
Status mi_get_nominals(ModelInstance *m, double nominals[], size_t nx);
Status mi_directional_derivative(ModelInstance *m, const unsigned unknowns[], size_t nUnknowns,
                                 const unsigned knowns[], size_t nKnowns, const double seed[],
                                 double sensitivity[]);
Status mi_do_step(ModelInstance *m, double t, double h, bool *terminate);
Status mi_completed_integrator_step(ModelInstance *m, bool *enterEventMode, bool *terminate);

Status mi_get_state(ModelInstance *m, void **state);
Status mi_set_state(ModelInstance *m, const void *state);
Status mi_free_state(ModelInstance *m, void **state);
size_t mi_serialized_size(void);
Status mi_serialize(ModelInstance *m, const void *state, unsigned char buffer[], size_t size);
Status mi_deserialize(ModelInstance *m, const unsigned char buffer[], size_t size, void **state);

#endif
