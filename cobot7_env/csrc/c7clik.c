/*
 * c7clik.c - closed-loop inverse kinematics of the cobot7 arm (see c7clik.h).
 *
 * Plain C99, libc/libm only, no globals, reentrant. Mirrors cobot7_env/ik.py:clik_rate_ref step
 * by step (same formulas, same order of floating-point operations where numpy's is known), so
 * the two agree to rounding; tests/test_clik_fast.py checks it.
 */
#include "c7clik.h"

#include <math.h>
#include <string.h>

#define NJ C7_NJ
#define C7_PI 3.141592653589793

/* numpy's float remainder (np.mod, npy_divmod): the result has the sign of b. */
static double np_mod(double a, double b)
{
    double m = fmod(a, b);
    if (m != 0.0) {
        if ((b < 0.0) != (m < 0.0)) {
            m += b;
        }
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

/* Wrap to (-pi, pi] exactly as kinematics.wrap_angle / ik.pose_error do. */
static double wrap_angle(double x)
{
    return C7_PI - np_mod(C7_PI - x, 2.0 * C7_PI);
}

/* det of a 6x6 matrix by LU with partial pivoting (what numpy.linalg.det does). */
static double det6(const double *A_in)
{
    double A[36], det = 1.0;
    int i, j, k;
    memcpy(A, A_in, sizeof A);
    for (k = 0; k < 6; ++k) {
        int piv = k;
        double amax = fabs(A[6 * k + k]);
        for (i = k + 1; i < 6; ++i) {
            if (fabs(A[6 * i + k]) > amax) {
                amax = fabs(A[6 * i + k]);
                piv = i;
            }
        }
        if (piv != k) {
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
        for (i = k + 1; i < 6; ++i) {
            double f = A[6 * i + k] / A[6 * k + k];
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
    double L[6][6], y[6];
    int i, j, k;
    for (j = 0; j < 6; ++j) {
        double s = A[6 * j + j];
        for (k = 0; k < j; ++k) {
            s -= L[j][k] * L[j][k];
        }
        if (!(s > 0.0) || !isfinite(s)) {
            return C7_ERR_SOLVE;
        }
        L[j][j] = sqrt(s);
        for (i = j + 1; i < 6; ++i) {
            double t = A[6 * i + j];
            for (k = 0; k < j; ++k) {
                t -= L[i][k] * L[j][k];
            }
            L[i][j] = t / L[j][j];
        }
    }
    for (i = 0; i < 6; ++i) {
        double t = b[i];
        for (k = 0; k < i; ++k) {
            t -= L[i][k] * y[k];
        }
        y[i] = t / L[i][i];
    }
    for (i = 5; i >= 0; --i) {
        double t = y[i];
        for (k = i + 1; k < 6; ++k) {
            t -= L[k][i] * x[k];
        }
        x[i] = t / L[i][i];
    }
    return C7_OK;
}

int c7_clik_rate(const double *p, const double *q, const double *eta_d, const double *eta_d_dot,
                 const double *opts, double *qdot, double *lam2_out)
{
    double T[16], J[6 * NJ], JA[6 * NJ], JWi[6 * NJ], A[36], G[36];
    double eta[6], v[6], z0[NJ], r[6], y[6];
    double cth, theta, psi, phi, cos_t, cps, sps, tth, Qi[9], w, lam2 = 0.0;
    const double *K = opts + C7_CLIK_K, *Wi = opts + C7_CLIK_WINV;
    const int has_w = opts[C7_CLIK_HAS_W] != 0.0;
    int i, j, k, rc;

    if (!p || !q || !eta_d || !eta_d_dot || !opts || !qdot) {
        return C7_ERR_NULL;
    }
    if ((rc = c7_fk(p, q, T)) != C7_OK || (rc = c7_jacobian(p, q, J)) != C7_OK) {
        return rc;
    }

    /* eta_2 = rpy_from_rotation(R) (kinematics.py), then Q^-1(eta_2) of eq. (9). */
    cth = hypot(T[0], T[4]);
    if (cth < C7_PITCH_SINGULARITY_TOL) {
        return C7_ERR_SINGULAR_PITCH;
    }
    theta = atan2(-T[8], cth);
    psi = atan2(T[4], T[0]);
    phi = atan2(T[9], T[10]);
    cos_t = cos(theta);
    if (fabs(cos_t) < C7_PITCH_SINGULARITY_TOL) {
        return C7_ERR_SINGULAR_PITCH;
    }
    cps = cos(psi);
    sps = sin(psi);
    tth = tan(theta);
    Qi[0] = cps * tth; Qi[1] = sps * tth; Qi[2] = 1.0;
    Qi[3] = -sps;      Qi[4] = cps;       Qi[5] = 0.0;
    Qi[6] = cps / cos_t; Qi[7] = sps / cos_t; Qi[8] = 0.0;

    /* Analytic Jacobian, eq. (10): JA = [J_T; Q^-1 J_R]. */
    memcpy(JA, J, 3 * NJ * sizeof(double));
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < NJ; ++j) {
            JA[NJ * (3 + i) + j] = Qi[3 * i] * J[NJ * 3 + j] + Qi[3 * i + 1] * J[NJ * 4 + j] +
                                   Qi[3 * i + 2] * J[NJ * 5 + j];
        }
    }

    /* v = eta_d_dot + K (eta_d - eta), angles wrapped. */
    eta[0] = T[3]; eta[1] = T[7]; eta[2] = T[11];
    eta[3] = psi; eta[4] = theta; eta[5] = phi;
    for (i = 0; i < 6; ++i) {
        double e = eta_d[i] - eta[i];
        if (i >= 3) {
            e = wrap_angle(e);
        }
        v[i] = eta_d_dot[i] + K[i] * e;
    }

    /* z0 = alpha * grad phi (eq. 15-16), or 0. */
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

    /* JWi = J W^-1; A = JWi J^T; w from det(J J^T). */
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
        memcpy(JWi, JA, sizeof JWi);
    }
    for (i = 0; i < 6; ++i) {
        for (j = 0; j < 6; ++j) {
            double s = 0.0, g = 0.0;
            for (k = 0; k < NJ; ++k) {
                s += JWi[NJ * i + k] * JA[NJ * j + k];
                g += JA[NJ * i + k] * JA[NJ * j + k];
            }
            A[6 * i + j] = s;
            G[6 * i + j] = g;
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

    /* qdot = z0 + JWi^T A^-1 (v - J z0). */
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
    if (lam2_out) {
        *lam2_out = lam2;
    }
    return C7_OK;
}

static int all_finite(const double *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) {
            return 0;
        }
    }
    return 1;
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
    if (!all_finite(qs, NJ)) {
        return C7_ERR_NONFINITE;
    }
    if ((rc = c7_clik_rate(p, qs, eta_d + 6, eta_d_dot + 6, opts, k2, NULL)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < NJ; ++i) {
        qs[i] = q0[i] + h * k2[i];
    }
    if (!all_finite(qs, NJ)) {
        return C7_ERR_NONFINITE;
    }
    if ((rc = c7_clik_rate(p, qs, eta_d + 6, eta_d_dot + 6, opts, k3, NULL)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < NJ; ++i) {
        qs[i] = q0[i] + dt * k3[i];
    }
    if (!all_finite(qs, NJ)) {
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
