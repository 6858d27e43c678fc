/*
 * c7ctrl.c - the paper's two-stage controller in plain C (see c7ctrl.h).
 *
 * Plain C99, libc/libm only, no globals, reentrant. Each function mirrors its Python twin
 * operation by operation (same formulas, same order), so the two agree to rounding:
 *   eq. (26) timing law and the RPY interpolation  motion/trajectory.py (timing_law, sample)
 *   damped Newton IK                               motion/ik.py (solve_ik)
 *   eq. (18)-(19) CLIK by RK4, qdd by np.gradient  motion/clik.py (clik, _integrate)
 *   eq. (25) computed torque with saturation       motion/control.py
 *
 * Not repeated from Python: Trajectory's build-time workspace check (reach sphere, floor, pitch
 * margin of 5 deg) and clik()'s tracking-error check (position_tol, orientation_tol). A path the
 * arm cannot follow still fails here through the joint limits, the pitch singularity or divergence.
 */
#include "c7ctrl.h"
#include "c7geom.h"

#include <limits.h>
#include <math.h>
#include <string.h>

#define NJ C7_NJ

/* --- the path (eq. 26) ------------------------------------------------------------------------ */

static double norm3(const double *v)
{
    return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

/* The checks of Line / Arc / Trajectory.__post_init__ (not the workspace check). */
static int check_path(const c7_path *path)
{
    if (!c7_all_finite(&path->t_f, 1) || !c7_all_finite(path->eta2_start, 3) ||
        !c7_all_finite(path->eta2_end, 3)) {
        return C7_ERR_INPUT;
    }
    if (!(path->t_f >= C7_MIN_DURATION)) {
        return C7_ERR_ARG;
    }
    if (path->kind == C7_PATH_LINE) {
        return c7_all_finite(path->a, 3) && c7_all_finite(path->b, 3) ? C7_OK : C7_ERR_INPUT;
    }
    if (path->kind == C7_PATH_ARC) {
        const double *e1 = path->e1, *e2 = path->e2, sweep = path->s1 - path->s0;
        if (!c7_all_finite(path->centre, 3) || !c7_all_finite(&path->radius, 1) ||
            !c7_all_finite(e1, 3) || !c7_all_finite(e2, 3) || !c7_all_finite(&path->s0, 1) ||
            !c7_all_finite(&path->s1, 1) || !c7_all_finite(&sweep, 1)) {
            return C7_ERR_INPUT;
        }
        if (!(path->radius > 0.0) || !(sweep != 0.0 && fabs(sweep) <= 2.0 * C7_PI) ||
            fabs(norm3(e1) - 1.0) > 1e-9 || fabs(norm3(e2) - 1.0) > 1e-9 ||
            fabs(e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) > 1e-9) {
            return C7_ERR_ARG;
        }
        return C7_OK;
    }
    return C7_ERR_ARG;
}

/* timing_law: s(t), s'(t), s''(t) of eq. (26) from s_i to s_f over [0, t_f], held outside:
 * s = s_i + (s_f - s_i)/pi (pi t/t_f - 1/2 sin(2 pi t/t_f)), zero velocity at both ends. */
static void timing_law(double t, double t_f, double s_i, double s_f, double *s)
{
    const double tc = t < 0.0 ? 0.0 : (t > t_f ? t_f : t);   /* np.clip(t, 0, t_f) */
    const int moving = t >= 0.0 && t <= t_f;
    const double w = 2.0 * C7_PI / t_f, ds = s_f - s_i, sn = sin(w * tc);  /* sin once */
    s[0] = s_i + ds / C7_PI * (C7_PI * tc / t_f - 0.5 * sn);
    s[1] = moving ? ds / t_f * (1.0 - cos(w * tc)) : 0.0;
    s[2] = moving ? ds / t_f * w * sn : 0.0;
}

int c7_path_sample(const c7_path *path, double t, double *eta_d, double *eta_d_dot,
                   double *eta_d_ddot)
{
    double s[3], sig[3], p[3], dp[3], ddp[3];
    int i, rc;
    if (!path || !eta_d || !eta_d_dot) {
        return C7_ERR_NULL;
    }
    if ((rc = check_path(path)) != C7_OK) {
        return rc;
    }
    if (!c7_all_finite(&t, 1)) {
        return C7_ERR_INPUT;
    }
    if (path->kind == C7_PATH_LINE) {   /* Line.point: p = A + s (B - A) */
        timing_law(t, path->t_f, 0.0, 1.0, s);
        for (i = 0; i < 3; ++i) {
            dp[i] = path->b[i] - path->a[i];
            p[i] = path->a[i] + s[0] * dp[i];
            ddp[i] = 0.0;
        }
    } else {                            /* Arc.point: p = C + R (cos s e1 + sin s u) */
        const double R = path->radius;
        double c, sn;
        timing_law(t, path->t_f, path->s0, path->s1, s);
        c = cos(s[0]);
        sn = sin(s[0]);
        for (i = 0; i < 3; ++i) {
            const double r = c * path->e1[i] + sn * path->e2[i];
            p[i] = path->centre[i] + R * r;
            dp[i] = R * (-sn * path->e1[i] + c * path->e2[i]);
            ddp[i] = -R * r;
        }
    }
    timing_law(t, path->t_f, 0.0, 1.0, sig);   /* the RPY interpolation after eq. (26) */
    for (i = 0; i < 3; ++i) {
        const double d = path->eta2_end[i] - path->eta2_start[i];
        eta_d[i] = p[i];
        eta_d[3 + i] = path->eta2_start[i] + sig[0] * d;
        eta_d_dot[i] = dp[i] * s[1];
        eta_d_dot[3 + i] = sig[1] * d;
        if (eta_d_ddot) {
            eta_d_ddot[i] = ddp[i] * (s[1] * s[1]) + dp[i] * s[2];
            eta_d_ddot[3 + i] = sig[2] * d;
        }
    }
    return C7_OK;
}

int c7_reference_length(const c7_path *path, double dt, long *n)
{
    double steps;
    int rc;
    if (!path || !n) {
        return C7_ERR_NULL;
    }
    if ((rc = check_path(path)) != C7_OK) {
        return rc;
    }
    if (!c7_all_finite(&dt, 1)) {
        return C7_ERR_INPUT;
    }
    if (!(dt >= C7_MIN_DURATION) || dt > path->t_f / 2) {   /* clik(): two steps at least */
        return C7_ERR_ARG;
    }
    steps = rint(path->t_f / dt);   /* Python's round(): half to even (default rounding mode) */
    if (!(steps >= 2.0) || steps >= (double)LONG_MAX) {
        return C7_ERR_ARG;
    }
    *n = (long)steps + 1;
    return C7_OK;
}

/* --- IK: solve_ik ----------------------------------------------------------------------------- */

/* Inputs shared by the functions that take p and opts. */
static int check_p_opts(const double *p, const double *opts)
{
    if (!c7_all_finite(p, C7_NPARAMS) || (opts && !c7_all_finite(opts, C7_CLIK_NOPTS))) {
        return C7_ERR_INPUT;
    }
    return C7_OK;
}

static void clip7(double *q, const double *lo, const double *hi)
{
    int j;
    for (j = 0; j < NJ; ++j) {
        q[j] = q[j] < lo[j] ? lo[j] : (q[j] > hi[j] ? hi[j] : q[j]);   /* np.clip */
    }
}

int c7_solve_ik(const double *p, const double *opts, const double *position, const double *eta2,
                const double *q_seed, double tol, int max_iter, double margin, double *q_out)
{
    const double *qmin, *qmax, *d;
    double o[C7_CLIK_NOPTS], lo[NJ], hi[NJ], q[NJ], step[NJ], target[6], eta[6], T[16];
    double half_range, reach, dist, err;
    const double zero[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int i, j, it, rc;
    if (!p || !opts || !position || !eta2 || !q_seed || !q_out) {
        return C7_ERR_NULL;
    }
    if ((rc = check_p_opts(p, opts)) != C7_OK) {
        return rc;
    }
    if (!c7_all_finite(position, 3) || !c7_all_finite(eta2, 3) || !c7_all_finite(q_seed, NJ) ||
        !c7_all_finite(&tol, 1) || !c7_all_finite(&margin, 1)) {
        return C7_ERR_INPUT;
    }
    qmin = opts + C7_CLIK_QMIN;
    qmax = opts + C7_CLIK_QMAX;
    half_range = qmax[0] - qmin[0];
    for (j = 1; j < NJ; ++j) {
        half_range = qmax[j] - qmin[j] < half_range ? qmax[j] - qmin[j] : half_range;
    }
    half_range /= 2;
    if (!(tol > 0.0) || max_iter < 1 || !(margin >= 0.0 && margin <= half_range * (1 - 1e-9))) {
        return C7_ERR_ARG;
    }
    if (fabs(cos(eta2[1])) < C7_PITCH_SINGULARITY_TOL) {
        return C7_ERR_SINGULAR_PITCH;
    }
    /* workspace.reach_radius / shoulder: |p - O_1| <= sum(d[1:]) + sum(|a|). */
    d = p + C7_P_D;
    reach = 0.0;
    for (j = 1; j < NJ; ++j) {
        reach += d[j];
    }
    for (j = 0; j < NJ; ++j) {
        reach += fabs(p[C7_P_A + j]);
    }
    dist = sqrt(position[0] * position[0] + position[1] * position[1] +
                (position[2] - d[0]) * (position[2] - d[0]));
    if (dist > reach) {
        return C7_ERR_IK;
    }
    /* solve_ik's ClikConfig(K=1.0, null_space=False): W = I, the DLS settings of opts. */
    memcpy(o, opts, sizeof o);
    for (i = 0; i < 6; ++i) {
        o[C7_CLIK_K + i] = 1.0;
    }
    o[C7_CLIK_NULL] = 0.0;
    o[C7_CLIK_HAS_W] = 0.0;
    for (j = 0; j < NJ; ++j) {
        lo[j] = qmin[j] + margin;
        hi[j] = qmax[j] - margin;
        q[j] = q_seed[j];
    }
    clip7(q, lo, hi);
    memcpy(target, position, 3 * sizeof(double));
    memcpy(target + 3, eta2, 3 * sizeof(double));
    for (it = 0; it < max_iter; ++it) {
        /* e = pose_error(target, pose_vector(fk(q))) (strict: singular pitch is an error) */
        if ((rc = c7_fk(p, q, T)) != C7_OK) {
            return rc;
        }
        if (c7_rpy_from_rotation(T, 4, eta + 3)) {
            return C7_ERR_SINGULAR_PITCH;
        }
        eta[0] = T[3];
        eta[1] = T[7];
        eta[2] = T[11];
        err = 0.0;
        for (i = 0; i < 6; ++i) {
            const double e = i < 3 ? target[i] - eta[i] : c7_wrap_angle(target[i] - eta[i]);
            err += e * e;
        }
        if (sqrt(err) < tol) {
            memcpy(q_out, q, sizeof q);
            return C7_OK;
        }
        /* The Newton step: eq. (19) with eta_d_dot = 0, K = 1. */
        if ((rc = c7_clik_rate(p, q, target, zero, o, step, NULL)) != C7_OK) {
            return rc;
        }
        for (j = 0; j < NJ; ++j) {
            q[j] = q[j] + step[j];
        }
        clip7(q, lo, hi);
    }
    return C7_ERR_IK;
}

/* --- the CLIK reference: clik() ---------------------------------------------------------------- */

static int within_limits(const double *q, const double *opts)
{
    int j;
    for (j = 0; j < NJ; ++j) {
        if (q[j] < opts[C7_CLIK_QMIN + j] || q[j] > opts[C7_CLIK_QMAX + j]) {
            return 0;
        }
    }
    return 1;
}

int c7_reference(const double *p, const double *opts, const c7_path *path, const double *q0,
                 double dt, long n, double *Q, double *QD, double *QDD)
{
    /* E, V: eta_d and its rate at t_k, t_k + dt/2 and t_k+1 (the 3 x 6 of c7_clik_rk4_step). */
    double E[18], V[18], q[NJ], a, b, c;
    long k, need;
    int j, rc;
    if (!p || !opts || !path || !q0 || !Q || !QD || !QDD) {
        return C7_ERR_NULL;
    }
    if ((rc = check_p_opts(p, opts)) != C7_OK) {
        return rc;
    }
    if (!c7_all_finite(q0, NJ)) {
        return C7_ERR_INPUT;
    }
    if ((rc = c7_reference_length(path, dt, &need)) != C7_OK) {
        return rc;
    }
    if (n != need) {
        return C7_ERR_ARG;
    }
    if (!within_limits(q0, opts)) {
        return C7_ERR_LIMITS;
    }
    memcpy(q, q0, sizeof q);
    if ((rc = c7_path_sample(path, 0.0, E, V, NULL)) != C7_OK) {
        return rc;
    }
    /* _integrate: RK4 of eq. (19) (the reference of eq. 18 at t, t + dt/2, t + dt). */
    for (k = 0; k < n; ++k) {
        const double t = (double)k * dt;   /* np.arange(n) * dt */
        memcpy(Q + NJ * k, q, sizeof q);
        if (k == n - 1) {   /* the last sample: the rate only */
            rc = c7_clik_rate(p, q, E, V, opts, QD + NJ * k, NULL);
            if (rc != C7_OK) {
                return rc;
            }
            break;
        }
        if ((rc = c7_path_sample(path, t + dt / 2, E + 6, V + 6, NULL)) != C7_OK ||
            (rc = c7_path_sample(path, (double)(k + 1) * dt, E + 12, V + 12, NULL)) != C7_OK) {
            return rc;
        }
        rc = c7_clik_rk4_step(p, q, E, V, opts, dt, q, QD + NJ * k, NULL);
        if (rc != C7_OK) {
            return rc;
        }
        if (!c7_all_finite(q, NJ)) {
            return C7_ERR_NONFINITE;
        }
        if (!within_limits(q, opts)) {
            return C7_ERR_LIMITS;
        }
        memcpy(E, E + 12, 6 * sizeof(double));
        memcpy(V, V + 12, 6 * sizeof(double));
    }
    /* qdd = np.gradient(QD, dt, axis=0, edge_order=2): central differences inside, one-sided
     * second-order formulas at the ends, with numpy's coefficients and order of operations. */
    for (k = 1; k < n - 1; ++k) {
        for (j = 0; j < NJ; ++j) {
            QDD[NJ * k + j] = (QD[NJ * (k + 1) + j] - QD[NJ * (k - 1) + j]) / (2. * dt);
        }
    }
    a = -1.5 / dt;
    b = 2. / dt;
    c = -0.5 / dt;
    for (j = 0; j < NJ; ++j) {
        QDD[j] = a * QD[j] + b * QD[NJ + j] + c * QD[2 * NJ + j];
    }
    a = 0.5 / dt;
    b = -2. / dt;
    c = 1.5 / dt;
    for (j = 0; j < NJ; ++j) {
        QDD[NJ * (n - 1) + j] = a * QD[NJ * (n - 3) + j] + b * QD[NJ * (n - 2) + j] +
                                c * QD[NJ * (n - 1) + j];
    }
    return C7_OK;
}

/* --- computed torque: eq. (25) ----------------------------------------------------------------- */

int c7_computed_torque(const double *p, const double *q, const double *qd, const double *q_d,
                       const double *qd_d, const double *qdd_d, const double *kp,
                       const double *kd, const double *tau_max, double *tau, int *saturated)
{
    double y[NJ];
    int j, rc, sat = 0;
    if (!p || !q || !qd || !q_d || !qd_d || !qdd_d || !kp || !kd || !tau) {
        return C7_ERR_NULL;
    }
    if ((rc = check_p_opts(p, NULL)) != C7_OK) {
        return rc;
    }
    if (!c7_all_finite(q, NJ) || !c7_all_finite(qd, NJ) || !c7_all_finite(q_d, NJ) ||
        !c7_all_finite(qd_d, NJ) || !c7_all_finite(qdd_d, NJ) || !c7_all_finite(kp, NJ) ||
        !c7_all_finite(kd, NJ) || (tau_max && !c7_all_finite(tau_max, NJ))) {
        return C7_ERR_INPUT;
    }
    for (j = 0; j < NJ; ++j) {
        if (!(kp[j] >= 0.0) || !(kd[j] >= 0.0) || (tau_max && !(tau_max[j] >= 0.0))) {
            return C7_ERR_ARG;
        }
    }
    /* y = qdd_d + Kd (qd_d - qd) + Kp (q_d - q), so that e'' + Kd e' + Kp e = 0 (eq. 24);
     * tau = M(q) y + C(q, qd) qd + g(q) (+ b qd), eq. (25), by one RNEA call. */
    for (j = 0; j < NJ; ++j) {
        y[j] = qdd_d[j] + kd[j] * (qd_d[j] - qd[j]) + kp[j] * (q_d[j] - q[j]);
    }
    if ((rc = c7_rnea(p, q, qd, y, tau)) != C7_OK) {
        return rc;
    }
    if (!c7_all_finite(tau, NJ)) {
        return C7_ERR_OVERFLOW;
    }
    if (tau_max) {   /* saturation at the actuator limits */
        for (j = 0; j < NJ; ++j) {
            sat |= fabs(tau[j]) > tau_max[j];
        }
        for (j = 0; sat && j < NJ; ++j) {
            tau[j] = tau[j] < -tau_max[j] ? -tau_max[j] : (tau[j] > tau_max[j] ? tau_max[j] : tau[j]);
        }
    }
    if (saturated) {
        *saturated = sat;
    }
    return C7_OK;
}
