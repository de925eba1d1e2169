#ifndef BALSI_LINALG_H
#define BALSI_LINALG_H

#include "controller_layout.h"

#define LINALG_MAX CTRL_N_THETA

/* Eigenvalues (decreasing) and eigenvectors (columns of v) of the symmetric n x n
 * matrix a; a is overwritten. */
void symmetric_eigen(int n, double a[LINALG_MAX][LINALG_MAX], double lambda[LINALG_MAX],
                     double v[LINALG_MAX][LINALG_MAX]);

#endif
