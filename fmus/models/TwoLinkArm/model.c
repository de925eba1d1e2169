/*
 * The planar two-link arm of balsi.models.TwoLinkArm as an FMU: this file is the FMU's
 * plumbing (variables, events, the 2x2 solve); the arm's equations (the base parameters,
 * M(q) and C(q, q') q' + G(q), and the derivative of the latter along a direction) are
 * two_link_equations.h, which balsi's FMU build translates from the Python functions of
 * balsi.models.two_link_equations, the ones the Python and compiled paths run.
 *
 * Joint friction and armature (balsi.models.friction): ia1, ia2 are added to M's diagonal and
 * the torque of two_link_joint_friction (the same header; fv qd + fc tanh(qd / v_c)) to the bias.
 *
 * The states are q1, q2, qd1, qd2 (also the outputs); the discrete outputs tau1_applied,
 * tau2_applied hold the torque applied over the last communication step, so that a
 * controller identifies from the torque the arm received, whatever the host's schedule.
 */
#include "model.h"

#include <math.h>

#include "two_link_equations.h"

#define N_THETA 7

typedef struct {
    double a1, a2, a3, a4, b1, b2c, b2s;
} Theta;

static void base_parameters_into(ModelInstance *m, double th[N_THETA]) {
    const double p[TWO_LINK_N_PHYSICAL] = TWO_LINK_PHYSICAL;
    int k;
    for (k = 0; k < N_THETA; k++) th[k] = 0.0;
    two_link_base_parameters(p, th);
}

static Theta base_parameters(ModelInstance *m) {
    double v[N_THETA];
    Theta th;
    base_parameters_into(m, v);
    th.a1 = v[0];
    th.a2 = v[1];
    th.a3 = v[2];
    th.a4 = v[3];
    th.b1 = v[4];
    th.b2c = v[5];
    th.b2s = v[6];
    return th;
}

/* M += diag(ia), bias += friction torque (and, with dqd != NULL, dbias += its derivative). */
static void add_friction(ModelInstance *m, const double qd[2], double M[4], double bias[2], const double *dqd,
                         double dbias[2]) {
    const double f1[2] = {R(fv1), R(fc1)}, f2[2] = {R(fv2), R(fc2)}, vc[1] = {R(coulomb_velocity)};
    const double *f[2] = {f1, f2};
    const double zero[2] = {0.0, 0.0}, dvc[1] = {0.0};
    double y[2], dy[2];
    int j;
    M[0] += R(ia1);
    M[3] += R(ia2);
    for (j = 0; j < 2; j++) {
        y[0] = y[1] = 0.0;
        if (dqd == NULL) {
            two_link_joint_friction(&qd[j], f[j], vc, y);
        } else {
            dy[0] = dy[1] = 0.0;
            two_link_joint_friction_d(&qd[j], f[j], vc, y, &dqd[j], zero, dvc, dy);
            dbias[j] += dy[1];
        }
        bias[j] += y[1];
    }
}

/* x = M^-1 r for the 2x2 M (row-major), by Cramer's rule as the Python path. */
static void solve2(const double M[4], const double r[2], double x[2]) {
    double det = M[0] * M[3] - M[1] * M[2];
    x[0] = (M[3] * r[0] - M[1] * r[1]) / det;
    x[1] = (M[0] * r[1] - M[2] * r[0]) / det;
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
    if (!(R(ia1) >= 0.0) || !(R(ia2) >= 0.0) || !(R(fv1) >= 0.0) || !(R(fv2) >= 0.0) || !(R(fc1) >= 0.0) ||
        !(R(fc2) >= 0.0) || !isfinite(R(ia1) + R(ia2) + R(fv1) + R(fv2) + R(fc1) + R(fc2))) {
        mi_log(m, StatusError, "logStatusError", "ia1, ia2, fv1, fv2, fc1 and fc2 must be finite and >= 0");
        return StatusError;
    }
    if (!(R(coulomb_velocity) > 0.0) || !isfinite(R(coulomb_velocity))) {
        mi_log(m, StatusError, "logStatusError", "coulomb_velocity must be finite and > 0, got %g", R(coulomb_velocity));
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
    double th[N_THETA], M[4] = {0.0, 0.0, 0.0, 0.0}, bias[2] = {0.0, 0.0}, r[2], acc[2];
    const double c[TWO_LINK_N_CONSTANTS] = TWO_LINK_CONSTANTS;
    const double q[2] = {R(q1), R(q2)}, qd[2] = {R(qd1), R(qd2)};
    base_parameters_into(m, th);
    two_link_mass_and_bias(q, qd, th, c, M, bias);
    add_friction(m, qd, M, bias, NULL, NULL);
    r[0] = R(tau1) - bias[0];
    r[1] = R(tau2) - bias[1];
    solve2(M, r, acc);
    R(a1) = th[0];
    R(a2) = th[1];
    R(a3) = th[2];
    R(a4) = th[3];
    R(b1) = th[4];
    R(b2c) = th[5];
    R(b2s) = th[6];
    R(der_q1) = qd[0];
    R(der_q2) = qd[1];
    R(der_qd1) = acc[0];
    R(der_qd2) = acc[1];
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
 * M d(qdd) = dtau - db - dM qdd, with dM and db the derivative of the equations.
 */
void model_directional_derivative(ModelInstance *m, const double seed[N_VR], double sens[N_VR]) {
    double th[N_THETA], M[4] = {0.0, 0.0, 0.0, 0.0}, bias[2] = {0.0, 0.0}, e[2], dacc[2];
    double dM[4] = {0.0, 0.0, 0.0, 0.0}, dbias[2] = {0.0, 0.0};
    const double dth[N_THETA] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    const double c[TWO_LINK_N_CONSTANTS] = TWO_LINK_CONSTANTS, dc[TWO_LINK_N_CONSTANTS] = {0.0};
    const double q[2] = {R(q1), R(q2)}, qd[2] = {R(qd1), R(qd2)};
    const double dq[2] = {seed[vr_q1], seed[vr_q2]}, dqd[2] = {seed[vr_qd1], seed[vr_qd2]};
    const double acc[2] = {R(der_qd1), R(der_qd2)};
    base_parameters_into(m, th);
    two_link_mass_and_bias_d(q, qd, th, c, M, bias, dq, dqd, dth, dc, dM, dbias);
    add_friction(m, qd, M, bias, dqd, dbias);
    e[0] = seed[vr_tau1] - dbias[0] - (dM[0] * acc[0] + dM[1] * acc[1]);
    e[1] = seed[vr_tau2] - dbias[1] - (dM[2] * acc[0] + dM[3] * acc[1]);
    solve2(M, e, dacc);
    sens[vr_der_q1] = dqd[0];
    sens[vr_der_q2] = dqd[1];
    sens[vr_der_qd1] = dacc[0];
    sens[vr_der_qd2] = dacc[1];
    sens[vr_q1] = dq[0];
    sens[vr_q2] = dq[1];
    sens[vr_qd1] = dqd[0];
    sens[vr_qd2] = dqd[1];
    sens[vr_tau1_applied] = 0.0;
    sens[vr_tau2_applied] = 0.0;
}
