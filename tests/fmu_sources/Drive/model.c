/* J w' + d w = M_A + M_B, phi' = w; flange B turns with flange A (a rigid inertia). */
#include "model.h"

#include <math.h>

Status model_check(ModelInstance *m) {
    if (!(R(J) > 0.0 && isfinite(R(J)))) {
        mi_log(m, StatusError, "logStatusError", "J must be positive and finite, got %g", R(J));
        return StatusError;
    }
    if (!(R(d) >= 0.0 && isfinite(R(d)))) {
        mi_log(m, StatusError, "logStatusError", "d must be finite and >= 0, got %g", R(d));
        return StatusError;
    }
    return StatusOK;
}

void model_initialize(ModelInstance *m) { (void)m; }

void model_evaluate(ModelInstance *m) {
    R(der_phiA) = R(wA);
    R(der_wA) = (R(M_A) + R(M_B) - R(d) * R(wA)) / R(J);
    R(phiB) = R(phiA);
    R(wB) = R(wA);
}

void model_event_update(ModelInstance *m) { m->v.nextEventTimeDefined = false; }
