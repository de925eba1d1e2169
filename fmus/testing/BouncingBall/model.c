/*
 * Bouncing ball. The event indicator is the height while in flight; the relation
 * "h <= 0 while falling" includes z == 0, so an importer that stops exactly on
 * the root (as CVODE does) and one that stops just past it both bounce.
 */
#include "model.h"

Status model_check(ModelInstance *m) {
    if (!(R(g) > 0.0) || !(R(e) >= 0.0 && R(e) <= 1.0) || !(R(v_min) >= 0.0)) {
        mi_log(m, StatusError, "logStatusError", "need g > 0, 0 <= e <= 1 and v_min >= 0 (got %g, %g, %g)", R(g),
               R(e), R(v_min));
        return StatusError;
    }
    return StatusOK;
}

void model_evaluate(ModelInstance *m) {
    if (B(resting)) {
        R(der_h) = 0.0;
        R(der_v) = 0.0;
        R(z_floor) = 1.0;
    } else {
        R(der_h) = R(v);
        R(der_v) = -R(g);
        R(z_floor) = R(h);
    }
}

void model_initialize(ModelInstance *m) {
    I(impacts) = 0;
    R(t_impact) = -1.0;
    /* released on or below the floor without upward speed: it stays there */
    B(resting) = R(h) <= 0.0 && R(v) <= 0.0;
    if (B(resting)) {
        R(h) = 0.0;
        R(v) = 0.0;
    }
}

void model_event_update(ModelInstance *m) {
    if (!B(resting) && R(h) <= 0.0 && R(v) < 0.0) {
        R(h) = 0.0;
        R(v) = -R(e) * R(v);
        I(impacts) += 1;
        R(t_impact) = m->v.time;
        if (R(v) < R(v_min)) {
            R(v) = 0.0;
            B(resting) = true;
        }
        m->v.valuesChanged = true;
    }
    m->v.nextEventTimeDefined = false;
}

void model_directional_derivative(ModelInstance *m, const double seed[N_VR], double sens[N_VR]) {
    sens[vr_der_h] = B(resting) ? 0.0 : seed[vr_v];
    sens[vr_der_v] = 0.0;
    sens[vr_z_floor] = B(resting) ? 0.0 : seed[vr_h];
    sens[vr_h] = seed[vr_h];
    sens[vr_v] = seed[vr_v];
}
