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
#include "balsi_model.h"
#include "balsi_control_equations.h"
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

/* The generator's formulas are balsi_set_point, balsi_sinusoid and balsi_minimum_jerk of
 * balsi_control_equations.h (balsi.control.reference_equations, what the Python and compiled
 * paths run); here only which one the parameters choose and where its arguments live. */
static void generate(ModelInstance *m, double t, double ref[3 * ND]) {
    if (I(reference_kind) == 2)
        balsi_minimum_jerk(&t, &RV(VR_REF_Q_START, 0), &RV(VR_REF_Q_END, 0), &R(ref_duration), &R(ref_t_start), ref);
    else if (I(reference_kind) == 1)
        balsi_sinusoid(&t, &RV(VR_REF_AMPLITUDE, 0), &RV(VR_REF_FREQUENCY, 0), &RV(VR_REF_PHASE, 0),
                       &RV(VR_REF_OFFSET, 0), ref);
    else
        balsi_set_point(&RV(VR_REF_OFFSET, 0), ref);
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
