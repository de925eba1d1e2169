/*
 * The reference the law and V use: the inputs q_des, qd_des, qdd_des (reference_source 0),
 * or the FMU's own generator of the scenario's reference (reference_source 1), so that a
 * host with only the plant and the controller runs a moving reference. The generator's
 * kinds are those of balsi.control.references (checked against its blocks to 1e-12):
 *   0 the set-point ref_offset;
 *   1 the sinusoid ref_offset + ref_amplitude sin(ref_frequency t + ref_phase);
 *   2 the minimum-jerk move ref_q_start -> ref_q_end over [ref_t_start, ref_t_start + ref_duration].
 * The generator's clock is the FMU's: a sample taken at doStep(t_k) is at t_k.
 */
#include "controller.h"

#include <math.h>
#include <string.h>

/* The time of the sample the law reads: the FMU's time while the inputs are fresh (set since
 * the last doStep), the last sample's once doStep has taken them (the FMU is then at t + h).
 * Fresh inputs equal to the last sample bit for bit read as that sample: the state has not
 * moved, nor has the law's point. */
double sample_time(ModelInstance *m) {
    ModelData *d = &m->v.data;
    double x[2 * ND];
    sample(m, x);
    if (d->n_samples >= 1 && memcmp(x, d->x_prev, sizeof(x)) == 0) return d->t_prev;
    return m->v.time;
}

static void generate(ModelInstance *m, double t, double ref[3 * ND]) {
    int i;
    if (I(reference_kind) == 2) {
        double T = R(ref_duration), s = fmin(fmax((t - R(ref_t_start)) / T, 0.0), 1.0);
        double pos = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s), vel = 30.0 * s * s * (1.0 - s) * (1.0 - s) / T;
        double acc = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T);
        for (i = 0; i < ND; i++) {
            double q0 = RV(VR_REF_Q_START, i), dq = RV(VR_REF_Q_END, i) - q0;
            ref[i] = q0 + dq * pos;
            ref[ND + i] = dq * vel;
            ref[2 * ND + i] = dq * acc;
        }
        return;
    }
    for (i = 0; i < ND; i++) {
        double a = I(reference_kind) == 1 ? RV(VR_REF_AMPLITUDE, i) : 0.0, w = RV(VR_REF_FREQUENCY, i);
        double arg = w * t + RV(VR_REF_PHASE, i), sn = sin(arg);
        ref[i] = RV(VR_REF_OFFSET, i) + a * sn;
        ref[ND + i] = a * w * cos(arg);
        ref[2 * ND + i] = -a * w * w * sn;
    }
}

bool reference_generated(ModelInstance *m) { return I(reference_source) == 1; }

void reference_at(ModelInstance *m, double t, double ref[3 * ND]) {
    int i;
    if (reference_generated(m)) {
        generate(m, t, ref);
        return;
    }
    for (i = 0; i < ND; i++) {
        ref[i] = RV(VR_Q_DES, i);
        ref[ND + i] = RV(VR_QD_DES, i);
        ref[2 * ND + i] = RV(VR_QDD_DES, i);
    }
}

void reference_outputs(ModelInstance *m) {
    double ref[3 * ND];
    int i;
    reference_at(m, sample_time(m), ref);
    for (i = 0; i < ND; i++) {
        RV(VR_Q_REF, i) = ref[i];
        RV(VR_QD_REF, i) = ref[ND + i];
        RV(VR_QDD_REF, i) = ref[2 * ND + i];
    }
}

const char *reference_check(ModelInstance *m) {
    int i;
    if (I(reference_kind) < -1 || I(reference_kind) > 2)
        return "reference_kind must be -1 (none), 0 (set-point), 1 (sinusoid) or 2 (minimum-jerk move)";
    if (I(reference_source) != 0 && I(reference_source) != 1)
        return "reference_source must be 0 (the inputs) or 1 (the generator)";
    if (I(reference_source) == 1 && I(reference_kind) < 0)
        return "reference_source = 1 needs a generator: this export's reference has none (reference_kind = -1)";
    if (I(reference_kind) == 2 && !(R(ref_duration) > 0.0 && isfinite(R(ref_duration))))
        return "ref_duration must be positive and finite";
    if (!isfinite(R(ref_t_start))) return "ref_t_start must be finite";
    for (i = 0; i < ND; i++)
        if (!isfinite(RV(VR_REF_AMPLITUDE, i)) || !isfinite(RV(VR_REF_FREQUENCY, i)) ||
            !isfinite(RV(VR_REF_PHASE, i)) || !isfinite(RV(VR_REF_OFFSET, i)) || !isfinite(RV(VR_REF_Q_START, i)) ||
            !isfinite(RV(VR_REF_Q_END, i)))
            return "the ref_* parameters must be finite";
    return NULL;
}
