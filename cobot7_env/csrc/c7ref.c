/* c7ref.c: a task's joint reference (see c7ref.h), tasks/base.py make_reference in C. */
#include "c7ref.h"

#include <limits.h>
#include <math.h>
#include <string.h>

#include "c7geom.h"
#include "c7task.h"

#define NJ C7_NJ
/* The most knots whose work (c7_ref_work) has a size in bytes that fits a long (and so a size_t):
 * c7_reference_length allows up to LONG_MAX samples, and 3 x 7 x 8 bytes a knot of a path of
 * t_f = 2^61 knot steps wrapped to 168 bytes. 2^31 / 168 knots (Windows' long) is 35 h at 10 ms. */
#define MAX_KNOTS (LONG_MAX / (3 * NJ * (long)sizeof(double)))

void c7_path_unpack(const double *v, c7_path *path)
{
    /* a kind other than exactly 1 or 2 is 0, which c7_path_sample refuses: (int) of 1.5 was a
     * line, and of NaN or 1e300 undefined behaviour (the binding passes the packed path as is) */
    path->kind = v[0] == (double)C7_PATH_LINE ? C7_PATH_LINE : v[0] == (double)C7_PATH_ARC ? C7_PATH_ARC : 0;
    memcpy(path->a, v + 1, 3 * sizeof(double));
    memcpy(path->b, v + 4, 3 * sizeof(double));
    memcpy(path->centre, v + 7, 3 * sizeof(double));
    path->radius = v[10];
    memcpy(path->e1, v + 11, 3 * sizeof(double));
    memcpy(path->e2, v + 14, 3 * sizeof(double));
    path->s0 = v[17];
    path->s1 = v[18];
    path->t_f = v[19];
    memcpy(path->eta2_start, v + 20, 3 * sizeof(double));
    memcpy(path->eta2_end, v + 23, 3 * sizeof(double));
}

int c7_ref_knots(const c7_path *path, const double *ropts, long *knots, double *step)
{
    double n_knots;
    int rc;
    if (!path || !ropts || !knots || !step) {
        return C7_ERR_NULL;
    }
    if (!c7_all_finite(ropts, C7_REF_NOPTS) || !(ropts[C7_REF_KNOT_DT] >= C7_MIN_DURATION)) {
        return C7_ERR_ARG;
    }
    /* _JointSolver: n_knots = max(round(t_f / knot_dt), 1), round half to even as Python's */
    n_knots = rint(path->t_f / ropts[C7_REF_KNOT_DT]);
    n_knots = n_knots > 1.0 ? n_knots : 1.0;
    *step = path->t_f / n_knots;
    rc = c7_reference_length(path, *step, knots);  /* clik(): dt <= t_f / 2, checks the path */
    return rc == C7_OK && *knots > MAX_KNOTS ? C7_ERR_ARG : rc;
}

long c7_ref_work(long knots)
{
    return 3 * NJ * knots;  /* Q, QD, QDD at the knots */
}

/* |v| of a 3-vector as np.linalg.norm(axis=1) sums its squares: (x^2 + y^2) + z^2. */
static double norm3(double x, double y, double z)
{
    return sqrt((x * x + y * y) + z * z);
}

/* clik()'s _reference checks of the knots t_k = k step: workspace.check_samples of the pose (finite,
 * |cos(pitch)| >= PITCH_COS_MIN, z >= FLOOR_Z_M, within the reach sphere), then the rate, the
 * half-step pose and the half-step rate finite. */
static int check_knots(const c7_path *path, const double *ropts, long knots, double step)
{
    const double *c = ropts + C7_REF_CENTRE;
    double e[6], v[6];
    long k;
    int rc;
    for (k = 0; k < knots; ++k) {
        if ((rc = c7_path_sample(path, (double)k * step, e, v, NULL)) != C7_OK) {
            return rc;
        }
        if (!c7_all_finite(e, 6) || !(fabs(cos(e[4])) >= ropts[C7_REF_PITCH_COS]) ||
            e[2] < ropts[C7_REF_FLOOR_Z] ||
            norm3(e[0] - c[0], e[1] - c[1], e[2] - c[2]) > ropts[C7_REF_REACH]) {
            return C7_ERR_WORKSPACE;
        }
        if (!c7_all_finite(v, 6)) {
            return C7_ERR_WORKSPACE;
        }
    }
    for (k = 0; k + 1 < knots; ++k) {
        if ((rc = c7_path_sample(path, (double)k * step + step / 2, e, v, NULL)) != C7_OK) {
            return rc;
        }
        if (!c7_all_finite(e, 6) || !c7_all_finite(v, 6)) {
            return C7_ERR_WORKSPACE;
        }
    }
    return C7_OK;
}

/* clik_checks._check_tracking: |p_d - p| <= position_tol and angle(R_d, R) <= orientation_tol at
 * every knot, the angle kinematics.rotation_angle's: 2 asin(min(|R_d - R|_F / (2 sqrt 2), 1)),
 * the Frobenius norm summed as numpy's pairwise sum of the nine squares. */
static int check_tracking(const double *p, const c7_path *path, const double *ropts, long knots,
                          double step, const double *Q)
{
    double T[16], e[6], v[6], Rd[9], sq[9], sum, chord, ori;
    long k;
    int i, j, rc;
    for (k = 0; k < knots; ++k) {
        double cps, sps, cth, sth, cph, sph;
        if ((rc = c7_path_sample(path, (double)k * step, e, v, NULL)) != C7_OK ||
            (rc = c7_fk(p, Q + NJ * k, T)) != C7_OK) {
            return rc;
        }
        cps = cos(e[3]); sps = sin(e[3]);  /* kinematics.rotation_from_rpy */
        cth = cos(e[4]); sth = sin(e[4]);
        cph = cos(e[5]); sph = sin(e[5]);
        Rd[0] = cps * cth;
        Rd[1] = cps * sth * sph - sps * cph;
        Rd[2] = cps * sth * cph + sps * sph;
        Rd[3] = sps * cth;
        Rd[4] = sps * sth * sph + cps * cph;
        Rd[5] = sps * sth * cph - cps * sph;
        Rd[6] = -sth;
        Rd[7] = cth * sph;
        Rd[8] = cth * cph;
        for (i = 0; i < 3; ++i) {
            for (j = 0; j < 3; ++j) {
                const double d = Rd[3 * i + j] - T[4 * i + j];
                sq[3 * i + j] = d * d;
            }
        }
        sum = (((sq[0] + sq[1]) + (sq[2] + sq[3])) + ((sq[4] + sq[5]) + (sq[6] + sq[7]))) + sq[8];
        chord = sqrt(sum) / (2.0 * sqrt(2.0));
        ori = 2.0 * asin(chord < 0.0 ? 0.0 : chord > 1.0 ? 1.0 : chord);
        if (!(norm3(T[3] - e[0], T[7] - e[1], T[11] - e[2]) <= ropts[C7_REF_POS_TOL] &&
              ori <= ropts[C7_REF_ORI_TOL])) {
            return C7_ERR_TRACKING;
        }
    }
    return C7_OK;
}

/* hermite's coefficients of interval i: c[kk][j] = einsum("bk,mbj->mkj", _QUINTIC, terms), each
 * sum from 0 over b = 0..5 in order (numpy's einsum for these shapes, tested), with terms = (y0,
 * h y0', (h h) y0'', y1, h y1', (h h) y1''). */
static void quintic_coefficients(const double *Q, const double *QD, const double *QDD, long i,
                                 double h, double *c)
{
    static const double QUINTIC[6][6] = {
        {1, 0, 0, -10, 15, -6},     {0, 1, 0, -6, 8, -3},   {0, 0, 0.5, -1.5, 1.5, -0.5},
        {0, 0, 0, 10, -15, 6},      {0, 0, 0, -4, 7, -3},   {0, 0, 0, 0.5, -1, 0.5}};
    const double hh = h * h;
    double terms[6][NJ];
    int b, kk, j;
    for (j = 0; j < NJ; ++j) {
        terms[0][j] = Q[NJ * i + j];
        terms[1][j] = h * QD[NJ * i + j];
        terms[2][j] = hh * QDD[NJ * i + j];
        terms[3][j] = Q[NJ * (i + 1) + j];
        terms[4][j] = h * QD[NJ * (i + 1) + j];
        terms[5][j] = hh * QDD[NJ * (i + 1) + j];
    }
    for (kk = 0; kk < 6; ++kk) {
        for (j = 0; j < NJ; ++j) {
            double s = 0.0;
            for (b = 0; b < 6; ++b) {
                s += QUINTIC[b][kk] * terms[b][j];
            }
            c[NJ * kk + j] = s;
        }
    }
}

/* hermite(t_knots, Q, QD, QDD, t) at the ticks t_k = k dt: the interval of each tick
 * (searchsorted(side="right") - 1, clipped to the intervals), s = (t - t_i) / h, the powers s^0..s^5
 * by repeated products (tasks/base.py _powers), then c7_hermite_eval. */
static void interpolate(const double *Q, const double *QD, const double *QDD, long knots,
                        double step, double dt, long n, double *q, double *qd, double *qdd)
{
    double coeff[6 * NJ], pw[6], index = 0.0;
    long k, i = 0, have = -1;
    int e;
    for (k = 0; k < n; ++k) {
        const double t = (double)k * dt;
        double h, s;
        while (i + 1 < knots - 1 && (double)(i + 1) * step <= t) {
            ++i;  /* the ticks rise: the last knot <= t, at most the last interval's start */
        }
        h = (double)(i + 1) * step - (double)i * step;
        if (i != have) {
            quintic_coefficients(Q, QD, QDD, i, h, coeff);
            have = i;
        }
        s = (t - (double)i * step) / h;
        pw[0] = 1.0;
        for (e = 1; e < 6; ++e) {
            pw[e] = pw[e - 1] * s;
        }
        c7_hermite_eval(1, NJ, pw, coeff, &index, &h, q + NJ * k, qd + NJ * k, qdd + NJ * k);
    }
}

int c7_task_reference(const double *p, const double *opts, const double *ropts,
                      const c7_path *path, const double *q0, double dt, long n, double *work,
                      double *q, double *qd, double *qdd)
{
    double step;
    long knots;
    int rc;
    if (!p || !opts || !ropts || !path || !q0 || !work || !q || !qd || !qdd) {
        return C7_ERR_NULL;
    }
    if (!c7_all_finite(&dt, 1) || !(dt > 0.0) || n < 1) {
        return C7_ERR_ARG;
    }
    if ((rc = c7_ref_knots(path, ropts, &knots, &step)) != C7_OK ||
        (rc = check_knots(path, ropts, knots, step)) != C7_OK ||
        (rc = c7_reference(p, opts, path, q0, step, knots, work, work + NJ * knots,
                           work + 2 * NJ * knots)) != C7_OK ||
        (rc = check_tracking(p, path, ropts, knots, step, work)) != C7_OK) {
        return rc;
    }
    interpolate(work, work + NJ * knots, work + 2 * NJ * knots, knots, step, dt, n, q, qd, qdd);
    return C7_OK;
}
