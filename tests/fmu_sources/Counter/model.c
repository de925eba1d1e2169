/* y = gain u; count += k at every multiple of period (time events). */
#include "model.h"

Status model_check(ModelInstance *m) {
    if (!(R(period) > 0.0)) {
        mi_log(m, StatusError, "logStatusError", "period must be positive, got %g", R(period));
        return StatusError;
    }
    return StatusOK;
}

void model_initialize(ModelInstance *m) {
    I(count) = 0;
    R(next_tick) = m->v.startTime + R(period);
}

void model_evaluate(ModelInstance *m) { R(y) = R(gain) * R(u); }

void model_event_update(ModelInstance *m) {
    while (m->v.time >= R(next_tick) - 1e-12 * (1.0 + R(next_tick))) {
        I(count) += I(k);
        R(next_tick) += R(period);
    }
    m->v.nextEventTimeDefined = true;
    m->v.nextEventTime = R(next_tick);
}
