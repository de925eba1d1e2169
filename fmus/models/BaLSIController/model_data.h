/*
 * Internal state of the BaLSI controller FMU (part of the FMU state: no pointers).
 *
 * The sizes come from controller_layout.h, which the export generates with the variable
 * list (CTRL_N_DOF joints, CTRL_N_THETA base parameters). Moments are kept about a centre
 * moved to the running mean at every event, as balsi.identify.RunningMoments does, so G
 * and Z stay accurate on long windows.
 *
 * The moments are those of Psi = [Phi_u, P_1 .. P_K] (CTRL_N_DOF rows): the unknowns'
 * columns of Phi = Y_M - int Y_CG and, in K = N_SOURCES columns, the integral of the
 * applied torque under each hypothesis of what the plant held (minus the known
 * parameters' part). One window serves every hypothesis; the update picks the one the
 * data support (see source_of in model.c).
 */
#ifndef BALSI_CONTROLLER_DATA_H
#define BALSI_CONTROLLER_DATA_H

#include <stdbool.h>

#include "controller_layout.h"

#define ND CTRL_N_DOF
#define NT CTRL_N_THETA
/* The torque hypotheses: the input tau_applied, then the FMU's own output held at the
 * sample before (read before / after the event there), then one step later again. */
enum { SRC_APPLIED = 0, SRC_HELD = 1, SRC_AFTER = 2, SRC_HELD_LATE = 3, SRC_AFTER_LATE = 4, N_SOURCES = 5 };
#define NQ (NT + N_SOURCES)

typedef struct {
    bool started;
    bool windowed;           /* the data window has started (at the second sample) */
    bool armed;              /* the trigger guard was < 0 since the last event */
    bool delay_found;        /* the data have decided the host's loop delay (host_delay = -1) */
    int delay_vote, delay_votes; /* the delay the last samples' data favour, and for how many samples */
    int n_unknown;
    int unknown[NT];         /* indices of the estimated parameters */
    int source;              /* the hypothesis in use (an SRC_* value) */
    double t0;               /* start of the data window (the second communication point) */
    double t_prev, t_prev2;  /* times of the previous two samples */
    int n_samples;           /* samples taken, up to 2 (x_prev2 valid at 2) */
    double x_prev[2 * ND];   /* q, qd at the previous sample */
    double x_prev2[2 * ND];  /* ... and at the sample before it */
    /* the FMU's own torque for the inputs of the previous sample, before and after its event,
     * and the same one sample earlier */
    double tau_held[ND], tau_after[ND], tau_held_late[ND], tau_after_late[ND];
    double P[N_SOURCES][ND]; /* integral of the applied torque, per hypothesis */
    double Icg[ND][NT];      /* integral of Y_CG */
    double psi_prev[ND][NQ]; /* Psi at the previous sample */
    double S1[ND][NQ];       /* integral of (Psi - c) */
    double S2[NQ][NQ];       /* integral of (Psi - c)^T (Psi - c) */
    double c[ND][NQ];        /* the centre */
} ModelData;

#endif
