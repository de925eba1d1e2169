/*
 * The parts of the controller FMU shared between its files: model.c (the law, the FMU
 * interface), moments.c (the identifier's data), update.c (the update law), step.c
 * (doStep: sampling, the torque hypotheses, the events) and reference.c (the reference).
 */
#ifndef BALSI_CONTROLLER_H
#define BALSI_CONTROLLER_H

#include "model.h"

/* Entry i of the group of variables whose first value reference is first (a VR_* macro). */
#define RV(first, i) (m->v.r[(unsigned)(first) + (unsigned)(i)])
#define BV(first, i) (m->v.b[(unsigned)(first) + (unsigned)(i)])

/* RESOLUTION_SAFETY, DECISION_MARGIN, MAX_TRUST and DEFAULT_GAMMA come with the sizes in
 * controller_layout.h, written by the export from balsi.identify. */
/* Unit round-off of IEEE double precision. */
#define UNIT_ROUNDOFF 1.1102230246251565e-16

void sample(ModelInstance *m, double x[2 * ND]);
void errors(ModelInstance *m, double e[2 * ND]);
double lyapunov(ModelInstance *m, const double e[2 * ND]);
double margin(ModelInstance *m, const double e[2 * ND]);
void regressors_at(const double x[2 * ND], double ym[ND][NT], double ycg[ND][NT]);
void ycg_integral(const double xa[2 * ND], const double xb[2 * ND], double dt, double out[ND][NT]);

/* reference.c: the reference at t (q_des, qd_des, qdd_des) from the inputs or the generator */
double sample_time(ModelInstance *m);
bool reference_generated(ModelInstance *m);
void reference_at(ModelInstance *m, double t, double ref[3 * ND]);
void reference_outputs(ModelInstance *m);
const char *reference_check(ModelInstance *m); /* NULL, or what is wrong with the generator's parameters */

/* moments.c */
void reduced_sample(ModelInstance *m, double ym[ND][NT], double psi[ND][NQ]);
void accumulate(ModelData *d, double dt, double psi_a[ND][NQ], double psi_b[ND][NQ]);
void recentre(ModelData *d, double length);

/* update.c: apply the update law at t; returns the number of directions used. */
int update(ModelInstance *m, double t, bool *changed);
/* the host's loop delay (0 or 1 step) the window's data decide so far, -1 while they do not */
int delay_from_data(ModelInstance *m, double t);
/* the lowest threshold worth holding: V at an error of the signals' resolution */
double threshold_floor(ModelInstance *m, const double x[2 * ND]);

#endif
