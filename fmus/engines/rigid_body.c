/*
 * The rigid-body engine of rigid_body.h: the numba kernels of
 * balsi.models.rigid_body_kernels in C, reading the same constant vector c.
 *
 * Layout of c (see pack_constants): header [n, p, nnz, g (3)]; per joint [parent (-1 the
 * base), kind (0 revolute, 1 prismatic), axis (3), rotation (9, row-major), translation (3)];
 * then S in compressed-row form: row pointers (10 n + 1), nnz column indices, nnz values.
 * A body's standard parameters are pi = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz].
 * Last, the joint terms' tail: v_c (the Coulomb terms' s(v) = tanh(v / v_c)), nnz_J, then S_J
 * in compressed-row form (row pointers (3 n + 1), nnz_J column indices, nnz_J values): row
 * 3 i + t of S_J theta is joint i's armature (t = 0), viscous (1) or Coulomb (2) coefficient.
 *
 * The workspace holds one row of RB_WORK_PER_JOINT doubles per joint, columns as the
 * kernels' J: placement in the parent (R, P), in the base (R0, P0), body velocity V and
 * acceleration A, the joint axis in the base frame S0, an auxiliary 6-vector, and ten body
 * parameters.
 */
#include "rigid_body.h"

#include <math.h>

#define HEADER 6
#define JOINT 17
#define PRISMATIC 1

#define C_R 0
#define C_P 9
#define C_R0 12
#define C_P0 21
#define C_V 24
#define C_A 30
#define C_S0 36
#define C_AUX 42
#define C_PI 48

#define ROW(work, i) ((work) + (size_t)(i) * RB_WORK_PER_JOINT)

int rb_n_dof(const double *c) { return (int)c[0]; }

int rb_n_params(const double *c) { return (int)c[1]; }

size_t rb_work_size(const double *c) { return (size_t)rb_n_dof(c) * RB_WORK_PER_JOINT; }

/* ---- spatial algebra (outputs may not alias inputs unless said) -------------------- */

static void cross3(const double *a, const double *b, double *out) {
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    out[0] = x;
    out[1] = y;
    out[2] = z;
}

/* R x (R row-major 3x3) */
static void rot(const double *R, const double *x, double *out) {
    double a = R[0] * x[0] + R[1] * x[1] + R[2] * x[2];
    double b = R[3] * x[0] + R[4] * x[1] + R[5] * x[2];
    double d = R[6] * x[0] + R[7] * x[1] + R[8] * x[2];
    out[0] = a;
    out[1] = b;
    out[2] = d;
}

/* R^T x */
static void rot_t(const double *R, const double *x, double *out) {
    double a = R[0] * x[0] + R[3] * x[1] + R[6] * x[2];
    double b = R[1] * x[0] + R[4] * x[1] + R[7] * x[2];
    double d = R[2] * x[0] + R[5] * x[1] + R[8] * x[2];
    out[0] = a;
    out[1] = b;
    out[2] = d;
}

static void matmul3(const double *A, const double *B, double *out) {
    int r, k;
    for (r = 0; r < 3; r++)
        for (k = 0; k < 3; k++)
            out[3 * r + k] = A[3 * r] * B[k] + A[3 * r + 1] * B[3 + k] + A[3 * r + 2] * B[6 + k];
}

static void add6(const double *a, const double *b, double *out) {
    int k;
    for (k = 0; k < 6; k++) out[k] = a[k] + b[k];
}

static void scale6(double s, const double *a, double *out) {
    int k;
    for (k = 0; k < 6; k++) out[k] = s * a[k];
}

static double dot6(const double *a, const double *b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5];
}

static void copy(const double *a, double *out, int n) {
    int k;
    for (k = 0; k < n; k++) out[k] = a[k];
}

/* v x w for motions: [w_ang x ... ] = [v_ang x w_lin + v_lin x w_ang, v_ang x w_ang] */
static void motion_cross(const double *v, const double *w, double *out) {
    double a[3], b[3], e[3];
    cross3(v + 3, w, a);
    cross3(v, w + 3, b);
    cross3(v + 3, w + 3, e);
    out[0] = a[0] + b[0];
    out[1] = a[1] + b[1];
    out[2] = a[2] + b[2];
    out[3] = e[0];
    out[4] = e[1];
    out[5] = e[2];
}

/* v x* f: [v_ang x f_lin, v_lin x f_lin + v_ang x f_ang] */
static void force_cross(const double *v, const double *f, double *out) {
    double a[3], b[3], e[3];
    cross3(v + 3, f, a);
    cross3(v, f, b);
    cross3(v + 3, f + 3, e);
    out[0] = a[0];
    out[1] = a[1];
    out[2] = a[2];
    out[3] = b[0] + e[0];
    out[4] = b[1] + e[1];
    out[5] = b[2] + e[2];
}

/* a parent-frame motion in the child's frame (child at R, p in the parent) */
static void motion_to_child(const double *R, const double *p, const double *v, double *out) {
    double a[3], s[3], lin[3], ang[3];
    cross3(v + 3, p, a);
    s[0] = v[0] + a[0];
    s[1] = v[1] + a[1];
    s[2] = v[2] + a[2];
    rot_t(R, s, lin);
    rot_t(R, v + 3, ang);
    copy(lin, out, 3);
    copy(ang, out + 3, 3);
}

/* a child-frame motion in the parent's frame: [R v_lin + p x R w, R w] */
static void motion_to_parent(const double *R, const double *p, const double *v, double *out) {
    double ang[3], lin[3], a[3];
    rot(R, v + 3, ang);
    rot(R, v, lin);
    cross3(p, ang, a);
    out[0] = lin[0] + a[0];
    out[1] = lin[1] + a[1];
    out[2] = lin[2] + a[2];
    copy(ang, out + 3, 3);
}

/* a child-frame force in the parent's frame: [R f_lin, R f_ang + p x R f_lin] */
static void force_to_parent(const double *R, const double *p, const double *f, double *out) {
    double lin[3], ang[3], a[3];
    rot(R, f, lin);
    rot(R, f + 3, ang);
    cross3(p, lin, a);
    copy(lin, out, 3);
    out[3] = ang[0] + a[0];
    out[4] = ang[1] + a[1];
    out[5] = ang[2] + a[2];
}

/* I(pi) v: [m v_lin + w x h, h x v_lin + Ibar w] (linear in pi, physical or not) */
static void inertia_times(const double *pi, const double *v, double *out) {
    double a[3], b[3];
    const double *h = pi + 1, *w = v + 3;
    cross3(w, h, a);
    cross3(h, v, b);
    out[0] = pi[0] * v[0] + a[0];
    out[1] = pi[0] * v[1] + a[1];
    out[2] = pi[0] * v[2] + a[2];
    out[3] = b[0] + pi[4] * w[0] + pi[5] * w[1] + pi[7] * w[2];
    out[4] = b[1] + pi[5] * w[0] + pi[6] * w[1] + pi[8] * w[2];
    out[5] = b[2] + pi[7] * w[0] + pi[8] * w[1] + pi[9] * w[2];
}

/* F (6 x 10, row-major) with I(pi) v = F pi: pinocchio's bodyRegressor(0, v) */
static void momentum_regressor_body(const double *v, double F[60]) {
    int k;
    double vx = v[0], vy = v[1], vz = v[2], wx = v[3], wy = v[4], wz = v[5];
    for (k = 0; k < 60; k++) F[k] = 0.0;
#define F_(r, col) F[10 * (r) + (col)]
    F_(0, 0) = vx;
    F_(1, 0) = vy;
    F_(2, 0) = vz; /* m */
    /* h: linear w x e_k, angular e_k x v_lin */
    F_(1, 1) = wz;
    F_(2, 1) = -wy;
    F_(4, 1) = -vz;
    F_(5, 1) = vy;
    F_(0, 2) = -wz;
    F_(2, 2) = wx;
    F_(3, 2) = vz;
    F_(5, 2) = -vx;
    F_(0, 3) = wy;
    F_(1, 3) = -wx;
    F_(3, 3) = -vy;
    F_(4, 3) = vx;
    /* Ibar w, Ibar = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] */
    F_(3, 4) = wx;
    F_(3, 5) = wy;
    F_(4, 5) = wx;
    F_(4, 6) = wy;
    F_(3, 7) = wz;
    F_(5, 7) = wx;
    F_(4, 8) = wz;
    F_(5, 8) = wy;
    F_(5, 9) = wz;
#undef F_
}

static void column(const double F[60], int col, double out[6]) {
    int r;
    for (r = 0; r < 6; r++) out[r] = F[10 * r + col];
}

static void put_column(double F[60], int col, const double v[6]) {
    int r;
    for (r = 0; r < 6; r++) F[10 * r + col] = v[r];
}

/* Ten body parameters moved from the child's frame to the parent's (the kernels' _params_to_parent). */
static void params_to_parent(const double *R, const double *p, const double *pi, double *out) {
    double m = pi[0], rh[3], t[9], pp, d;
    double ixx = pi[4], ixy = pi[5], iyy = pi[6], ixz = pi[7], iyz = pi[8], izz = pi[9];
    int r;
    rot(R, pi + 1, rh);
    for (r = 0; r < 3; r++) { /* T = R Ibar */
        t[3 * r] = R[3 * r] * ixx + R[3 * r + 1] * ixy + R[3 * r + 2] * ixz;
        t[3 * r + 1] = R[3 * r] * ixy + R[3 * r + 1] * iyy + R[3 * r + 2] * iyz;
        t[3 * r + 2] = R[3 * r] * ixz + R[3 * r + 1] * iyz + R[3 * r + 2] * izz;
    }
    pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    d = m * pp + 2.0 * (p[0] * rh[0] + p[1] * rh[1] + p[2] * rh[2]);
    out[0] = m;
    out[1] = rh[0] + m * p[0];
    out[2] = rh[1] + m * p[1];
    out[3] = rh[2] + m * p[2];
    out[4] = t[0] * R[0] + t[1] * R[1] + t[2] * R[2] + d - m * p[0] * p[0] - 2.0 * rh[0] * p[0];
    out[5] = t[0] * R[3] + t[1] * R[4] + t[2] * R[5] - m * p[0] * p[1] - rh[0] * p[1] - p[0] * rh[1];
    out[6] = t[3] * R[3] + t[4] * R[4] + t[5] * R[5] + d - m * p[1] * p[1] - 2.0 * rh[1] * p[1];
    out[7] = t[0] * R[6] + t[1] * R[7] + t[2] * R[8] - m * p[0] * p[2] - rh[0] * p[2] - p[0] * rh[2];
    out[8] = t[3] * R[6] + t[4] * R[7] + t[5] * R[8] - m * p[1] * p[2] - rh[1] * p[2] - p[1] * rh[2];
    out[9] = t[6] * R[6] + t[7] * R[7] + t[8] * R[8] + d - m * p[2] * p[2] - 2.0 * rh[2] * p[2];
}

/* ---- kinematics ------------------------------------------------------------------- */

static int parent_of(const double *c, int i) { return (int)c[HEADER + JOINT * i]; }

/* joint i's motion subspace in its own frame: [u, 0] (prismatic) or [0, u] */
static void subspace(const double *c, int i, double S[6]) {
    const double *rec = c + HEADER + JOINT * i;
    int k;
    for (k = 0; k < 6; k++) S[k] = 0.0;
    if ((int)rec[1] == PRISMATIC)
        copy(rec + 2, S, 3);
    else
        copy(rec + 2, S + 3, 3);
}

/* joint frames in their parents' frames (placement times joint motion) and in the base frame */
static void placements(const double *q, const double *c, double *work) {
    int n = rb_n_dof(c), i;
    for (i = 0; i < n; i++) {
        const double *rec = c + HEADER + JOINT * i, *u = rec + 2, *P = rec + 5, *t = rec + 14;
        double *J = ROW(work, i), d[3];
        int parent = (int)rec[0];
        if ((int)rec[1] == PRISMATIC) {
            copy(P, J + C_R, 9);
            rot(P, u, d);
            J[C_P] = t[0] + q[i] * d[0];
            J[C_P + 1] = t[1] + q[i] * d[1];
            J[C_P + 2] = t[2] + q[i] * d[2];
        } else { /* Rodrigues: cos 1 + sin [u]x + (1 - cos) u u^T */
            double sn = sin(q[i]), co = cos(q[i]), k = 1.0 - co, ux = u[0], uy = u[1], uz = u[2], r[9];
            r[0] = co + k * ux * ux;
            r[1] = k * ux * uy - sn * uz;
            r[2] = k * ux * uz + sn * uy;
            r[3] = k * uy * ux + sn * uz;
            r[4] = co + k * uy * uy;
            r[5] = k * uy * uz - sn * ux;
            r[6] = k * uz * ux - sn * uy;
            r[7] = k * uz * uy + sn * ux;
            r[8] = co + k * uz * uz;
            matmul3(P, r, J + C_R);
            copy(t, J + C_P, 3);
        }
        if (parent < 0) {
            copy(J + C_R, J + C_R0, 9);
            copy(J + C_P, J + C_P0, 3);
        } else {
            const double *Jp = ROW(work, parent);
            rot(Jp + C_R0, J + C_P, d);
            matmul3(Jp + C_R0, J + C_R, J + C_R0);
            J[C_P0] = Jp[C_P0] + d[0];
            J[C_P0 + 1] = Jp[C_P0 + 1] + d[1];
            J[C_P0 + 2] = Jp[C_P0 + 2] + d[2];
        }
    }
}

/* Placements, body velocities V, accelerations A (-g at the base; V x S qd only with_bias;
 * S qdd only with_a) and the joint axes S in the base frame (the kernels' _forward). */
static void forward_pass(const double *q, const double *v, const double *a, const double *c, double *work,
                         int with_bias, int with_a) {
    int n = rb_n_dof(c), i;
    const double base_acc[6] = {-c[3], -c[4], -c[5], 0.0, 0.0, 0.0};
    placements(q, c, work);
    for (i = 0; i < n; i++) {
        double *J = ROW(work, i), S[6], vs[6], V[6], A[6], t[6];
        int parent = parent_of(c, i);
        subspace(c, i, S);
        scale6(v[i], S, vs);
        if (parent < 0) {
            copy(vs, V, 6);
            motion_to_child(J + C_R, J + C_P, base_acc, A);
        } else {
            motion_to_child(J + C_R, J + C_P, ROW(work, parent) + C_V, t);
            add6(t, vs, V);
            motion_to_child(J + C_R, J + C_P, ROW(work, parent) + C_A, A);
        }
        if (with_bias) {
            motion_cross(V, vs, t);
            add6(A, t, A);
        }
        if (with_a) {
            scale6(a[i], S, t);
            add6(A, t, A);
        }
        copy(V, J + C_V, 6);
        copy(A, J + C_A, 6);
        motion_to_parent(J + C_R0, J + C_P0, S, J + C_S0);
    }
}

/* ---- joint terms (friction and armature) -------------------------------------------- */

/* where the joint terms' tail of c starts */
static const double *tail_of(const double *c) {
    int n = rb_n_dof(c);
    return c + HEADER + JOINT * n + 10 * n + 1 + 2 * (int)c[2];
}

/* the armature's (kind 0) or viscous term's (1) x itself, the Coulomb term's (2) s(x) */
static double joint_factor(int kind, double x, double v_c) { return kind == 2 ? tanh(x / v_c) : x; }

/* W[i, j] += S_J[3 i, j] qd_i (armature in Y_M); W[n + i, j] += S_J[3 i + t, j] f_t(qd_i) (friction in -Y_CG) */
static void add_joint_columns(const double *qd, const double *c, double *W, int width) {
    int n = rb_n_dof(c), r, e;
    const double *t0 = tail_of(c), *ptr = t0 + 2, *idx = ptr + 3 * n + 1, *val = idx + (int)t0[1];
    double v_c = t0[0];
    for (r = 0; r < 3 * n; r++) {
        int i = r / 3, kind = r % 3, start = (int)ptr[r], stop = (int)ptr[r + 1], row;
        double y;
        if (start == stop) continue;
        if (kind == 0) {
            y = qd[i];
            row = i;
        } else {
            y = joint_factor(kind, qd[i], v_c);
            row = n + i;
        }
        for (e = start; e < stop; e++) W[row * width + (int)idx[e]] += y * val[e];
    }
}

/* M_ii += ia_i and b_i += fv_i qd_i + fc_i s(qd_i), the coefficients S_J theta */
static void add_joint_dynamics(const double *qd, const double *theta, const double *c, double *M, double *b) {
    int n = rb_n_dof(c), r, e;
    const double *t0 = tail_of(c), *ptr = t0 + 2, *idx = ptr + 3 * n + 1, *val = idx + (int)t0[1];
    double v_c = t0[0];
    for (r = 0; r < 3 * n; r++) {
        int i = r / 3, kind = r % 3;
        double coef = 0.0;
        for (e = (int)ptr[r]; e < (int)ptr[r + 1]; e++) coef += val[e] * theta[(int)idx[e]];
        if (coef == 0.0) continue;
        if (kind == 0)
            M[i * n + i] += coef;
        else
            b[i] += coef * joint_factor(kind, qd[i], v_c);
    }
}

/* ---- the model functions ----------------------------------------------------------- */

void rb_momentum_equation(const double *q, const double *qd, const double *tau, const double *c, double *W,
                          double *work) {
    int n = rb_n_dof(c), p = rb_n_params(c), nnz = (int)c[2], i, k, col, j, e;
    int width = p + 1;
    const double *ptr = c + HEADER + JOINT * n, *idx = ptr + 10 * n + 1, *val = idx + nnz;
    const double w[3] = {-c[3], -c[4], -c[5]}; /* the base's acceleration -g (pinocchio's convention) */
    double F1[60], F2[60], S[6], St[6], f[6], t[6], a[3];
    for (k = 0; k < 2 * n * width; k++) W[k] = 0.0;
    forward_pass(q, qd, qd, c, work, 0, 0);
    for (i = 0; i < n; i++) { /* the kinetic-energy axes V_i x S_i in the base frame */
        double *J = ROW(work, i);
        subspace(c, i, S);
        motion_cross(J + C_V, S, St);
        motion_to_parent(J + C_R0, J + C_P0, St, J + C_AUX);
    }
    for (k = 0; k < n; k++) {
        const double *Jk = ROW(work, k), *R0 = Jk + C_R0, *p0 = Jk + C_P0;
        /* F1 = B(V_k), body k's momentum regressor, in the base frame */
        momentum_regressor_body(Jk + C_V, F1);
        for (col = 0; col < 10; col++) {
            column(F1, col, f);
            force_to_parent(R0, p0, f, t);
            put_column(F1, col, t);
        }
        /* F2 = B(0, Ag_k) in the base frame, Ag_k = [-g, 0] in body k's axes: the m column is
         * [-g, p0 x -g], the m c columns [0, (R0 e_j) x -g]; the inertia columns vanish. */
        for (j = 0; j < 60; j++) F2[j] = 0.0;
        cross3(p0, w, a);
        t[0] = w[0];
        t[1] = w[1];
        t[2] = w[2];
        t[3] = a[0];
        t[4] = a[1];
        t[5] = a[2];
        put_column(F2, 0, t);
        for (j = 0; j < 3; j++) {
            const double axis[3] = {R0[j], R0[3 + j], R0[6 + j]};
            cross3(axis, w, a);
            t[0] = t[1] = t[2] = 0.0;
            t[3] = a[0];
            t[4] = a[1];
            t[5] = a[2];
            put_column(F2, 1 + j, t);
        }
        i = k;
        while (i >= 0) {
            const double *S0 = ROW(work, i) + C_S0, *St0 = ROW(work, i) + C_AUX; /* dV_k/dq_i = kX_i (V_i x S_i) */
            for (col = 0; col < 10; col++) {
                int row = 10 * k + col, start = (int)ptr[row], stop = (int)ptr[row + 1];
                double ym, yc;
                if (start == stop) continue;
                column(F1, col, f);
                ym = dot6(S0, f);
                yc = dot6(St0, f);
                if (col < 4) {
                    column(F2, col, t);
                    yc -= dot6(S0, t);
                }
                for (e = start; e < stop; e++) {
                    j = (int)idx[e];
                    W[i * width + j] += ym * val[e];
                    W[(n + i) * width + j] -= yc * val[e];
                }
            }
            i = parent_of(c, i);
        }
    }
    add_joint_columns(qd, c, W, width);
    for (i = 0; i < n; i++) W[(n + i) * width + p] = tau[i];
}

void rb_mass_and_bias(const double *q, const double *qd, const double *theta, const double *c, double *M,
                      double *b, double *work) {
    int n = rb_n_dof(c), nnz = (int)c[2], i, j, k, col, e;
    const double *ptr = c + HEADER + JOINT * n, *idx = ptr + 10 * n + 1, *val = idx + nnz;
    double S[6], f[6], g[6], F0[6], moved[10];
    forward_pass(q, qd, qd, c, work, 1, 0);
    for (k = 0; k < n * n; k++) M[k] = 0.0; /* joints on different branches do not couple */
    for (k = 0; k < n; k++) { /* pi = S theta (later the composite inertias) */
        double *J = ROW(work, k);
        for (col = 0; col < 10; col++) {
            int row = 10 * k + col;
            double acc = 0.0;
            for (e = (int)ptr[row]; e < (int)ptr[row + 1]; e++) acc += val[e] * theta[(int)idx[e]];
            J[C_PI + col] = acc;
        }
    }
    for (i = 0; i < n; i++) { /* body forces I a + v x* I v */
        double *J = ROW(work, i);
        inertia_times(J + C_PI, J + C_A, f);
        inertia_times(J + C_PI, J + C_V, g);
        force_cross(J + C_V, g, F0);
        add6(f, F0, J + C_AUX);
    }
    for (i = n - 1; i >= 0; i--) { /* backward: joint torques, and composite inertias for M */
        double *J = ROW(work, i);
        int parent = parent_of(c, i);
        subspace(c, i, S);
        b[i] = dot6(S, J + C_AUX);
        /* complete: children come after their parent. In the base frame,
         * M[i, j] = (0X_j S_j)^T 0X_i* (I_i^c S_i) for j supporting i. */
        inertia_times(J + C_PI, S, f);
        force_to_parent(J + C_R0, J + C_P0, f, F0);
        j = i;
        while (j >= 0) {
            double m_ij = dot6(ROW(work, j) + C_S0, F0);
            M[i * n + j] = m_ij;
            M[j * n + i] = m_ij;
            j = parent_of(c, j);
        }
        if (parent >= 0) {
            double *Jp = ROW(work, parent);
            force_to_parent(J + C_R, J + C_P, J + C_AUX, g);
            add6(Jp + C_AUX, g, Jp + C_AUX);
            params_to_parent(J + C_R, J + C_P, J + C_PI, moved);
            for (k = 0; k < 10; k++) Jp[C_PI + k] += moved[k];
        }
    }
    add_joint_dynamics(qd, theta, c, M, b);
}
