/*
 * c7clik.c - closed-loop inverse kinematics of the cobot7 arm (see c7clik.h).
 *
 * Plain C99, libc/libm only, no globals, reentrant. Mirrors clik_rate_ref of
 * cobot7_env/motion/clik.py step by step (same formulas, same order of floating-point operations
 * where numpy's is known), so the two agree to rounding; tests/test_clik_fast.py checks it.
 */
#include "c7clik.h"
#include "c7geom.h"

#include <math.h>
#include <string.h>

#define NJ C7_NJ

/* det of a 6x6 matrix by LU with partial pivoting (what numpy.linalg.det does). */
static double det6(const double *A_in)
{
    double A[36], det = 1.0;
    int i, j, k;
    memcpy(A, A_in, sizeof A);
    C7_UNROLL
    for (k = 0; k < 6; ++k) {
        int piv = k;
        double amax = fabs(A[6 * k + k]);
        C7_UNROLL
        for (i = k + 1; i < 6; ++i) {
            if (fabs(A[6 * i + k]) > amax) {
                amax = fabs(A[6 * i + k]);
                piv = i;
            }
        }
        if (piv != k) {
            C7_UNROLL
            for (j = 0; j < 6; ++j) {
                double t = A[6 * k + j];
                A[6 * k + j] = A[6 * piv + j];
                A[6 * piv + j] = t;
            }
            det = -det;
        }
        det *= A[6 * k + k];
        if (A[6 * k + k] == 0.0) {
            return 0.0;
        }
        C7_UNROLL
        for (i = k + 1; i < 6; ++i) {
            double f = A[6 * i + k] / A[6 * k + k];
            C7_UNROLL
            for (j = k + 1; j < 6; ++j) {
                A[6 * i + j] -= f * A[6 * k + j];
            }
        }
    }
    return det;
}

/* Solve A x = b for symmetric positive definite 6x6 A (lower triangle read) by Cholesky. */
static int chol_solve6(const double *A, const double *b, double *x)
{
    double L[6 * 6];
    if (!c7_cholesky(A, 6, L)) {
        return C7_ERR_SOLVE;
    }
    c7_cholesky_solve(L, 6, b, x);
    return C7_OK;
}

/* JA = [J_T; Q^-1(eta_2) J_R], the analytic Jacobian of eq. (10), and eta = [p_E; eta_2] from
 * the pose T (4x4) and the geometric Jacobian J (6x7). */
static int analytic_jacobian(const double *T, const double *J, double *JA, double *eta)
{
    double Qi[9];
    int i, j;
    /* eta_2 = kinematics.rpy_from_rotation(R) (strict), then Q^-1(eta_2) of eq. (9). */
    if (c7_rpy_from_rotation(T, 4, eta + 3)) {
        return C7_ERR_SINGULAR_PITCH;
    }
    eta[0] = T[3]; eta[1] = T[7]; eta[2] = T[11];
    if (c7_rpy_rate_map(eta + 3, Qi)) {
        return C7_ERR_SINGULAR_PITCH;
    }
    memcpy(JA, J, 3 * NJ * sizeof(double));
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < NJ; ++j) {
            JA[NJ * (3 + i) + j] = Qi[3 * i] * J[NJ * 3 + j] + Qi[3 * i + 1] * J[NJ * 4 + j] +
                                   Qi[3 * i + 2] * J[NJ * 5 + j];
        }
    }
    return C7_OK;
}

/* v = eta_d_dot + K (eta_d - eta), the angle components of the error wrapped to (-pi, pi]. */
static void task_rate(const double *eta, const double *eta_d, const double *eta_d_dot,
                      const double *K, double *v)
{
    int i;
    for (i = 0; i < 6; ++i) {
        double e = eta_d[i] - eta[i];
        if (i >= 3) {
            e = c7_wrap_angle(e);
        }
        v[i] = eta_d_dot[i] + K[i] * e;
    }
}

/* z0 = alpha * grad phi of the joint mid-range objective (eq. 15-16), or 0 when it is off. */
static void null_space_rate(const double *opts, const double *q, double *z0)
{
    int j;
    if (opts[C7_CLIK_NULL] != 0.0 && opts[C7_CLIK_ALPHA] != 0.0) {
        const double *c = opts + C7_CLIK_C, *qmin = opts + C7_CLIK_QMIN, *qmax = opts + C7_CLIK_QMAX;
        for (j = 0; j < NJ; ++j) {
            double rng = qmax[j] - qmin[j];
            double x = (q[j] - 0.5 * (qmin[j] + qmax[j])) / rng;
            z0[j] = opts[C7_CLIK_ALPHA] * (-c[j] * x / rng);
        }
    } else {
        for (j = 0; j < NJ; ++j) {
            z0[j] = 0.0;
        }
    }
}

/* JWi = JA W^-1 (JA when W = I) and A = JWi JA^T, damped as in eq. (12): returns lambda^2
 * (0 when the manipulability w = sqrt(det(JA JA^T)) is at least w0). */
static double damped_system(const double *JA, const double *opts, double *JWi, double *A)
{
    const double *Wi = opts + C7_CLIK_WINV;
    const int has_w = opts[C7_CLIK_HAS_W] != 0.0;
    double G[36], w, lam2 = 0.0;
    int i, j, k;
    if (has_w) {
        for (i = 0; i < 6; ++i) {
            for (j = 0; j < NJ; ++j) {
                double s = 0.0;
                for (k = 0; k < NJ; ++k) {
                    s += JA[NJ * i + k] * Wi[NJ * k + j];
                }
                JWi[NJ * i + j] = s;
            }
        }
    } else {
        memcpy(JWi, JA, 6 * NJ * sizeof(double));
    }
    for (i = 0; i < 6; ++i) {
        for (j = 0; j < 6; ++j) {
            double s = 0.0, g = 0.0;
            for (k = 0; k < NJ; ++k) {
                s += JWi[NJ * i + k] * JA[NJ * j + k];
            }
            A[6 * i + j] = s;
            if (has_w) { /* J J^T: the manipulability's matrix when A is weighted (else A) */
                for (k = 0; k < NJ; ++k) {
                    g += JA[NJ * i + k] * JA[NJ * j + k];
                }
                G[6 * i + j] = g;
            }
        }
    }
    w = det6(has_w ? G : A);
    w = sqrt(w > 0.0 ? w : 0.0);
    if (w < opts[C7_CLIK_DLS_W0]) {
        double t = 1.0 - w / opts[C7_CLIK_DLS_W0];
        lam2 = (opts[C7_CLIK_DLS_LAM] * opts[C7_CLIK_DLS_LAM]) * (t * t);
        for (i = 0; i < 6; ++i) {
            A[6 * i + i] += lam2;
        }
    }
    return lam2;
}

/* qdot = z0 + JWi^T A^-1 (v - JA z0), the last line of eq. (19). */
static int projected_rate(const double *JA, const double *JWi, const double *A, const double *v,
                          const double *z0, double *qdot)
{
    double r[6], y[6];
    int i, j, k, rc;
    for (i = 0; i < 6; ++i) {
        double s = 0.0;
        for (k = 0; k < NJ; ++k) {
            s += JA[NJ * i + k] * z0[k];
        }
        r[i] = v[i] - s;
    }
    if ((rc = chol_solve6(A, r, y)) != C7_OK) {
        return rc;
    }
    for (j = 0; j < NJ; ++j) {
        double s = 0.0;
        for (i = 0; i < 6; ++i) {
            s += JWi[NJ * i + j] * y[i];
        }
        qdot[j] = z0[j] + s;
    }
    return C7_OK;
}

int c7_clik_rate(const double *p, const double *q, const double *eta_d, const double *eta_d_dot,
                 const double *opts, double *qdot, double *lam2_out)
{
    double T[16], J[6 * NJ], JA[6 * NJ], JWi[6 * NJ], A[36], eta[6], v[6], z0[NJ], lam2;
    int rc;

    if (!p || !q || !eta_d || !eta_d_dot || !opts || !qdot) {
        return C7_ERR_NULL;
    }
    if ((rc = c7_fk_jacobian(p, q, T, J)) != C7_OK ||
        (rc = analytic_jacobian(T, J, JA, eta)) != C7_OK) {
        return rc;
    }
    task_rate(eta, eta_d, eta_d_dot, opts + C7_CLIK_K, v);
    null_space_rate(opts, q, z0);
    lam2 = damped_system(JA, opts, JWi, A);
    if ((rc = projected_rate(JA, JWi, A, v, z0, qdot)) != C7_OK) {
        return rc;
    }
    if (lam2_out) {
        *lam2_out = lam2;
    }
    return C7_OK;
}

int c7_clik_rk4_step(const double *p, const double *q, const double *eta_d,
                     const double *eta_d_dot, const double *opts, double dt, double *q_out,
                     double *qdot_out, double *lam2)
{
    double q0[NJ], qs[NJ], k1[NJ], k2[NJ], k3[NJ], k4[NJ];
    const double h = 0.5 * dt;
    int i, rc;
    if (!q || !eta_d || !eta_d_dot || !q_out || !qdot_out) {
        return C7_ERR_NULL;
    }
    memcpy(q0, q, sizeof q0);
    /* Same operations as ik.clik: q + 0.5 * dt * k, q + dt / 6.0 * (k1 + 2 k2 + 2 k3 + k4). */
    if ((rc = c7_clik_rate(p, q0, eta_d, eta_d_dot, opts, k1, lam2)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < NJ; ++i) {
        qs[i] = q0[i] + h * k1[i];
    }
    if (!c7_all_finite(qs, NJ)) {
        return C7_ERR_NONFINITE;
    }
    if ((rc = c7_clik_rate(p, qs, eta_d + 6, eta_d_dot + 6, opts, k2, NULL)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < NJ; ++i) {
        qs[i] = q0[i] + h * k2[i];
    }
    if (!c7_all_finite(qs, NJ)) {
        return C7_ERR_NONFINITE;
    }
    if ((rc = c7_clik_rate(p, qs, eta_d + 6, eta_d_dot + 6, opts, k3, NULL)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < NJ; ++i) {
        qs[i] = q0[i] + dt * k3[i];
    }
    if (!c7_all_finite(qs, NJ)) {
        return C7_ERR_NONFINITE;
    }
    if ((rc = c7_clik_rate(p, qs, eta_d + 12, eta_d_dot + 12, opts, k4, NULL)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < NJ; ++i) {
        q_out[i] = q0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        qdot_out[i] = k1[i];
    }
    return C7_OK;
}

long c7_clik_run(const double *p, const double *q0, const double *eta_d, const double *eta_d_dot,
                 const double *opts, double dt, long n, double *Q, double *QD, double *lam2)
{
    long k;
    memcpy(Q, q0, NJ * sizeof(double));
    for (k = 0; k < n; ++k) {
        const double *q = Q + NJ * k;
        /* a non-finite start is the Python binding's input error for a single step */
        if (!c7_all_finite(q, NJ) || c7_clik_rk4_step(p, q, eta_d + 18 * k, eta_d_dot + 18 * k, opts,
                                                      dt, Q + NJ * (k + 1), QD + NJ * k,
                                                      lam2 + k) != C7_OK) {
            return k;
        }
    }
    return n;
}
