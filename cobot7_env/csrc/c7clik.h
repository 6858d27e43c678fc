/*
 * c7clik.h - closed-loop inverse kinematics (CLIK) of the cobot7 arm, the paper's eq. (10)-(19).
 *
 * Plain C99, libc/libm only, no globals, reentrant. The compiled twin of clik_rate_ref in
 * cobot7_env/motion/clik.py (read that for the equations); it follows the same sequence of
 * operations so that the two agree to rounding:
 *
 *   eta(q)  = [p_E; eta_2], eta_2 = [psi, theta, phi] Z-Y-X angles, R = Rz(psi) Ry(theta) Rx(phi)
 *   J       = [J_T; Q^-1(eta_2) J_R]                                  analytic Jacobian, eq. (10)
 *   e       = eta_d - eta, angle components wrapped to (-pi, pi]
 *   v       = eta_d_dot + K .* e
 *   z0      = alpha * (-c .* (q - q_mid) / (q_max - q_min)^2)         joint mid-range, eq. (15)-(16)
 *   A       = J W^-1 J^T (+ lambda^2 I when w = sqrt(det(J J^T)) < w0,
 *             lambda^2 = lambda_max^2 (1 - w / w0)^2)                 (damped) eq. (12)
 *   qdot    = z0 + W^-1 J^T A^-1 (v - J z0)                           = eq. (19)
 *
 * Several weighted JointMidrange objectives sum into one c (c = sum_k w_k c_k). Other objectives
 * (obstacles, eq. 17) are not handled here; the Python layer keeps them.
 *
 * Options: a flat vector of C7_CLIK_NOPTS doubles at the offsets below (motion/clik.py packs it from a
 * ClikConfig and a Model). Every function returns C7_OK (0) or a nonzero code (c7dyn.h's or
 * the C7_ERR_* below); outputs are unspecified after an error.
 */
#ifndef C7CLIK_H
#define C7CLIK_H

#include "c7dyn.h"
#include "c7geom.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Offsets into the flat option vector opts (doubles). */
#define C7_CLIK_K         0     /* K[6], diagonal feedback gain, 1/s */
#define C7_CLIK_ALPHA     6     /* null-space gain alpha of eq. (15) */
#define C7_CLIK_C         7     /* c[7], summed mid-range weights of eq. (16) */
#define C7_CLIK_QMIN      14    /* q_min[7], rad */
#define C7_CLIK_QMAX      21    /* q_max[7], rad */
#define C7_CLIK_NULL      28    /* nonzero: add the null-space term z0 */
#define C7_CLIK_DLS_W0    29    /* manipulability below which damping starts */
#define C7_CLIK_DLS_LAM   30    /* damping lambda at manipulability 0 */
#define C7_CLIK_HAS_W     31    /* nonzero: W_inv below is used; 0: W = I */
#define C7_CLIK_WINV      32    /* W_inv[7][7], row-major, inverse of the SPD weighting W */
#define C7_CLIK_NOPTS     81    /* total length of opts */

/* Return codes beyond c7dyn.h's. */
#define C7_ERR_SINGULAR_PITCH 16  /* pitch theta at +-90 deg (cos theta < C7_PITCH_SINGULARITY_TOL
                                     of c7geom.h): Q(eta_2) of eq. (8) singular */
#define C7_ERR_SOLVE          17  /* the 6x6 system is not positive definite (Cholesky failed) */
#define C7_ERR_NONFINITE      18  /* an RK4 stage configuration is not finite */

/* qdot (7) of eq. (19) at q for the reference eta_d (6), eta_d_dot (6); *lam2 (may be NULL)
 * receives the DLS damping lambda^2 used (0 away from singularities). */
int c7_clik_rate(const double *p, const double *q, const double *eta_d, const double *eta_d_dot,
                 const double *opts, double *qdot, double *lam2);

/* One classical RK4 step of length dt of eq. (19) from q. eta_d and eta_d_dot are 3x6 (row-major):
 * the reference at t, t + dt/2 and t + dt. q_out (7) is q(t + dt); qdot_out (7) and *lam2 (may be
 * NULL) are the rate and the damping at the start (t, q). q_out may alias q. */
int c7_clik_rk4_step(const double *p, const double *q, const double *eta_d,
                     const double *eta_d_dot, const double *opts, double dt, double *q_out,
                     double *qdot_out, double *lam2);

/* CLIK's knot loop (motion/clik.py _integrate_compiled): Q[0] = q0, then for k = 0..n-1 step k is
 * c7_clik_rk4_step from Q[k] with the reference rows eta_d + 18 k, eta_d_dot + 18 k (3x6 each),
 * writing Q[k + 1] (Q: (n + 1) x 7), its start rate QD[k] (n x 7 at least) and damping lam2[k].
 * Returns the steps completed: n, or the first k whose start Q[k] is not finite or whose step
 * returned an error (run that step alone to see the error: the same inputs give the same one). */
long c7_clik_run(const double *p, const double *q0, const double *eta_d, const double *eta_d_dot,
                 const double *opts, double dt, long n, double *Q, double *QD, double *lam2);

#ifdef __cplusplus
}
#endif

#endif /* C7CLIK_H */
