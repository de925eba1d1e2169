/*
 * doStep of the controller FMU: take the sample, integrate the data over the step that
 * ended at it under every torque hypothesis, check the events and apply them, and
 * record the torque the FMU gives for this sample (before and after its event).
 */
#include "controller.h"

#include <math.h>
#include <string.h>

/* Consecutive samples whose data must favour the same loop delay before it counts as found:
 * a misfit near its noise can swing for a sample or two (seen at h = 1e-4). */
#define DELAY_SAMPLES 5

/* Apply one identifier event at t (kind 1: trigger, 2: period) at the sample x with error e. */
static void identifier_event(ModelInstance *m, double t, int kind, const double x[2 * ND], const double e[2 * ND]) {
    ModelData *d = &m->v.data;
    bool changed;
    int rank = update(m, t, &changed);
    R(threshold) = fmax(lyapunov(m, e) + margin(m, e), threshold_floor(m, x));
    R(last_update_time) = t;
    I(last_rank) = rank;
    I(last_kind) = kind;
    I(n_updates) += 1;
    recentre(d, t - d->t0);
    d->armed = lyapunov(m, e) - R(threshold) < 0.0;
    mi_log(m, StatusOK, "logEvents", "%s update at t = %.17g, %d directions used, %d deferred, %s, torque source %d",
           kind == 1 ? "trigger" : "period", t, rank, (int)I(last_deferred), changed ? "changed" : "no measurable change",
           (int)I(torque_source_used));
}

/* The torque over the step that ended now under each hypothesis (model_data.h). */
static Status candidates(ModelInstance *m, double t, double applied[N_SOURCES][ND]) {
    ModelData *d = &m->v.data;
    int i, s;
    for (i = 0; i < ND; i++) {
        applied[SRC_APPLIED][i] = RV(VR_TAU_APPLIED, i);
        applied[SRC_HELD][i] = d->tau_held[i];
        applied[SRC_AFTER][i] = d->tau_after[i];
        applied[SRC_HELD_LATE][i] = d->tau_held_late[i];
        applied[SRC_AFTER_LATE][i] = d->tau_after_late[i];
    }
    for (s = 0; s < N_SOURCES; s++)
        for (i = 0; i < ND; i++)
            if (!isfinite(applied[s][i])) {
                mi_log(m, StatusError, "logStatusError", "doStep at t = %.17g: tau_applied is not finite", t);
                return StatusError;
            }
    return StatusOK;
}

/* With tau_applied connected, which of its past outputs the plant held: the host's loop delay. */
static void delay_from_applied(ModelInstance *m, double applied[N_SOURCES][ND]) {
    double miss_now = 0.0, miss_late = 0.0;
    int i;
    bool connected = true;
    for (i = 0; i < ND; i++) connected = connected && mi_input_connected(m, VR_TAU_APPLIED + (unsigned)i);
    if (!connected || I(host_delay) >= 0) return;
    for (i = 0; i < ND; i++) {
        miss_now = fmax(miss_now, fabs(applied[SRC_APPLIED][i] - applied[SRC_AFTER][i]));
        miss_late = fmax(miss_late, fabs(applied[SRC_APPLIED][i] - applied[SRC_AFTER_LATE][i]));
    }
    if (miss_late < miss_now) I(loop_delay_steps) = 1;
    else if (miss_now < miss_late) I(loop_delay_steps) = 0;
}

/* Without tau_applied and not told (host_delay = -1), the host's loop delay from the samples:
 * from the second sample of the window on, until the data decide (delay_from_data), which
 * of the FMU's own torque records, held at once or one step later, explains the motion. The
 * hold compensation uses it from the next output on, so a Jacobi host's first trigger is not
 * late by the lag of an uncompensated step. */
static void delay_from_samples(ModelInstance *m, double t) {
    ModelData *d = &m->v.data;
    int i, found;
    if (d->delay_found || I(host_delay) >= 0 || I(torque_source) >= 0) return;
    for (i = 0; i < ND; i++)
        if (mi_input_connected(m, VR_TAU_APPLIED + (unsigned)i)) return;
    found = delay_from_data(m, t);
    if (found < 0 || found != d->delay_vote) {
        d->delay_vote = found;
        d->delay_votes = found < 0 ? 0 : 1;
        return;
    }
    if (++d->delay_votes < DELAY_SAMPLES) return;
    d->delay_found = true;
    I(loop_delay_steps) = found;
    d->source = found == 1 ? SRC_AFTER_LATE : SRC_AFTER;
    I(torque_source_used) = d->source;
    mi_log(m, StatusOK, "logEvents", "t = %.17g: the samples show a host loop delay of %d step%s", t, found,
           found == 1 ? "" : "s");
}

/* Integrate the data over [t_prev, t] and check the events at the sample x. */
static Status advance(ModelInstance *m, double t, double h, const double x[2 * ND], double ym[ND][NT],
                      const double e[2 * ND], double psi[ND][NQ]) {
    ModelData *d = &m->v.data;
    double dt = t - d->t_prev, guard, applied[N_SOURCES][ND], icg[ND][NT];
    bool trigger = false, period = false;
    int i, j, s;
    if (candidates(m, t, applied) != StatusOK) return StatusError;
    delay_from_applied(m, applied);
    ycg_integral(d->x_prev, x, dt, icg);
    for (i = 0; i < ND; i++) {
        for (s = 0; s < N_SOURCES; s++) d->P[s][i] += dt * applied[s][i];
        for (j = 0; j < NT; j++) d->Icg[i][j] += icg[i][j];
    }
    reduced_sample(m, ym, psi);
    accumulate(d, dt, d->psi_prev, psi);
    delay_from_samples(m, t);
    guard = lyapunov(m, e) - R(threshold);
    if (B(trigger_enabled)) {
        if (d->armed && guard >= 0.0) trigger = true;
        else if (!d->armed && guard < 0.0) d->armed = true;
    }
    if (B(period_enabled) && t + 1e-6 * h >= R(last_update_time) + R(T)) period = true;
    if (trigger || period) identifier_event(m, t, trigger ? 1 : 2, x, e);
    return StatusOK;
}

Status model_do_step(ModelInstance *m, double h) {
    ModelData *d = &m->v.data;
    double t = m->v.time, x[2 * ND], ym[ND][NT], ycg[ND][NT], psi[ND][NQ], e[2 * ND], tau_now[ND];
    int i;
    memset(psi, 0, sizeof(psi));
    mi_evaluate(m);
    for (i = 0; i < ND; i++) tau_now[i] = RV(VR_TAU, i); /* for these inputs, before any event at t */
    if (!isfinite(R(V)))
        return mi_log(m, StatusError, "logStatusError", "doStep at t = %.17g: the inputs are not finite", t),
               StatusError;
    for (i = 0; i < ND; i++)
        if (!isfinite(tau_now[i]))
            return mi_log(m, StatusError, "logStatusError", "doStep at t = %.17g: the torque is not finite", t),
                   StatusError;
    sample(m, x);
    regressors_at(x, ym, ycg);
    errors(m, e);
    if (!d->started) {
        d->started = true;
        R(threshold) = fmax(lyapunov(m, e) + margin(m, e), threshold_floor(m, x));
        R(last_update_time) = t;
        d->armed = lyapunov(m, e) - R(threshold) < 0.0;
        memcpy(d->tau_held, tau_now, sizeof(tau_now));
        memcpy(d->tau_after, tau_now, sizeof(tau_now));
    } else if (!d->windowed) {
        /* The data window starts at the second sample: what the plant held over the first step
         * depends on whether the host passed the initial outputs on before stepping (some do
         * not, the plant then holds its start value), while from here on every hypothesis of
         * model_data.h is a record of this FMU's own outputs. */
        d->windowed = true;
        d->t0 = t;
        reduced_sample(m, ym, psi);
    } else if (advance(m, t, h, x, ym, e, psi) != StatusOK) {
        return StatusError;
    }
    memcpy(d->psi_prev, psi, sizeof(psi));
    memcpy(d->x_prev2, d->x_prev, sizeof(x));
    d->t_prev2 = d->t_prev;
    memcpy(d->x_prev, x, sizeof(x));
    d->t_prev = t;
    if (d->n_samples < 2) d->n_samples += 1; /* only 0, 1 or "2 or more" matter */
    memcpy(d->tau_held_late, d->tau_held, sizeof(tau_now));
    memcpy(d->tau_after_late, d->tau_after, sizeof(tau_now));
    memcpy(d->tau_held, tau_now, sizeof(tau_now));
    m->v.dirty = true; /* the torque a host reads after this step, before it sets new inputs */
    mi_evaluate(m);
    for (i = 0; i < ND; i++) d->tau_after[i] = RV(VR_TAU, i);
    m->v.dirty = true;
    return StatusOK;
}
