/*
 * A rigid-body dynamics engine for fixed-base kinematic trees, driven by data.
 *
 * The robot is the constant vector c that balsi writes for its compiled kernels
 * (balsi.models.rigid_body_kernels.pack_constants): a header (n_dof, n_params, nnz,
 * gravity), one record per joint (parent, kind, axis, placement in the parent's frame)
 * and the sparse map S from the bodies' standard parameters to the model's base
 * parameters theta. The functions are the C form of that module's numba kernels, with
 * the same algorithms and conventions (pinocchio's: spatial vectors [linear, angular],
 * body quantities in each joint's frame):
 *
 *   rb_mass_and_bias       <- rigid_body_kernels.mass_and_bias (composite-rigid-body
 *                             algorithm and recursive Newton-Euler on pi = S theta; the
 *                             joint terms: _add_joint_dynamics)
 *   rb_momentum_equation   <- rigid_body_kernels.momentum_equation (Y_M and Y_CG in one
 *                             sweep of body momentum regressors, mapped through S; the
 *                             joint terms: _add_joint_columns)
 *
 * Joint friction and armature (the table's tail, S_J): M gains the armature on its diagonal,
 * b the friction fv qd + fc tanh(qd / v_c), Y_M the armature's columns and -Y_CG the friction's.
 *
 * No heap and no globals: the caller passes a workspace of rb_work_size(c) doubles, so
 * instances and threads may share one copy of the code.
 */
#ifndef BALSI_RIGID_BODY_H
#define BALSI_RIGID_BODY_H

#include <stddef.h>

/* doubles of workspace per joint */
#define RB_WORK_PER_JOINT 58

/* joints of the robot c describes */
int rb_n_dof(const double *c);
/* base parameters theta */
int rb_n_params(const double *c);
/* doubles of workspace the functions below need */
size_t rb_work_size(const double *c);

/* M (n*n, row-major) and b = C(q, qd) qd + G(q) (n) at theta; every entry written. */
void rb_mass_and_bias(const double *q, const double *qd, const double *theta, const double *c, double *M,
                      double *b, double *work);

/* W = [[Y_M, 0], [-Y_CG, tau]] ((2n) x (p+1), row-major): M qd = Y_M theta and
 * C^T qd - G = Y_CG theta; every entry written. */
void rb_momentum_equation(const double *q, const double *qd, const double *tau, const double *c, double *W,
                          double *work);

#endif /* BALSI_RIGID_BODY_H */
