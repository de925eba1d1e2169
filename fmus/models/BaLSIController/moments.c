/*
 * The identifier's data: Psi = [Phi_u, P_1 .. P_K] at a sample, and its running moments
 * (balsi.identify.RunningMoments), integrated by the trapezoidal rule over the samples.
 */
#include "balsi_model.h"
#include "balsi_control_equations.h"
#include "controller.h"

#include <string.h>

/* balsi_control_equations.h was written for NQ moment columns (an enum: no #if) */
typedef char balsi_moment_columns_check[(BALSI_CONTROL_NQ == NQ) ? 1 : -1];

/* Psi at the current sample from Y_M there and the integrals so far; the known
 * parameters' part of Phi moves to the torque columns. Columns n_unknown .. NT-1 stay 0. */
void reduced_sample(ModelInstance *m, double ym[ND][NT], double psi[ND][NQ]) {
    ModelData *d = &m->v.data;
    bool known[NT];
    int i, j, s;
    for (j = 0; j < NT; j++) known[j] = true;
    for (j = 0; j < d->n_unknown; j++) known[d->unknown[j]] = false;
    memset(psi, 0, sizeof(double) * ND * NQ);
    for (i = 0; i < ND; i++) {
        double known_part = 0.0;
        for (j = 0; j < NT; j++)
            if (known[j]) known_part += (ym[i][j] - d->Icg[i][j]) * RV(VR_THETA_HAT, j);
        for (j = 0; j < d->n_unknown; j++) psi[i][j] = ym[i][d->unknown[j]] - d->Icg[i][d->unknown[j]];
        for (s = 0; s < N_SOURCES; s++) psi[i][NT + s] = d->P[s][i] - known_part;
    }
}

/* Add the trapezoidal integral over an interval of length dt of the centred moments; the
 * Gram matrix of the deviation is balsi.identify.moment_equations.moment_gram. */
void accumulate(ModelData *d, double dt, double psi_a[ND][NQ], double psi_b[ND][NQ]) {
    int i, j, l, k, end;
    for (end = 0; end < 2; end++) {
        double(*psi)[NQ] = end == 0 ? psi_a : psi_b;
        double w = 0.5 * dt, dev[ND][NQ], gram[NQ * (NQ + 1) / 2];
        for (i = 0; i < ND; i++)
            for (j = 0; j < NQ; j++) {
                dev[i][j] = psi[i][j] - d->c[i][j];
                d->S1[i][j] += w * dev[i][j];
            }
        balsi_moment_gram(&dev[0][0], gram);
        for (j = 0, k = 0; j < NQ; j++)
            for (l = j; l < NQ; l++, k++) {
                d->S2[j][l] += w * gram[k];
                if (l != j) d->S2[l][j] = d->S2[j][l];
            }
    }
}

/* Move the centre to the running mean; the window's G and Z are unchanged
 * (balsi.identify.RunningMoments.recentre). */
void recentre(ModelData *d, double length) {
    double mean[ND][NQ];
    int i, j, l;
    if (!(length > 0.0)) return;
    for (i = 0; i < ND; i++)
        for (j = 0; j < NQ; j++) mean[i][j] = d->S1[i][j] / length;
    for (j = 0; j < NQ; j++)
        for (l = 0; l < NQ; l++) {
            double s = 0.0;
            for (i = 0; i < ND; i++) s += d->S1[i][j] * mean[i][l];
            d->S2[j][l] -= s;
        }
    for (i = 0; i < ND; i++)
        for (j = 0; j < NQ; j++) {
            d->c[i][j] += mean[i][j];
            d->S1[i][j] = 0.0;
        }
}
