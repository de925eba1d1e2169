/*
 * The BaLSI adaptive controller for the two-link arm as a co-simulation FMU.
 *
 * Output (any time, from the current inputs and estimate):
 *   tau = M(q, th) (qdd_des - K1 e1 - K2 e2) + C(q, qd, th) qd + G(q, th),
 *   K1 = I + beta alpha, K2 = alpha + beta, e1 = q - q_des, e2 = qd - qd_des,
 * as balsi.control.CertaintyEquivalenceController, evaluated (hold_compensation,
 * the default) at (q, qd) and the reference predicted to the middle of the step over
 * which the plant will hold it, (loop_delay_steps + 1/2) h after the sample; before the
 * second sample, and with hold_compensation = false, at the inputs themselves (see
 * law_point). V is always that of the sampled error.
 *
 * Identifier (balsi.identify.BaLSIIdentifier with the momentum regression
 * d/dt (Y_M theta) = tau + Y_CG theta), sampled at the communication points t_k:
 *   Phi = Y_M(q, qd) - int Y_CG, P = int tau;  G, Z from the moments of eqs. (17)-(18).
 * - int tau is the torque the plant applied between two samples, piecewise constant
 *   (zero-order hold): by default the plant's own report, the inputs tau{1,2}_applied
 *   read with the sample that ends the step. A host may read outputs and set inputs
 *   in any order (Jacobi, Gauss-Seidel either way): the plant's tau_applied at a
 *   communication point is the torque it held over the step that ended there, and it
 *   arrives here together with the q, qd of that same instant. Unconnected (never set
 *   after initialisation), the torque this FMU gave for the inputs before doStep is
 *   used, which is exact only for a host that sets the inputs, reads tau and then
 *   steps both FMUs; parameter torque_source forces one source (see model.toml).
 * - int Y_CG over a step integrates Y_CG along the cubic Hermite interpolant of the
 *   sampled (q, qd) (error O(h^4), see ycg_integral); the moments of Phi and P use
 *   the trapezoidal rule: they only weight the equations Phi(t_k) theta = P(t_k),
 *   which hold at every sample to O(h^4), so G theta = Z does too;
 * - events are checked at the samples: the regulation trigger (11) when
 *   V(e(t_k)) >= threshold after having been below it, the period (9) at the first
 *   sample with t_k >= tau_i + T. Both apply the exact update (21) over R^p,
 *   th += G^+ (Z - G th), with the rank by rank_tol and the data test by data_tol
 *   (the estimate is kept when it explains the data).
 * An event at t_k changes the estimate from the output of doStep(t_k, h) on.
 */
#include "linalg.h"
#include "model.h"

#include <math.h>
#include <string.h>

#define NT N_THETA
#define ND N_DOF

static void theta_hat(ModelInstance *m, double th[NT]) {
    th[0] = R(a1_hat);
    th[1] = R(a2_hat);
    th[2] = R(a3_hat);
    th[3] = R(a4_hat);
    th[4] = R(b1_hat);
    th[5] = R(b2c_hat);
    th[6] = R(b2s_hat);
}

static void set_theta_hat(ModelInstance *m, const double th[NT]) {
    R(a1_hat) = th[0];
    R(a2_hat) = th[1];
    R(a3_hat) = th[2];
    R(a4_hat) = th[3];
    R(b1_hat) = th[4];
    R(b2c_hat) = th[5];
    R(b2s_hat) = th[6];
}

static void theta_hat0(ModelInstance *m, double th[NT]) {
    th[0] = R(a1_hat0);
    th[1] = R(a2_hat0);
    th[2] = R(a3_hat0);
    th[3] = R(a4_hat0);
    th[4] = R(b1_hat0);
    th[5] = R(b2c_hat0);
    th[6] = R(b2s_hat0);
}

static void gains(ModelInstance *m, double K1[2][2], double K2[2][2]) {
    double a[2][2] = {{R(alpha_11), R(alpha_12)}, {R(alpha_21), R(alpha_22)}};
    double b[2][2] = {{R(beta_11), R(beta_12)}, {R(beta_21), R(beta_22)}};
    int i, j;
    for (i = 0; i < 2; i++)
        for (j = 0; j < 2; j++) {
            K1[i][j] = (i == j ? 1.0 : 0.0) + b[i][0] * a[0][j] + b[i][1] * a[1][j];
            K2[i][j] = a[i][j] + b[i][j];
        }
}

static bool positive_definite(double a11, double a12, double a21, double a22) {
    double s12 = 0.5 * (a12 + a21);
    return a11 > 0.0 && a11 * a22 - s12 * s12 > 0.0;
}

static void errors(ModelInstance *m, double e[4]) {
    e[0] = R(q1) - R(q1_des);
    e[1] = R(q2) - R(q2_des);
    e[2] = R(qd1) - R(qd1_des);
    e[3] = R(qd2) - R(qd2_des);
}

static double lyapunov(ModelInstance *m, const double e[4]) {
    return 0.5 * (R(position_weight) * (e[0] * e[0] + e[1] * e[1]) + R(velocity_weight) * (e[2] * e[2] + e[3] * e[3]));
}

static double margin(ModelInstance *m, const double e[4]) {
    return R(margin_gain) * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]);
}

Status model_check(ModelInstance *m) {
    int k;
    double th0[NT];
    theta_hat0(m, th0);
    if (!positive_definite(R(alpha_11), R(alpha_12), R(alpha_21), R(alpha_22)) ||
        !positive_definite(R(beta_11), R(beta_12), R(beta_21), R(beta_22))) {
        mi_log(m, StatusError, "logStatusError", "the symmetric parts of alpha and beta must be positive definite");
        return StatusError;
    }
    if (B(period_enabled) && !(R(T) > 0.0 && isfinite(R(T)))) {
        mi_log(m, StatusError, "logStatusError", "T must be positive and finite, got %g", R(T));
        return StatusError;
    }
    if (!(R(position_weight) > 0.0) || !(R(velocity_weight) > 0.0) || !(R(margin_gain) > 0.0)) {
        mi_log(m, StatusError, "logStatusError", "position_weight, velocity_weight and margin_gain must be positive");
        return StatusError;
    }
    if (!(R(rank_tol) > 0.0) || !(R(data_tol) >= 0.0 && R(data_tol) < 1.0)) {
        mi_log(m, StatusError, "logStatusError", "need rank_tol > 0 and 0 <= data_tol < 1");
        return StatusError;
    }
    if (I(gravity_sign) != -1 && I(gravity_sign) != 1) {
        mi_log(m, StatusError, "logStatusError", "gravity_sign must be -1 or 1, got %d", (int)I(gravity_sign));
        return StatusError;
    }
    if (I(torque_source) < 0 || I(torque_source) > 3) {
        mi_log(m, StatusError, "logStatusError", "torque_source must be 0, 1, 2 or 3, got %d", (int)I(torque_source));
        return StatusError;
    }
    for (k = 0; k < NT; k++)
        if (!isfinite(th0[k])) {
            mi_log(m, StatusError, "logStatusError", "the initial estimate must be finite");
            return StatusError;
        }
    if (!(B(estimate_a1) || B(estimate_a2) || B(estimate_a3) || B(estimate_a4) || B(estimate_b1) || B(estimate_b2c) ||
          B(estimate_b2s))) {
        mi_log(m, StatusError, "logStatusError", "at least one estimate_* parameter must be true");
        return StatusError;
    }
    return StatusOK;
}

void model_initialize(ModelInstance *m) {
    double th0[NT];
    const bool estimate[NT] = {B(estimate_a1), B(estimate_a2), B(estimate_a3), B(estimate_a4),
                               B(estimate_b1), B(estimate_b2c), B(estimate_b2s)};
    int k;
    memset(&m->v.data, 0, sizeof(m->v.data));
    theta_hat0(m, th0);
    set_theta_hat(m, th0);
    for (k = 0; k < NT; k++)
        if (estimate[k]) m->v.data.unknown[m->v.data.n_unknown++] = k;
    R(threshold) = 0.0;
    I(n_updates) = 0;
    R(last_update_time) = m->v.time;
    I(last_rank) = 0;
    I(last_kind) = 0;
    I(torque_source_used) = 0;
    I(loop_delay_steps) = 0;
}

/* M(q, th) and the bias C(q, qd, th) qd + G(q, th) of the arm at x = (q1, q2, qd1, qd2). */
static void mass_and_bias(ModelInstance *m, const double x[4], const double th[NT], double M[2][2], double bias[2]) {
    double q1 = x[0], q2 = x[1], w1 = x[2], w2 = x[3];
    double c2 = cos(q2), s2 = sin(q2), q12 = q1 + q2;
    double k = th[2] * c2 + th[3] * s2, h = th[2] * s2 - th[3] * c2;
    double g2 = th[5] * cos(q12) + th[6] * sin(q12);
    double sg = (double)I(gravity_sign);
    M[0][0] = th[0] + 2.0 * k;
    M[0][1] = M[1][0] = th[1] + k;
    M[1][1] = th[1];
    bias[0] = -h * w2 * (2.0 * w1 + w2) + sg * (th[4] * cos(q1) + g2);
    bias[1] = h * w1 * w1 + sg * g2;
}

static void sample(ModelInstance *m, double x[4]) {
    x[0] = R(q1);
    x[1] = R(q2);
    x[2] = R(qd1);
    x[3] = R(qd2);
}

/*
 * Where the law is evaluated: x = (q, qd) and ref = (q_des, qd_des, qdd_des).
 * A host holds the torque over a whole step, starting loop_delay_steps steps after the
 * sample it came from: a zero-order hold of the law at the sample lags the continuous
 * law by (loop_delay_steps + 1/2) h on average, which moves the closed loop by O(h)
 * (and with it the trigger's crossing, by ~7 times that lag in the paper's scenario).
 * With hold_compensation the law is evaluated at the state predicted to the middle of
 * that step, q + l qd + l^2/2 a, qd + l a, with a the mean acceleration over the last
 * interval (from the sampled qd, so model-free and O(h) exact): the held torque is then
 * the continuous law's mean over the step to O(h^2). The inputs are fresh (not sampled
 * yet, before doStep) when they differ from the last sample; after doStep the last
 * sample is the inputs and the one before gives the rate.
 */
static void law_point(ModelInstance *m, double x[4], double ref[6]) {
    ModelData *d = &m->v.data;
    double base[4], dt = 0.0, lead;
    int i;
    sample(m, x);
    ref[0] = R(q1_des);
    ref[1] = R(q2_des);
    ref[2] = R(qd1_des);
    ref[3] = R(qd2_des);
    ref[4] = R(qdd1_des);
    ref[5] = R(qdd2_des);
    if (!B(hold_compensation) || d->n_samples < 1) return;
    if (memcmp(x, d->x_prev, sizeof(base)) != 0) {
        memcpy(base, d->x_prev, sizeof(base));
        dt = m->v.time - d->t_prev;
    } else if (d->n_samples >= 2) {
        memcpy(base, d->x_prev2, sizeof(base));
        dt = d->t_prev - d->t_prev2;
    }
    if (!(dt > 0.0)) return;
    lead = ((double)I(loop_delay_steps) + 0.5) * dt;
    for (i = 0; i < 2; i++) {
        double a = (x[i + 2] - base[i + 2]) / dt;
        x[i] += lead * x[i + 2] + 0.5 * lead * lead * a;
        x[i + 2] += lead * a;
        ref[i] += lead * ref[i + 2] + 0.5 * lead * lead * ref[i + 4];
        ref[i + 2] += lead * ref[i + 4];
    }
}

void model_evaluate(ModelInstance *m) {
    double th[NT], M[2][2], bias[2], K1[2][2], K2[2][2], e[4], x[4], ref[6], v[2];
    int i;
    theta_hat(m, th);
    law_point(m, x, ref);
    mass_and_bias(m, x, th, M, bias);
    gains(m, K1, K2);
    for (i = 0; i < 4; i++) e[i] = x[i] - ref[i];
    for (i = 0; i < 2; i++)
        v[i] = ref[i + 4] - K1[i][0] * e[0] - K1[i][1] * e[1] - K2[i][0] * e[2] - K2[i][1] * e[3];
    R(tau1) = M[0][0] * v[0] + M[0][1] * v[1] + bias[0];
    R(tau2) = M[1][0] * v[0] + M[1][1] * v[1] + bias[1];
    errors(m, e); /* the trigger's V: of the sample itself */
    R(V) = lyapunov(m, e);
}

void model_event_update(ModelInstance *m) { m->v.nextEventTimeDefined = false; }

/* Y_M and Y_CG of the momentum regression at x = (q1, q2, qd1, qd2); sg = -gravity_sign. */
static void regressors_at(double sg, const double x[4], double ym[ND][NT], double ycg[ND][NT]) {
    double q1 = x[0], q2 = x[1], w1 = x[2], w2 = x[3];
    double c2 = cos(q2), s2 = sin(q2), q12 = q1 + q2, c12 = cos(q12), s12 = sin(q12);
    double r = 2.0 * w1 + w2, w = w1 * (w1 + w2);
    memset(ym, 0, sizeof(double) * ND * NT);
    memset(ycg, 0, sizeof(double) * ND * NT);
    ym[0][0] = w1;
    ym[0][1] = w2;
    ym[0][2] = c2 * r;
    ym[0][3] = s2 * r;
    ym[1][1] = w1 + w2;
    ym[1][2] = c2 * w1;
    ym[1][3] = s2 * w1;
    ycg[0][4] = sg * cos(q1);
    ycg[0][5] = sg * c12;
    ycg[0][6] = sg * s12;
    ycg[1][2] = -s2 * w;
    ycg[1][3] = c2 * w;
    ycg[1][5] = sg * c12;
    ycg[1][6] = sg * s12;
}

/*
 * The integral of Y_CG over a step of length dt between the samples xa and xb.
 * Inside a step the torque is held, so q is smooth there: its cubic Hermite
 * interpolant from (q, qd) at both ends is exact to O(dt^4), the interpolated rate to
 * O(dt^3) with zero mean error, and 3-point Gauss-Legendre quadrature of Y_CG along
 * it gives O(dt^5) per step, O(dt^4) over a window (the trapezoidal rule: O(dt^2)).
 */
static void ycg_integral(double sg, const double xa[4], const double xb[4], double dt, double out[ND][NT]) {
    static const double node[3] = {0.11270166537925831, 0.5, 0.88729833462074169};
    static const double weight[3] = {5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0};
    double ym[ND][NT], ycg[ND][NT], x[4];
    int k, i, j;
    memset(out, 0, sizeof(double) * ND * NT);
    for (k = 0; k < 3; k++) {
        double s = node[k], s2 = s * s, s3 = s2 * s;
        double h00 = 2.0 * s3 - 3.0 * s2 + 1.0, h10 = s3 - 2.0 * s2 + s, h01 = -2.0 * s3 + 3.0 * s2, h11 = s3 - s2;
        double d00 = 6.0 * s2 - 6.0 * s, d10 = 3.0 * s2 - 4.0 * s + 1.0, d01 = -d00, d11 = 3.0 * s2 - 2.0 * s;
        for (i = 0; i < 2; i++) {
            x[i] = h00 * xa[i] + h10 * dt * xa[i + 2] + h01 * xb[i] + h11 * dt * xb[i + 2];
            x[i + 2] = (d00 * xa[i] + d01 * xb[i]) / dt + d10 * xa[i + 2] + d11 * xb[i + 2];
        }
        regressors_at(sg, x, ym, ycg);
        for (i = 0; i < ND; i++)
            for (j = 0; j < NT; j++) out[i][j] += weight[k] * dt * ycg[i][j];
    }
}

/* Phi and P at the current sample, reduced to the unknowns (the known part moves to P). */
static void reduced_sample(ModelInstance *m, double ym[ND][NT], double phi_u[ND][NT], double p_u[ND]) {
    ModelData *d = &m->v.data;
    double th[NT], phi[ND][NT];
    bool known[NT];
    int i, j;
    theta_hat(m, th);
    for (j = 0; j < NT; j++) known[j] = true;
    for (j = 0; j < d->n_unknown; j++) known[d->unknown[j]] = false;
    for (i = 0; i < ND; i++) {
        p_u[i] = d->P[i];
        for (j = 0; j < NT; j++) {
            phi[i][j] = ym[i][j] - d->Icg[i][j];
            if (known[j]) p_u[i] -= phi[i][j] * th[j];
        }
        for (j = 0; j < d->n_unknown; j++) phi_u[i][j] = phi[i][d->unknown[j]];
    }
}

/* Add the trapezoidal integral over an interval of length dt of the centred moments. */
static void accumulate(ModelData *d, double dt, const double phi_a[ND][NT], const double p_a[ND],
                       const double phi_b[ND][NT], const double p_b[ND]) {
    int n = d->n_unknown, i, j, l, s;
    for (s = 0; s < 2; s++) {
        const double(*phi)[NT] = s == 0 ? phi_a : phi_b;
        const double *p = s == 0 ? p_a : p_b;
        double w = 0.5 * dt, pc[ND], fc[ND][NT];
        for (i = 0; i < ND; i++) {
            pc[i] = p[i] - d->d[i];
            d->R1[i] += w * pc[i];
            for (j = 0; j < n; j++) {
                fc[i][j] = phi[i][j] - d->c[i][j];
                d->S1[i][j] += w * fc[i][j];
            }
        }
        for (j = 0; j < n; j++) {
            for (l = 0; l < n; l++) d->S2[j][l] += w * (fc[0][j] * fc[0][l] + fc[1][j] * fc[1][l]);
            d->R2[j] += w * (fc[0][j] * pc[0] + fc[1][j] * pc[1]);
        }
    }
}

/* Move the centre to the running mean; G and Z are unchanged (balsi RunningMoments.recentre). */
static void recentre(ModelData *d, double length) {
    int n = d->n_unknown, i, j, l;
    double mean_phi[ND][NT], mean_p[ND];
    if (!(length > 0.0)) return;
    for (i = 0; i < ND; i++) {
        mean_p[i] = d->R1[i] / length;
        for (j = 0; j < n; j++) mean_phi[i][j] = d->S1[i][j] / length;
    }
    for (j = 0; j < n; j++) {
        for (l = 0; l < n; l++) d->S2[j][l] -= d->S1[0][j] * mean_phi[0][l] + d->S1[1][j] * mean_phi[1][l];
        d->R2[j] -= d->S1[0][j] * mean_p[0] + d->S1[1][j] * mean_p[1];
    }
    for (i = 0; i < ND; i++) {
        d->d[i] += mean_p[i];
        d->R1[i] = 0.0;
        for (j = 0; j < n; j++) {
            d->c[i][j] += mean_phi[i][j];
            d->S1[i][j] = 0.0;
        }
    }
}

/* The exact update (21) over R^p; returns the rank of G. */
static int update(ModelInstance *m, double t) {
    ModelData *d = &m->v.data;
    int n = d->n_unknown, i, j, l, rank = 0;
    double L = t - d->t0, G[LINALG_MAX][LINALG_MAX], A[LINALG_MAX][LINALG_MAX], V[LINALG_MAX][LINALG_MAX];
    double lam[LINALG_MAX], Z[LINALG_MAX], th[NT], thu[LINALG_MAX], misfit[LINALG_MAX];
    double norm_mis = 0.0, norm_th = 0.0, norm_z = 0.0;
    theta_hat(m, th);
    for (j = 0; j < n; j++) {
        thu[j] = th[d->unknown[j]];
        Z[j] = 2.0 * (L * d->R2[j] - (d->S1[0][j] * d->R1[0] + d->S1[1][j] * d->R1[1]));
        for (l = 0; l < n; l++)
            G[j][l] = 2.0 * (L * d->S2[j][l] - (d->S1[0][j] * d->S1[0][l] + d->S1[1][j] * d->S1[1][l]));
    }
    for (j = 0; j < n; j++)
        for (l = 0; l < j; l++) G[j][l] = G[l][j] = 0.5 * (G[j][l] + G[l][j]);
    for (j = 0; j < n; j++) {
        misfit[j] = Z[j];
        for (l = 0; l < n; l++) {
            misfit[j] -= G[j][l] * thu[l];
            A[j][l] = G[j][l];
        }
        norm_mis += misfit[j] * misfit[j];
        norm_th += thu[j] * thu[j];
        norm_z += Z[j] * Z[j];
    }
    symmetric_eigen(n, A, lam, V);
    if (n > 0 && lam[0] > 0.0)
        for (j = 0; j < n; j++)
            if (lam[j] > R(rank_tol) * lam[0]) rank++;
    if (rank == 0 || sqrt(norm_mis) <= R(data_tol) * (lam[0] * sqrt(norm_th) + sqrt(norm_z))) return rank;
    for (j = 0; j < rank; j++) {
        double proj = 0.0;
        for (i = 0; i < n; i++) proj += V[i][j] * misfit[i];
        proj /= lam[j];
        for (i = 0; i < n; i++) thu[i] += V[i][j] * proj;
    }
    for (j = 0; j < n; j++) th[d->unknown[j]] = thu[j];
    set_theta_hat(m, th);
    return rank;
}

/* Apply one identifier event at t (kind 1: trigger, 2: period). */
static void identifier_event(ModelInstance *m, double t, int kind, const double e[4]) {
    ModelData *d = &m->v.data;
    int rank = update(m, t);
    R(threshold) = lyapunov(m, e) + margin(m, e);
    R(last_update_time) = t;
    I(last_rank) = rank;
    I(last_kind) = kind;
    I(n_updates) += 1;
    recentre(d, t - d->t0);
    d->armed = lyapunov(m, e) - R(threshold) < 0.0;
    mi_log(m, StatusOK, "logEvents", "%s update at t = %.17g, rank %d", kind == 1 ? "trigger" : "period", t, rank);
}

Status model_do_step(ModelInstance *m, double h) {
    ModelData *d = &m->v.data;
    double t = m->v.time, x[4], ym[ND][NT], ycg[ND][NT], icg[ND][NT], phi_u[ND][NT], p_u[ND], e[4], tau_now[ND];
    int i, j;
    bool first = !d->started;
    mi_evaluate(m);
    if (!isfinite(R(tau1)) || !isfinite(R(tau2)) || !isfinite(R(V))) {
        mi_log(m, StatusError, "logStatusError", "doStep at t = %.17g: the inputs are not finite", t);
        return StatusError;
    }
    /* the torque the master read for these inputs, before any event at t */
    tau_now[0] = R(tau1);
    tau_now[1] = R(tau2);
    sample(m, x);
    regressors_at(-(double)I(gravity_sign), x, ym, ycg);
    errors(m, e);
    if (!d->started) {
        d->started = true;
        d->t0 = t;
        R(threshold) = lyapunov(m, e) + margin(m, e);
        R(last_update_time) = t;
        d->armed = lyapunov(m, e) - R(threshold) < 0.0;
        reduced_sample(m, ym, phi_u, p_u);
    } else {
        double dt = t - d->t_prev, V, guard, applied[ND];
        bool trigger = false, period = false;
        int source = I(torque_source);
        if (source == 0)
            source = mi_input_connected(m, vr_tau1_applied) && mi_input_connected(m, vr_tau2_applied) ? 3 : 1;
        I(torque_source_used) = source;
        for (i = 0; i < ND; i++)
            applied[i] = source == 3 ? (i == 0 ? R(tau1_applied) : R(tau2_applied))
                                     : source == 2 ? d->tau_late[i] : d->tau_held[i];
        if (!isfinite(applied[0]) || !isfinite(applied[1])) {
            mi_log(m, StatusError, "logStatusError", "doStep at t = %.17g: tau_applied is not finite", t);
            return StatusError;
        }
        if (source == 3) { /* which of its past outputs the plant held: the host's loop delay */
            double miss_now = fmax(fabs(applied[0] - d->tau_after[0]), fabs(applied[1] - d->tau_after[1]));
            double miss_late = fmax(fabs(applied[0] - d->tau_late[0]), fabs(applied[1] - d->tau_late[1]));
            if (miss_late < miss_now) I(loop_delay_steps) = 1;
            else if (miss_now < miss_late) I(loop_delay_steps) = 0;
        }
        ycg_integral(-(double)I(gravity_sign), d->x_prev, x, dt, icg);
        for (i = 0; i < ND; i++) {
            d->P[i] += dt * applied[i];
            for (j = 0; j < NT; j++) d->Icg[i][j] += icg[i][j];
        }
        reduced_sample(m, ym, phi_u, p_u);
        accumulate(d, dt, (const double(*)[NT])d->phi_prev, d->p_prev, (const double(*)[NT])phi_u, p_u);
        V = lyapunov(m, e);
        guard = V - R(threshold);
        if (B(trigger_enabled)) {
            if (d->armed && guard >= 0.0) trigger = true;
            else if (!d->armed && guard < 0.0) d->armed = true;
        }
        if (B(period_enabled) && t + 1e-6 * h >= R(last_update_time) + R(T)) period = true;
        if (trigger || period) {
            identifier_event(m, t, trigger ? 1 : 2, e);
        }
    }
    memcpy(d->phi_prev, phi_u, sizeof(phi_u));
    memcpy(d->p_prev, p_u, sizeof(p_u));
    memcpy(d->x_prev2, d->x_prev, sizeof(x));
    d->t_prev2 = d->t_prev;
    memcpy(d->x_prev, x, sizeof(x));
    d->t_prev = t;
    if (d->n_samples < 2) d->n_samples += 1; /* only 0, 1 or "2 or more" matter */
    d->tau_held[0] = tau_now[0];
    d->tau_held[1] = tau_now[1];
    /* the torque a host reads after this step, before it sets new inputs */
    m->v.dirty = true;
    mi_evaluate(m);
    if (first) memcpy(d->tau_late, tau_now, sizeof(tau_now));
    else memcpy(d->tau_late, d->tau_after, sizeof(d->tau_after));
    d->tau_after[0] = R(tau1);
    d->tau_after[1] = R(tau2);
    m->v.dirty = true;
    return StatusOK;
}
