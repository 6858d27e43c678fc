/*
 * c7ctrl.h - the paper's two-stage controller of the cobot7 arm in plain C: the timed Cartesian
 * path (eq. 26), the start configuration (IK), the CLIK joint reference (eq. 18-19) and computed
 * torque (eq. 25). The model-free core of a controller FMU that runs without Python.
 *
 * Plain C99, libc/libm only, no globals, reentrant; all memory is the caller's. Every function
 * checks its pointers (C7_ERR_NULL) and that every input number is finite (C7_ERR_INPUT, with
 * c7geom.h's c7_all_finite), then returns C7_OK (0) or one of the nonzero codes below or of
 * c7dyn.h / c7clik.h. Outputs are unspecified after an error.
 *
 * Each function is the twin of a Python one and follows its sequence of floating-point
 * operations, so the two agree to rounding (tests/motion/test_c7ctrl.py):
 *
 *   c7_path_sample      motion/trajectory.py   Trajectory.sample (timing_law, Line, Arc)
 *   c7_reference_length motion/trajectory.py   len(Trajectory.times(dt)), with clik()'s dt check
 *   c7_solve_ik         motion/ik.py           solve_ik (start_configuration of motion/cases.py)
 *   c7_reference        motion/clik.py         clik(): q, qd, qdd (check_limits=True)
 *   c7_computed_torque  motion/control.py      ComputedTorqueController.run_controller
 *
 * p is the parameter vector of c7dyn.h (Model.c_params()); opts is the CLIK option vector of
 * c7clik.h (motion/clik.py _pack_opts(model, ClikConfig(...))). Build: c7ctrl.c c7clik.c c7dyn.c.
 * Compile without floating-point contraction (ISO C mode, e.g. -std=c99, is off by default in
 * GCC; -ffp-contract=fast or -ffast-math changes the last bits).
 */
#ifndef C7CTRL_H
#define C7CTRL_H

#include "c7clik.h"
#include "c7dyn.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes beyond c7dyn.h's and c7clik.h's. */
#define C7_ERR_INPUT  32  /* an input number is NaN or +-inf */
#define C7_ERR_ARG    33  /* an input is outside its domain: path kind, t_f or dt < C7_MIN_DURATION,
                             dt > t_f / 2, n != c7_reference_length, radius <= 0, arc axes not
                             orthonormal or sweep not in 0 < |s1 - s0| <= 2 pi, tol <= 0,
                             max_iter < 1, margin outside [0, half the smallest joint range),
                             a negative gain or torque limit */
#define C7_ERR_IK     34  /* c7_solve_ik: the target is beyond the reach sphere, or no in-limit
                             solution within max_iter iterations (solve_ik's IKError) */
#define C7_ERR_LIMITS 35  /* c7_reference: q0 outside [q_min, q_max], or CLIK left the limits */
/* Also: C7_ERR_SINGULAR_PITCH (target or achieved pitch at +-90 deg), C7_ERR_SOLVE,
 * C7_ERR_NONFINITE (CLIK diverged), C7_ERR_OVERFLOW (computed torque not finite). */

/* Shortest t_f and dt accepted, s (motion/checks.py MIN_DURATION_S). */
#define C7_MIN_DURATION 1e-6

/* Path kinds. */
#define C7_PATH_LINE 1    /* trajectory.Line: p(s) = a + s (b - a), s from 0 to 1 */
#define C7_PATH_ARC  2    /* trajectory.Arc: p(s) = centre + radius (cos s e1 + sin s e2),
                             s from s0 to s1 (Arc's s_range: start_angle, start_angle + sweep) */

/* A path timed by eq. (26) with the RPY interpolation after it (trajectory.Trajectory): the
 * parameter runs s(t) = s0 + (s1 - s0) sigma(t / t_f), eta_2(t) = eta2_start + sigma (eta2_end -
 * eta2_start), both held for t outside [0, t_f]. Only the members of its kind are read. The circle
 * of paper_case is kind ARC, centre (A + B)/2, radius |AB|/2, e1 = (A - C)/R, e2 = z x e1 / |z x e1|,
 * s0 = 0, s1 = pi; the line is kind LINE, a = A, b = B; both eta2 = [0, 0, pi] (tool down). */
typedef struct c7_path {
    int kind;                     /* C7_PATH_LINE or C7_PATH_ARC */
    double a[3], b[3];            /* line: start and end points, m, base frame */
    double centre[3], radius;     /* arc: centre (m) and radius (m, > 0) */
    double e1[3], e2[3];          /* arc: orthonormal axes of its plane (Arc.e1, Arc.u) */
    double s0, s1;                /* arc: start and end angles, rad, 0 < |s1 - s0| <= 2 pi */
    double t_f;                   /* duration, s, >= C7_MIN_DURATION */
    double eta2_start[3], eta2_end[3];  /* [psi, theta, phi] at t = 0 and t = t_f, rad */
} c7_path;

/* eta_d = [p; eta_2] (6) and its rate (6) at time t (s) = Trajectory.sample(t)[0], [1];
 * eta_d_ddot (6, may be NULL) = Trajectory.sample(t)[2]. */
int c7_path_sample(const c7_path *path, double t, double *eta_d, double *eta_d_dot,
                   double *eta_d_ddot);

/* *n = the number of reference samples at step dt: round(t_f / dt) + 1 (Trajectory.times(dt) =
 * 0, dt, ..., round(t_f / dt) dt, round half to even), after clik()'s check dt <= t_f / 2 (so *n >= 3). */
int c7_reference_length(const c7_path *path, double dt, long *n);

/* solve_ik: q_out (7) with fk(q) = (position (3), R(eta2 (3))) inside [q_min + margin,
 * q_max - margin] (q_min, q_max from opts), by damped Newton steps from q_seed (7) until the
 * pose error norm is below tol, at most max_iter steps. The steps are c7_clik_rate with opts'
 * DLS threshold and damping but K = 1, no null space and W = I (solve_ik's ClikConfig(K=1,
 * null_space=False)): opts of the default ClikConfig give solve_ik's result.
 * start_configuration: tol 1e-12, max_iter 200, margin 1e-3. q_out may alias q_seed. */
int c7_solve_ik(const double *p, const double *opts, const double *position, const double *eta2,
                const double *q_seed, double tol, int max_iter, double margin, double *q_out);

/* clik(model, trajectory, q0, config, dt): the CLIK joint reference of eq. (18)-(19) along path
 * from q0 (7), n = c7_reference_length(path, dt) samples at t_k = k dt: Q, QD, QDD (n x 7,
 * row-major). RK4 steps of c7_clik_rk4_step on the reference at t_k, t_k + dt/2, t_k+1; QD[k] is
 * the rate of eq. (19) at (t_k, Q[k]) (the last sample too); QDD = np.gradient(QD, dt,
 * edge_order=2). Refuses q0 outside the limits or a step leaving them (C7_ERR_LIMITS) and a
 * non-finite q (C7_ERR_NONFINITE), as clik(check_limits=True) does. clik()'s tracking-tolerance and
 * workspace checks are not repeated (see c7ctrl.c). */
int c7_reference(const double *p, const double *opts, const c7_path *path, const double *q0,
                 double dt, long n, double *Q, double *QD, double *QDD);

/* Computed torque, eq. (25): tau = M(q) y + C(q, qd) qd + g(q) + b qd (one c7_rnea call) with
 * y = qdd_d + kd (qd_d - qd) + kp (q_d - q) (all 7, kp, kd >= 0 per joint). tau_max (7, >= 0,
 * or NULL for none) saturates: if any |tau_i| > tau_max_i, tau is clipped to [-tau_max, tau_max]
 * and *saturated (may be NULL) is 1, else 0. */
int c7_computed_torque(const double *p, const double *q, const double *qd, const double *q_d,
                       const double *qd_d, const double *qdd_d, const double *kp,
                       const double *kd, const double *tau_max, double *tau, int *saturated);

#ifdef __cplusplus
}
#endif

#endif /* C7CTRL_H */
