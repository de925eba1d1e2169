/*
 * The planar two-link arm of balsi.models.TwoLinkArm (same equations, same
 * parameters): M(q) q'' + C(q, q') q' + G(q) = tau with base parameters
 * theta = [a1, a2, a3, a4, b1, b2c, b2s],
 *
 *   M = [[a1 + 2k, a2 + k], [a2 + k, a2]],  k = a3 cos q2 + a4 sin q2,
 *   C q' + G = [-h q2' (2 q1' + q2') + s (b1 cos q1 + g2),  h q1'^2 + s g2],
 *   h = a3 sin q2 - a4 cos q2,  g2 = b2c cos(q1 + q2) + b2s sin(q1 + q2),
 *
 * s = gravity_sign. The states are q1, q2, qd1, qd2 (also the outputs); the
 * discrete outputs tau1_applied, tau2_applied hold the torque applied over the last
 * communication step, so that a controller identifies from the torque the arm
 * received, whatever the host's schedule.
 */
#include "model.h"

#include <math.h>

typedef struct {
    double a1, a2, a3, a4, b1, b2c, b2s;
} Theta;

static Theta base_parameters(ModelInstance *m) {
    Theta th;
    double k = R(me) * R(l1) * R(lce), bg = R(me) * R(lce) * R(g);
    th.a2 = R(Ie) + R(me) * R(lce) * R(lce);
    th.a1 = R(I1) + R(m1) * R(lc1) * R(lc1) + th.a2 + R(me) * R(l1) * R(l1);
    th.a3 = k * cos(R(delta_e));
    th.a4 = k * sin(R(delta_e));
    th.b1 = (R(m1) * R(lc1) + R(me) * R(l1)) * R(g);
    th.b2c = bg * cos(R(delta_e));
    th.b2s = bg * sin(R(delta_e));
    return th;
}

Status model_check(ModelInstance *m) {
    Theta th;
    if (!(R(m1) > 0.0) || !(R(l1) > 0.0) || !(R(me) > 0.0)) {
        mi_log(m, StatusError, "logStatusError", "m1, l1 and me must be positive (got %g, %g, %g)", R(m1), R(l1), R(me));
        return StatusError;
    }
    if (!(R(lc1) >= 0.0) || !(R(I1) >= 0.0) || !(R(lce) >= 0.0) || !(R(Ie) >= 0.0) || !(R(g) >= 0.0) ||
        !isfinite(R(delta_e))) {
        mi_log(m, StatusError, "logStatusError", "lc1, I1, lce, Ie and g must be >= 0 and delta_e finite");
        return StatusError;
    }
    if (I(gravity_sign) != -1 && I(gravity_sign) != 1) {
        mi_log(m, StatusError, "logStatusError", "gravity_sign must be -1 or 1, got %d", (int)I(gravity_sign));
        return StatusError;
    }
    th = base_parameters(m);
    /* M(q) > 0 for all q exactly when a2 > 0 and a2 (a1 - a2) > a3^2 + a4^2 */
    if (!(th.a2 > 0.0) || !(th.a2 * (th.a1 - th.a2) > th.a3 * th.a3 + th.a4 * th.a4)) {
        mi_log(m, StatusError, "logStatusError", "the parameters give a singular mass matrix M(q)");
        return StatusError;
    }
    return StatusOK;
}

void model_evaluate(ModelInstance *m) {
    Theta th = base_parameters(m);
    double q1 = R(q1), q2 = R(q2), w1 = R(qd1), w2 = R(qd2);
    double c2 = cos(q2), s2 = sin(q2), q12 = q1 + q2;
    double k = th.a3 * c2 + th.a4 * s2, h = th.a3 * s2 - th.a4 * c2;
    double g2 = th.b2c * cos(q12) + th.b2s * sin(q12);
    double sg = (double)I(gravity_sign);
    double m11 = th.a1 + 2.0 * k, m12 = th.a2 + k, m22 = th.a2;
    double r1 = R(tau1) - (-h * w2 * (2.0 * w1 + w2) + sg * (th.b1 * cos(q1) + g2));
    double r2 = R(tau2) - (h * w1 * w1 + sg * g2);
    double det = m11 * m22 - m12 * m12;
    R(a1) = th.a1;
    R(a2) = th.a2;
    R(a3) = th.a3;
    R(a4) = th.a4;
    R(b1) = th.b1;
    R(b2c) = th.b2c;
    R(b2s) = th.b2s;
    R(der_q1) = w1;
    R(der_q2) = w2;
    R(der_qd1) = (m22 * r1 - m12 * r2) / det;
    R(der_qd2) = (m11 * r2 - m12 * r1) / det;
}

void model_initialize(ModelInstance *m) {
    R(tau1_applied) = R(tau1);
    R(tau2_applied) = R(tau2);
}

void model_event_update(ModelInstance *m) {
    /* no events of its own; an event records the torque (model exchange) */
    if (R(tau1_applied) != R(tau1) || R(tau2_applied) != R(tau2)) m->v.valuesChanged = true;
    R(tau1_applied) = R(tau1);
    R(tau2_applied) = R(tau2);
    m->v.nextEventTimeDefined = false;
}

/* End of doStep(t, h): the torque held over [t, t + h] (co-simulation). */
void model_cs_step_end(ModelInstance *m) {
    R(tau1_applied) = R(tau1);
    R(tau2_applied) = R(tau2);
}

/*
 * d(qdd) along a direction (dq, dqd, dtau): from M qdd = tau - b,
 * M d(qdd) = dtau - db - dM qdd, with dM = [[2 dk, dk], [dk, 0]], dk = -h dq2, dh = k dq2.
 */
void model_directional_derivative(ModelInstance *m, const double seed[N_VR], double sens[N_VR]) {
    Theta th = base_parameters(m);
    double q1 = R(q1), q2 = R(q2), w1 = R(qd1), w2 = R(qd2);
    double dq1 = seed[vr_q1], dq2 = seed[vr_q2], dw1 = seed[vr_qd1], dw2 = seed[vr_qd2];
    double dt1 = seed[vr_tau1], dt2 = seed[vr_tau2];
    double c2 = cos(q2), s2 = sin(q2), q12 = q1 + q2;
    double k = th.a3 * c2 + th.a4 * s2, h = th.a3 * s2 - th.a4 * c2;
    double dk = -h * dq2, dh = k * dq2;
    double dg2 = (-th.b2c * sin(q12) + th.b2s * cos(q12)) * (dq1 + dq2);
    double sg = (double)I(gravity_sign);
    double m11 = th.a1 + 2.0 * k, m12 = th.a2 + k, m22 = th.a2;
    double det = m11 * m22 - m12 * m12;
    double acc1 = R(der_qd1), acc2 = R(der_qd2);
    double db1 = -dh * w2 * (2.0 * w1 + w2) - h * (dw2 * (2.0 * w1 + w2) + w2 * (2.0 * dw1 + dw2)) +
                 sg * (-th.b1 * sin(q1) * dq1 + dg2);
    double db2 = dh * w1 * w1 + 2.0 * h * w1 * dw1 + sg * dg2;
    double e1 = dt1 - db1 - (2.0 * dk * acc1 + dk * acc2);
    double e2 = dt2 - db2 - dk * acc1;
    sens[vr_der_q1] = dw1;
    sens[vr_der_q2] = dw2;
    sens[vr_der_qd1] = (m22 * e1 - m12 * e2) / det;
    sens[vr_der_qd2] = (m11 * e2 - m12 * e1) / det;
    sens[vr_q1] = dq1;
    sens[vr_q2] = dq2;
    sens[vr_qd1] = dw1;
    sens[vr_qd2] = dw2;
    sens[vr_tau1_applied] = 0.0;
    sens[vr_tau2_applied] = 0.0;
}
