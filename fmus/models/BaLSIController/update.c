/*
 * The update at an identifier event, with balsi.identify.UpdateSolver's rules over R^p:
 * - the window matrix [[G, Z], [Z^T, H]] = 2 (L Q - S^T S) of the moments (moments.c),
 *   for the unknowns and the torque hypothesis in use;
 * - its error bound from the data's resolution (data_rtol, data_atol; the integration
 *   part of balsi.identify.Resolution.moment_error, no noise: entrywise for G's eigenvalues,
 *   along the directions and the residual for the misfits) and the round-off;
 * - the directions used: eigenvalues of G above rank_tol times the largest and above
 *   twice what the error can move them by (the others are deferred to later data);
 * - the event is no change when its misfit along every direction used is within
 *   DECISION_MARGIN times its resolution r_k: the relaxed law then keeps the estimate (and
 *   the exact law within data_tol (|G| |th| + |Z|)), the exact law still takes its fit;
 * - the fit: th += sum_k f_k v_k v_k^T (Z - G th) / lambda_k: the exact law has f_k = 1 on the
 *   resolved directions, and both laws weigh the others (the relaxed law: every direction
 *   of the rank) by their trust t_k = gamma (lambda_k w / r_k)^2, f_k = t_k / (1 + t_k)
 *   (the exact law's deferred directions with the relaxed law's default gamma).
 *   Unlike UpdateSolver, no parameter set bounds the result.
 * Without tau_applied (and with torque_source = -1) the torque hypothesis is chosen here:
 * the one whose least-squares misfit H - Z^T G^+ Z over the directions used is smallest
 * (source_of).
 */
#include "balsi_model.h"
#include "balsi_control_equations.h"
#include "controller.h"
#include "linalg.h"

#include <math.h>
#include <string.h>

/* Entry (j, l) of the window matrix 2 (L Q - S^T S), columns of Psi. */
static double window(const ModelData *d, double L, int j, int l) {
    double s = 0.0;
    int i;
    for (i = 0; i < ND; i++) s += d->S1[i][j] * d->S1[i][l];
    return 2.0 * (L * d->S2[j][l] - s);
}

/* The data's integration error along combinations a, b of Psi's columns (NQ entries each), at
 * the data's resolution: balsi_combination_error, translated from
 * balsi.identify.resolution_equations (the Python path's IntegrationError). */
static double combination_error(ModelInstance *m, double L, const double a[NQ], const double b[NQ]) {
    const ModelData *d = &m->v.data;
    double tol[4], parts[10] = {0.0};
    tol[0] = RESOLUTION_SAFETY * R(data_rtol) + UNIT_ROUNDOFF;
    tol[1] = RESOLUTION_SAFETY * R(data_atol);
    tol[2] = L;
    tol[3] = ND;
    return balsi_combination_error(&d->S2[0][0], &d->S1[0][0], a, b, tol, parts);
}

/* The integration error bound of window entry (j, l): the combinations e_j, e_l. */
static double integration_error(ModelInstance *m, double L, int j, int l) {
    double a[NQ] = {0.0}, b[NQ] = {0.0};
    a[j] = 1.0;
    b[l] = 1.0;
    return combination_error(m, L, a, b);
}

typedef struct {
    int n, used, deferred;
    double L, norm_g;
    double G[LINALG_MAX][LINALG_MAX], E[LINALG_MAX][LINALG_MAX]; /* G and its error bound E_G */
    double lam[LINALG_MAX], V[LINALG_MAX][LINALG_MAX];
    int dir[LINALG_MAX]; /* the directions used (columns of V) */
} Decomposition;

/* G, its eigen-decomposition and the directions the data resolve. */
static void decompose(ModelInstance *m, double t, Decomposition *g) {
    const ModelData *d = &m->v.data;
    double A[LINALG_MAX][LINALG_MAX];
    int n = d->n_unknown, j, l, k, rank = 0;
    g->n = n;
    g->L = t - d->t0;
    for (j = 0; j < n; j++)
        for (l = 0; l < n; l++) {
            g->G[j][l] = A[j][l] = window(d, g->L, j, l);
            g->E[j][l] = n * UNIT_ROUNDOFF * fabs(g->G[j][l]) + integration_error(m, g->L, j, l);
        }
    symmetric_eigen(n, A, g->lam, g->V);
    g->norm_g = n > 0 ? fmax(g->lam[0], -g->lam[n - 1]) : 0.0;
    if (n > 0 && g->lam[0] > 0.0)
        for (k = 0; k < n; k++)
            if (g->lam[k] > R(rank_tol) * g->lam[0]) rank++;
    g->used = 0;
    for (k = 0; k < rank; k++) { /* resolved: above twice |dG v_k| <= |E_G |v_k|| + round-off */
        double e2 = 0.0;
        for (j = 0; j < n; j++) {
            double a = 0.0;
            for (l = 0; l < n; l++) a += g->E[j][l] * fabs(g->V[l][k]);
            e2 += a * a;
        }
        if (g->lam[k] > 2.0 * (sqrt(e2) + n * UNIT_ROUNDOFF * g->norm_g)) g->dir[g->used++] = k;
    }
    g->deferred = rank - g->used;
}

/* Z for torque column s, and the least-squares misfit H - Z^T G^+ Z over the directions used. */
static double misfit_of(const ModelData *d, const Decomposition *g, int s, double Z[LINALG_MAX]) {
    double H = window(d, g->L, NT + s, NT + s);
    int j, k;
    for (j = 0; j < g->n; j++) Z[j] = window(d, g->L, j, NT + s);
    for (k = 0; k < g->used; k++) {
        double proj = 0.0;
        for (j = 0; j < g->n; j++) proj += g->V[j][g->dir[k]] * Z[j];
        H -= proj * proj / g->lam[g->dir[k]];
    }
    return H;
}

/* The torque hypothesis in use: forced by torque_source; else the plant's report when the host
 * connects tau_applied (exact by construction); else the FMU's own output the data support, the
 * smallest misfit, in the order of preference below and switching only on a clear difference (a
 * quarter of the misfit), so that near-ties (candidates equal but for a step or two) stay put. */
static int source_of(ModelInstance *m, const Decomposition *g) {
    static const int order[N_SOURCES - 1] = {SRC_AFTER, SRC_AFTER_LATE, SRC_HELD, SRC_HELD_LATE};
    const ModelData *d = &m->v.data;
    double Z[LINALG_MAX], best_misfit;
    int k, s, best = d->source;
    bool applied = true;
    if (I(torque_source) >= 0) return I(torque_source);
    for (s = 0; s < ND; s++) applied = applied && mi_input_connected(m, VR_TAU_APPLIED + (unsigned)s);
    if (applied) return SRC_APPLIED;
    if (g->used == 0) return d->source;
    best_misfit = fabs(misfit_of(d, g, d->source, Z));
    for (k = 0; k < N_SOURCES - 1; k++) {
        double f = fabs(misfit_of(d, g, order[k], Z));
        if (f < 0.25 * best_misfit) {
            best_misfit = f;
            best = order[k];
        }
    }
    return best;
}

/* How many times better one loop delay's torque records must explain the window's data than
 * the other's before the data name the host's delay. The wrong record is off by O(h) torques,
 * the right one by the quadrature's O(h^4): in the paper's loop the ratio passes 1e2 at the
 * fourth sample at h = 1e-2 and within 0.2 s at h = 1e-4, while the two misfits stay within a
 * few times of each other as long as the directions of G they differ along are unresolved
 * (a single sample near round-off reached 1e2 at h = 1e-4: step.c asks for DELAY_SAMPLES in
 * a row). */
#define DELAY_EVIDENCE 1e2

int delay_from_data(ModelInstance *m, double t) {
    const ModelData *d = &m->v.data;
    Decomposition g;
    double Z[LINALG_MAX], f0, f1, noise;
    decompose(m, t, &g);
    if (g.used == 0) return -1;
    f0 = fmin(fabs(misfit_of(d, &g, SRC_HELD, Z)), fabs(misfit_of(d, &g, SRC_AFTER, Z)));
    f1 = fmin(fabs(misfit_of(d, &g, SRC_HELD_LATE, Z)), fabs(misfit_of(d, &g, SRC_AFTER_LATE, Z)));
    /* the round-off of the misfits; the data's own error (data_rtol) is common to both records,
     * so it does not enter: the ratio decides */
    noise = NQ * UNIT_ROUNDOFF * fabs(window(d, g.L, NT + SRC_HELD, NT + SRC_HELD));
    if (f1 > DELAY_EVIDENCE * f0 && f1 > DELAY_EVIDENCE * noise) return 0;
    if (f0 > DELAY_EVIDENCE * f1 && f0 > DELAY_EVIDENCE * noise) return 1;
    return -1;
}

/* The resolution r_k of v_k^T (Z - G th) for the first count columns v_k of V: the round-off of
 * Z - G th projected with |v_k|, and the data's integration error along v_k and the residual's
 * combination w = [-th; e_(NT+s)] themselves (combination_error). */
static void resolutions(ModelInstance *m, const Decomposition *g, int s, const double Z[LINALG_MAX],
                        const double th[LINALG_MAX], int count, double res[LINALG_MAX]) {
    double bound[LINALG_MAX], w[NQ] = {0.0}, v[NQ] = {0.0};
    int j, l, k, n = g->n;
    for (j = 0; j < n; j++) {
        double gt = 0.0;
        for (l = 0; l < n; l++) gt += fabs(g->G[j][l]) * fabs(th[l]);
        bound[j] = n * UNIT_ROUNDOFF * (fabs(Z[j]) + gt);
        w[j] = -th[j];
    }
    w[NT + s] = 1.0;
    for (k = 0; k < count; k++) {
        res[k] = 0.0;
        for (j = 0; j < n; j++) {
            res[k] += fabs(g->V[j][k]) * bound[j];
            v[j] = g->V[j][k];
        }
        res[k] += combination_error(m, g->L, v, w);
    }
}

static double projection(const Decomposition *g, int k, const double x[LINALG_MAX]) {
    double p = 0.0;
    int j;
    for (j = 0; j < g->n; j++) p += g->V[j][k] * x[j];
    return p;
}

/* The relaxed law's trust in direction k: gamma (lambda_k w / r_k)^2, at most MAX_TRUST
 * (balsi.identify.update.relaxed_trust); w is the size of theta (|th|, or |Z| / |G| if larger). */
static double trust(double gamma, double lam, double width, double res) {
    double snr = res > 0.0 ? lam * width / res : INFINITY;
    return fmin(gamma * snr * snr, MAX_TRUST);
}

int update(ModelInstance *m, double t, bool *changed) {
    ModelData *d = &m->v.data;
    Decomposition g;
    double Z[LINALG_MAX], th[NT], thu[LINALG_MAX], mis[LINALG_MAX], res[LINALG_MAX], step[LINALG_MAX];
    double ratio = 0.0, nm = 0.0, nt = 0.0, nz = 0.0, width;
    int resolved[LINALG_MAX] = {0};
    int j, l, k, s, count, rank, relaxed = I(update_law) == 1;
    bool keep;
    decompose(m, t, &g);
    rank = g.used + g.deferred;
    I(last_deferred) = g.deferred;
    *changed = false;
    s = d->source = source_of(m, &g);
    I(torque_source_used) = s;
    if (I(host_delay) < 0 && s != SRC_APPLIED) I(loop_delay_steps) = s >= SRC_HELD_LATE ? 1 : 0;
    /* the exact law decides on the resolved directions, the relaxed one on every direction in
     * the rank (each weighed by its trust); the exact law pulls the deferred ones by their trust */
    count = relaxed ? rank : g.used;
    if (count == 0) return 0;
    misfit_of(d, &g, s, Z);
    for (j = 0; j < NT; j++) th[j] = RV(VR_THETA_HAT, j);
    for (j = 0; j < g.n; j++) thu[j] = th[d->unknown[j]];
    for (j = 0; j < g.n; j++) {
        mis[j] = Z[j];
        for (l = 0; l < g.n; l++) mis[j] -= g.G[j][l] * thu[l];
        nm += mis[j] * mis[j];
        nt += thu[j] * thu[j];
        nz += Z[j] * Z[j];
    }
    for (k = 0; k < g.used; k++) resolved[g.dir[k]] = 1;
    resolutions(m, &g, s, Z, thu, rank, res); /* the rank's directions come first in V */
    for (k = 0; k < rank; k++) {
        double seen = fabs(projection(&g, k, mis));
        if (!relaxed && !resolved[k]) continue;
        ratio = fmax(ratio, res[k] > 0.0 ? seen / res[k] : (seen > 0.0 ? INFINITY : 0.0));
    }
    /* within the resolution the event is no change: the relaxed law keeps th, the exact law
     * still takes its batch's fit (as UpdateSolver.solve); within data_tol it keeps th */
    keep = ratio <= DECISION_MARGIN;
    if (relaxed && keep) return count;
    if (!relaxed && R(data_tol) > 0.0 && sqrt(nm) <= R(data_tol) * (g.norm_g * sqrt(nt) + sqrt(nz))) return count;
    width = fmax(sqrt(nt), g.norm_g > 0.0 ? sqrt(nz) / g.norm_g : 0.0);
    for (k = 0; k < rank; k++) {
        double lam = g.lam[k], f;
        if (!relaxed && resolved[k]) {
            f = 1.0; /* the exact fit along a resolved direction */
        } else {
            double tk = trust(relaxed ? R(gamma) : DEFAULT_GAMMA, lam, width, res[k]);
            f = tk / (1.0 + tk);
        }
        step[k] = f * projection(&g, k, mis) / lam;
    }
    for (k = 0; k < rank; k++)
        for (j = 0; j < g.n; j++) thu[j] += g.V[j][k] * step[k];
    for (j = 0; j < g.n; j++) th[d->unknown[j]] = thu[j];
    for (j = 0; j < NT; j++) RV(VR_THETA_HAT, j) = th[j];
    *changed = !keep;
    return count;
}

double threshold_floor(ModelInstance *m, const double x[2 * ND]) {
    double rel = RESOLUTION_SAFETY * R(data_rtol) + UNIT_ROUNDOFF, atol = RESOLUTION_SAFETY * R(data_atol);
    double err[2 * ND];
    int i;
    for (i = 0; i < 2 * ND; i++) err[i] = rel * fabs(x[i]) + atol;
    return lyapunov(m, err);
}
