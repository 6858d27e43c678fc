/*
 * c7deriv.h - exact first derivatives of the cobot7 inverse and forward dynamics (c7dyn.h), for
 * FMI 3.0 providesDirectionalDerivatives.
 *
 * Plain C99, libc/libm only, no globals, reentrant; link with c7dyn.c. Same conventions as
 * c7dyn.h: the flat parameter vector p (C7_P_*, C7_NPARAMS doubles), row-major matrices, and
 *     M(q) qdd + C(q, qd) qd + g(q) + b .* qd = tau      (b: viscous damping, p[C7_P_DAMPING..]).
 * Jacobians are 7x7 row-major with entry [i * 7 + j] = d out_i / d in_j.
 *
 * The derivatives are exact (forward-mode differentiation of the Newton-Euler recursion, no
 * step size anywhere): they agree with the exact derivatives to rounding error.
 *
 * Return codes: C7_OK, C7_ERR_NULL (a required pointer is NULL), C7_ERR_NOT_PD (the mass matrix
 * is not positive definite) from c7dyn.h, and C7_ERR_NONFINITE_INPUT below. The inputs are
 * checked in that order: NULL pointers, then finiteness of p and the state, then M. Outputs are
 * unspecified after an error. Outputs must not alias the inputs or each other.
 */
#ifndef C7DERIV_H
#define C7DERIV_H

#include "c7dyn.h"

#ifdef __cplusplus
extern "C" {
#endif

#define C7_ERR_NONFINITE_INPUT 4   /* p (all C7_NPARAMS values) or an input vector holds a NaN
                                    * or an infinity (tested on the bits, c7geom.h) */

/* Inverse dynamics tau = rnea(q, qd, qdd) (c7_rnea's own pass, c7_rnea_pass: the same bits)
 * and its partial
 * derivatives dtau_dq = d tau / d q and dtau_dqd = d tau / d qd (which includes diag(b)).
 * d tau / d qdd is M(q) (c7_mass_matrix).
 * Required: p, q, qd, qdd, tau. dtau_dq and dtau_dqd may each be NULL to skip it. */
int c7_rnea_derivatives(const double *p, const double *q, const double *qd, const double *qdd,
                        double *tau, double *dtau_dq, double *dtau_dqd);

/* Forward dynamics qdd = fd(q, qd, tau) (bit-identical to c7_forward_dynamics) and its partial
 * derivatives
 *     dqdd_dq  = -M^{-1} d tau/d q  (q, qd, qdd),
 *     dqdd_dqd = -M^{-1} d tau/d qd (q, qd, qdd),
 *     Minv     =  M^{-1} = d qdd / d tau (exactly symmetric).
 * Required: p, q, qd, tau, qdd. dqdd_dq, dqdd_dqd and Minv may each be NULL to skip it.
 * Returns C7_ERR_NOT_PD when M is not positive definite. */
int c7_forward_dynamics_derivatives(const double *p, const double *q, const double *qd,
                                    const double *tau, double *qdd, double *dqdd_dq,
                                    double *dqdd_dqd, double *Minv);

#ifdef __cplusplus
}
#endif

#endif /* C7DERIV_H */
