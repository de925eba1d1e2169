/*
 * x' = A x + B (u + w), y = C x + D u; w jumps from 0 to w_step at the time event t_step.
 */
#include "model.h"

#include <math.h>

Status model_check(ModelInstance *m) {
    if (!isfinite(R(t_step))) {
        mi_log(m, StatusError, "logStatusError", "t_step must be finite, got %g", R(t_step));
        return StatusError;
    }
    return StatusOK;
}

void model_initialize(ModelInstance *m) { R(w) = 0.0; }

void model_evaluate(ModelInstance *m) {
    double f = R(u) + R(w);
    R(der_x1) = R(a11) * R(x1) + R(a12) * R(x2) + R(b1) * f;
    R(der_x2) = R(a21) * R(x1) + R(a22) * R(x2) + R(b2) * f;
    R(y) = R(c1) * R(x1) + R(c2) * R(x2) + R(d) * R(u);
}

void model_event_update(ModelInstance *m) {
    if (m->v.time >= R(t_step)) {
        if (R(w) != R(w_step)) {
            R(w) = R(w_step);
            m->v.valuesChanged = true;
        }
        m->v.nextEventTimeDefined = false;
    } else {
        m->v.nextEventTimeDefined = true;
        m->v.nextEventTime = R(t_step);
    }
}

void model_directional_derivative(ModelInstance *m, const double seed[N_VR], double sens[N_VR]) {
    double dx1 = seed[vr_x1], dx2 = seed[vr_x2], du = seed[vr_u];
    sens[vr_der_x1] = R(a11) * dx1 + R(a12) * dx2 + R(b1) * du;
    sens[vr_der_x2] = R(a21) * dx1 + R(a22) * dx2 + R(b2) * du;
    sens[vr_y] = R(c1) * dx1 + R(c2) * dx2 + R(d) * du;
    sens[vr_w] = 0.0;
}
