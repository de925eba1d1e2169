/*
 * x' = -a x while the last completedIntegratorStep is at most `window` old, else 0.
 * completedIntegratorStep records the time (as an FMU with a delay buffer records
 * its history there).
 */
#include "model.h"

#include <math.h>

Status model_check(ModelInstance *m) {
    if (!(R(window) > 0.0) || !isfinite(R(a))) {
        mi_log(m, StatusError, "logStatusError", "need window > 0 and a finite (got %g, %g)", R(window), R(a));
        return StatusError;
    }
    return StatusOK;
}

void model_initialize(ModelInstance *m) {
    R(last_completed) = m->v.time;
    I(n_completed) = 0;
}

void model_evaluate(ModelInstance *m) {
    bool fresh = m->v.time - R(last_completed) <= R(window);
    R(der_x) = fresh ? -R(a) * R(x) : 0.0;
}

void model_event_update(ModelInstance *m) { m->v.nextEventTimeDefined = false; }

void model_completed_integrator_step(ModelInstance *m, bool *enterEventMode) {
    R(last_completed) = m->v.time;
    I(n_completed) += 1;
    *enterEventMode = false;
}
