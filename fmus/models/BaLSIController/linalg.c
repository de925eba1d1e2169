/*
 * Small dense linear algebra for the BaLSI update: the eigen-decomposition of a
 * symmetric matrix by cyclic Jacobi rotations (n is the number of estimated parameters, a
 * few dozen at most, so O(n^3) sweeps are cheap
 * and the method is accurate to rounding for small eigenvalues relative to the largest).
 */
#include "linalg.h"

#include <math.h>

void symmetric_eigen(int n, double a[LINALG_MAX][LINALG_MAX], double lambda[LINALG_MAX],
                     double v[LINALG_MAX][LINALG_MAX]) {
    int i, j, p, q, sweep;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) v[i][j] = i == j ? 1.0 : 0.0;
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0.0, total = 0.0;
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) {
                total += a[i][j] * a[i][j];
                if (i != j) off += a[i][j] * a[i][j];
            }
        if (off <= 1e-30 * total || off == 0.0) break;
        for (p = 0; p < n - 1; p++)
            for (q = p + 1; q < n; q++) {
                double apq = a[p][q], theta, t, cs, sn;
                if (apq == 0.0) continue;
                theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                cs = 1.0 / sqrt(t * t + 1.0);
                sn = t * cs;
                for (i = 0; i < n; i++) { /* columns p, q */
                    double aip = a[i][p], aiq = a[i][q];
                    a[i][p] = cs * aip - sn * aiq;
                    a[i][q] = sn * aip + cs * aiq;
                }
                for (i = 0; i < n; i++) { /* rows p, q */
                    double api = a[p][i], aqi = a[q][i];
                    a[p][i] = cs * api - sn * aqi;
                    a[q][i] = sn * api + cs * aqi;
                }
                for (i = 0; i < n; i++) {
                    double vip = v[i][p], viq = v[i][q];
                    v[i][p] = cs * vip - sn * viq;
                    v[i][q] = sn * vip + cs * viq;
                }
            }
    }
    for (i = 0; i < n; i++) lambda[i] = a[i][i];
    /* sort by decreasing eigenvalue, with the eigenvectors (columns of v) */
    for (i = 0; i < n - 1; i++) {
        int best = i;
        for (j = i + 1; j < n; j++)
            if (lambda[j] > lambda[best]) best = j;
        if (best != i) {
            double tmp = lambda[i];
            lambda[i] = lambda[best];
            lambda[best] = tmp;
            for (j = 0; j < n; j++) {
                tmp = v[j][i];
                v[j][i] = v[j][best];
                v[j][best] = tmp;
            }
        }
    }
}
