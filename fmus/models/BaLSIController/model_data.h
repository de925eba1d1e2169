/*
 * Internal state of the BaLSI controller FMU (part of the FMU state: no pointers).
 * Moments are kept about a centre (c, d) moved to the running mean at every event,
 * as balsi.identify.RunningMoments does, so G and Z stay accurate on long windows.
 */
#ifndef BALSI_CONTROLLER_DATA_H
#define BALSI_CONTROLLER_DATA_H

#include <stdbool.h>

#define N_THETA 7 /* a1, a2, a3, a4, b1, b2c, b2s */
#define N_DOF 2

typedef struct {
    bool started;
    bool armed;              /* the trigger guard was < 0 since the last event */
    int n_unknown;
    int unknown[N_THETA];    /* indices of the estimated parameters */
    double t0;               /* start of the data window (first communication point) */
    double t_prev;           /* time of the previous sample */
    double tau_held[N_DOF];  /* own torque for the inputs at t_prev, before any event there */
    double tau_after[N_DOF]; /* own torque for the inputs at t_prev, after the event there */
    double tau_late[N_DOF];  /* tau_after of the sample before t_prev */
    double P[N_DOF];         /* integral of tau */
    double Icg[N_DOF][N_THETA];      /* integral of Y_CG */
    double x_prev[4];                /* q1, q2, qd1, qd2 at the previous sample */
    double x_prev2[4];               /* ... and at the sample before it */
    double t_prev2;                  /* time of x_prev2 */
    int n_samples;                   /* samples taken, up to 2 (x_prev2 valid at 2) */
    double phi_prev[N_DOF][N_THETA]; /* Phi at the previous sample (unknown columns) */
    double p_prev[N_DOF];            /* P minus the known part at the previous sample */
    double S1[N_DOF][N_THETA];       /* integral of (Phi - c) */
    double S2[N_THETA][N_THETA];     /* integral of (Phi - c)^T (Phi - c) */
    double R1[N_DOF];                /* integral of (P - d) */
    double R2[N_THETA];              /* integral of (Phi - c)^T (P - d) */
    double c[N_DOF][N_THETA];
    double d[N_DOF];
} ModelData;

#endif
