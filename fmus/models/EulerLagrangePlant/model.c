/*
 * One plant FMU for every model balsi can write in C: M(q) q'' + C(q, q') q' + G(q) = tau.
 *
 * This file is the FMU's plumbing only (variables, events, the solve for q''); the model's
 * mathematics is balsi_model.h / balsi_model.c (balsi.fmi.model_c: a built-in model's
 * equations translated to C, or the rigid-body engine driven by a robot's constant table),
 * and balsi_plant.h (balsi.fmi.export_plant) lists the value references of the exported
 * variables: tau{i} (inputs), q{i}, qd{i} (states and outputs), der(q{i}), der(qd{i}), the
 * base parameters theta (parameters) and tau{i}_applied (discrete outputs).
 *
 * tau{i}_applied is the torque the plant held over the last communication step
 * (co-simulation; model exchange: the torque at the last event), so that a controller
 * identifies from the torque the plant received, whatever the host's schedule.
 */
#include "model.h"

#include <math.h>

#include "balsi_model.h"
#include "balsi_plant.h"

static const unsigned VR_TAU[BALSI_N_DOF] = PLANT_VR_TAU;
static const unsigned VR_Q[BALSI_N_DOF] = PLANT_VR_Q;
static const unsigned VR_QD[BALSI_N_DOF] = PLANT_VR_QD;
static const unsigned VR_DER_Q[BALSI_N_DOF] = PLANT_VR_DER_Q;
static const unsigned VR_DER_QD[BALSI_N_DOF] = PLANT_VR_DER_QD;
static const unsigned VR_THETA[BALSI_N_THETA] = PLANT_VR_THETA;
static const unsigned VR_APPLIED[BALSI_N_DOF] = PLANT_VR_APPLIED;

#define VAL(vr) (m->v.r[(vr)])

/* In place: the Cholesky factor L (lower triangle of A, row-major n x n) of a symmetric A.
 * Returns 0 when A is not positive definite. */
static int cholesky(double *A, int n) {
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (k = 0; k < j; k++) d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        A[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s / d;
        }
    }
    return 1;
}

/* x = (L L^T)^-1 x */
static void cholesky_solve(const double *L, int n, double *x) {
    int i, k;
    for (i = 0; i < n; i++) {
        for (k = 0; k < i; k++) x[i] -= L[i * n + k] * x[k];
        x[i] /= L[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        for (k = i + 1; k < n; k++) x[i] -= L[k * n + i] * x[k];
        x[i] /= L[i * n + i];
    }
}

/* q'' = M(q)^-1 (tau - b(q, q')) at the instance's theta; 0 when M(q) is not positive definite. */
static int accelerations(ModelInstance *m, double acc[BALSI_N_DOF]) {
    double q[BALSI_N_DOF], qd[BALSI_N_DOF], theta[BALSI_N_THETA], M[BALSI_N_DOF * BALSI_N_DOF], b[BALSI_N_DOF];
    int i;
    for (i = 0; i < BALSI_N_DOF; i++) {
        q[i] = VAL(VR_Q[i]);
        qd[i] = VAL(VR_QD[i]);
        b[i] = 0.0;
    }
    for (i = 0; i < BALSI_N_THETA; i++) theta[i] = VAL(VR_THETA[i]);
    for (i = 0; i < BALSI_N_DOF * BALSI_N_DOF; i++) M[i] = 0.0;
    balsi_mass_and_bias(q, qd, theta, BALSI_CONSTANTS, M, b);
    if (!cholesky(M, BALSI_N_DOF)) return 0;
    for (i = 0; i < BALSI_N_DOF; i++) acc[i] = VAL(VR_TAU[i]) - b[i];
    cholesky_solve(M, BALSI_N_DOF, acc);
    return 1;
}

Status model_check(ModelInstance *m) {
    double acc[BALSI_N_DOF];
    int i;
    for (i = 0; i < BALSI_N_THETA; i++) {
        if (!isfinite(VAL(VR_THETA[i]))) {
            mi_log(m, StatusError, "logStatusError", "parameter %s must be finite, got %g",
                   MODEL_VARIABLES[VR_THETA[i]].name, VAL(VR_THETA[i]));
            return StatusError;
        }
    }
    for (i = 0; i < BALSI_N_DOF; i++) {
        if (!isfinite(VAL(VR_Q[i])) || !isfinite(VAL(VR_QD[i]))) {
            mi_log(m, StatusError, "logStatusError", "the state %s, %s must be finite",
                   MODEL_VARIABLES[VR_Q[i]].name, MODEL_VARIABLES[VR_QD[i]].name);
            return StatusError;
        }
    }
    if (!accelerations(m, acc)) {
        mi_log(m, StatusError, "logStatusError",
               "the base parameters give a mass matrix M(q) that is not positive definite at the current q");
        return StatusError;
    }
    return StatusOK;
}

void model_evaluate(ModelInstance *m) {
    double acc[BALSI_N_DOF];
    int i, ok = accelerations(m, acc);
    for (i = 0; i < BALSI_N_DOF; i++) {
        VAL(VR_DER_Q[i]) = VAL(VR_QD[i]);
        VAL(VR_DER_QD[i]) = ok ? acc[i] : NAN;
    }
    if (!ok && m->v.mode != ModeInstantiated && m->v.mode != ModeInitialization && m->v.mode != ModeError) {
        /* parameters are checked at the end of initialisation: M(q) lost definiteness on the way */
        mi_log(m, StatusError, "logStatusError", "M(q) is not positive definite at t = %.17g", m->v.time);
        m->v.mode = ModeError;
    }
}

/* tau_applied = tau; whether a value changed */
static bool record_applied(ModelInstance *m) {
    bool changed = false;
    int i;
    for (i = 0; i < BALSI_N_DOF; i++) {
        if (VAL(VR_APPLIED[i]) != VAL(VR_TAU[i])) changed = true;
        VAL(VR_APPLIED[i]) = VAL(VR_TAU[i]);
    }
    return changed;
}

void model_initialize(ModelInstance *m) { (void)record_applied(m); }

void model_event_update(ModelInstance *m) {
    /* no events of its own; an event records the torque (model exchange) */
    if (record_applied(m)) m->v.valuesChanged = true;
    m->v.nextEventTimeDefined = false;
}

/* End of doStep(t, h): the torque held over [t, t + h] (co-simulation). */
void model_cs_step_end(ModelInstance *m) { (void)record_applied(m); }
