/*
 * Falling body that requests termination on landing: the event update at h <= 0
 * sets terminateSimulation (FMI 2 fmi2EventInfo.terminateSimulation, FMI 3
 * updateDiscreteStates' terminateSimulation; in co-simulation doStep returns early
 * with fmi2Discard / terminateSimulation = true at the landing time).
 */
#include "model.h"

Status model_check(ModelInstance *m) {
    if (!(R(g) > 0.0) || !(R(h) > 0.0)) {
        mi_log(m, StatusError, "logStatusError", "need g > 0 and h > 0 at the start (got %g, %g)", R(g), R(h));
        return StatusError;
    }
    return StatusOK;
}

void model_evaluate(ModelInstance *m) {
    R(der_h) = R(v);
    R(der_v) = -R(g);
    R(z_ground) = R(h);
}

void model_initialize(ModelInstance *m) { (void)m; }

void model_event_update(ModelInstance *m) {
    if (R(h) <= 0.0 && R(v) < 0.0) {
        m->v.terminateSimulation = true;
        mi_log(m, StatusOK, "logEvents", "landed at t = %.17g: requesting termination", m->v.time);
    }
    m->v.nextEventTimeDefined = false;
}
