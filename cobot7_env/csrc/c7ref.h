/*
 * c7ref.h - a task's joint reference in C: tasks/base.py make_reference's joint part (the knot
 * times, CLIK at the knots with clik()'s checks, the quintic Hermite interpolation to every tick),
 * the one function that the env (through cobot7_env._c7.task_reference) and the policy FMU
 * (fmu/Cobot7Policy/model.c) both call, so that their references are the same bits by
 * construction. tasks/base.py keeps the numpy form as the oracle (tests/tasks/test_c7ref.py).
 *
 * Plain C99, libc/libm only, no globals, reentrant; the memory is the caller's. Build: c7ref.c
 * c7ctrl.c c7clik.c c7task.c c7dyn.c.
 */
#ifndef C7REF_H
#define C7REF_H

#include "c7ctrl.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Offsets into the reference options (doubles; tasks/base.py _ref_opts packs them). */
#define C7_REF_KNOT_DT   0   /* the knot step asked for, s (KNOT_DT_S) */
#define C7_REF_POS_TOL   1   /* CLIK's tracking bound at the knots, m (KNOT_POSITION_TOL_M) */
#define C7_REF_ORI_TOL   2   /* ... and rad (KNOT_ORIENTATION_TOL_RAD) */
#define C7_REF_CENTRE    3   /* the reach sphere's centre (3), m: workspace.shoulder(model) */
#define C7_REF_REACH     6   /* its radius, m: workspace.reach_radius(model) */
#define C7_REF_PITCH_COS 7   /* |cos(pitch)| below this is refused (workspace.PITCH_COS_MIN) */
#define C7_REF_FLOOR_Z   8   /* z below this is refused, m (workspace.FLOOR_Z_M) */
#define C7_REF_NOPTS     9

/* Return codes beyond c7dyn.h's, c7clik.h's and c7ctrl.h's. */
#define C7_ERR_WORKSPACE 40  /* a knot of the path is not finite, near the pitch singularity, below
                                the floor or beyond the reach sphere (clik()'s TrajectoryError) */
#define C7_ERR_TRACKING  41  /* CLIK's pose at a knot is off the path beyond a tolerance (IKError) */

/* A path packed as doubles (motion/trajectory.py Trajectory._c_path): kind, a (3), b (3),
 * centre (3), radius, e1 (3), e2 (3), s0, s1, t_f, eta2_start (3), eta2_end (3); a kind other
 * than 1.0 (C7_PATH_LINE) or 2.0 (C7_PATH_ARC) unpacks as 0, which c7_path_sample refuses. */
#define C7_PATH_NPACKED 26
void c7_path_unpack(const double *v, c7_path *path);

/* The knots of path for the options ropts: *knots samples (round(t_f / step) + 1, at least 3)
 * at the step *step = t_f / max(round(t_f / knot_dt), 1). C7_ERR_ARG where that step exceeds
 * t_f / 2 (clik()'s check) or the knots' work (c7_ref_work) would not fit a long's bytes, or a
 * c7_path_sample error of the path. */
int c7_ref_knots(const c7_path *path, const double *ropts, long *knots, double *step);

/* The doubles of work c7_task_reference needs for a path of `knots` knots. */
long c7_ref_work(long knots);

/* make_reference's joint part: the path's reference from q0 (7) at the ticks t_k = k dt,
 * k = 0..n - 1: q, qd, qdd (n x 7 each, row-major). p: c7dyn.h's parameters, opts: c7clik.h's
 * CLIK options (ClikConfig()'s), ropts: the options above; work: c7_ref_work(knots) doubles.
 * The knot CLIK is c7_reference's (c7ctrl.c: clik()'s RK4 steps, its limit and divergence checks
 * and np.gradient), after clik()'s workspace check of the knots and before its tracking check; the
 * interpolation is tasks/base.py hermite's, operation for operation. Returns C7_OK or the first
 * failure's code (C7_ERR_WORKSPACE, C7_ERR_LIMITS, C7_ERR_SINGULAR_PITCH, C7_ERR_SOLVE,
 * C7_ERR_NONFINITE, C7_ERR_TRACKING, C7_ERR_ARG, ...); the outputs are unspecified after one. */
int c7_task_reference(const double *p, const double *opts, const double *ropts,
                      const c7_path *path, const double *q0, double dt, long n, double *work,
                      double *q, double *qd, double *qdd);

#ifdef __cplusplus
}
#endif

#endif /* C7REF_H */
