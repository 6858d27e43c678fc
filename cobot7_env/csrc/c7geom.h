/*
 * c7geom.h - the orientation formulas that the C code shares: Z-Y-X angles of a rotation matrix,
 * the map from angular velocity to their rates, angle wrapping, the pitch-singularity
 * tolerance, the 3-vector helpers of the dynamics core, and the Cholesky solver of the dynamics
 * (M qdd = ..., eq. 20) and of CLIK's 6x6 system (eq. 12).
 *
 * Header-only (static inline), plain C99 (math.h, stdint.h, string.h), so that the Python
 * extension (c7clik.c, _c7module.c) and the FMU (fmu/Cobot7Dynamics/model.c, which ships this
 * file in sources/) compile the one copy. The Python homes are cobot7_env/model/kinematics.py: rpy_from_rotation,
 * wrap_angle and PITCH_SINGULARITY_TOL; tests/model/test_core.py compares them through _c7.
 */
#ifndef C7GEOM_H
#define C7GEOM_H

#include <math.h>
#include <stdint.h>
#include <string.h>

/* cos(theta) below which the Z-Y-X angles are singular (theta = +-pi/2, gimbal lock, where
 * Q(eta_2) of eq. (8) loses rank); kinematics.PITCH_SINGULARITY_TOL must equal it (tested). */
#define C7_PITCH_SINGULARITY_TOL 1e-6

#define C7_PI 3.141592653589793

/* eta2 = [psi, theta, phi], R = Rz(psi) Ry(theta) Rx(phi), of a rotation matrix R stored
 * row-major with row stride rs (3 for a 3x3 array, 4 for the rotation block of a 4x4 pose):
 * R[i][j] = R[rs * i + j]. theta in [-pi/2, pi/2], psi and phi in (-pi, pi].
 * Returns 1 at the singularity (cos theta < C7_PITCH_SINGULARITY_TOL), where psi and phi are not
 * separately defined and phi = 0 is chosen (kinematics.rpy_from_rotation(strict=False)); else 0.
 * The same operations in the same order as kinematics.py, so the two agree to the bit. */
static inline int c7_rpy_from_rotation(const double *R, int rs, double *eta2)
{
    const double cth = hypot(R[0], R[rs]);
    eta2[1] = atan2(-R[2 * rs], cth);
    if (cth < C7_PITCH_SINGULARITY_TOL) {
        eta2[0] = atan2(-R[1], R[rs + 1]);
        eta2[2] = 0.0;
        return 1;
    }
    eta2[0] = atan2(R[rs], R[0]);
    eta2[2] = atan2(R[2 * rs + 1], R[2 * rs + 2]);
    return 0;
}

/* Qi = Q^-1(eta_2) of eq. (9), 3x3 row-major: eta_2_dot = Qi omega for the Z-Y-X angles
 * eta_2 = [psi, theta, phi] (the rotation rows of the analytic Jacobian of eq. (10) are
 * Qi J_R). Returns 1, Qi unset, at the singular pitch (|cos theta| < C7_PITCH_SINGULARITY_TOL). */
static inline int c7_rpy_rate_map(const double *eta2, double *Qi)
{
    const double cos_t = cos(eta2[1]);
    double cps, sps, tth;
    if (fabs(cos_t) < C7_PITCH_SINGULARITY_TOL) {
        return 1;
    }
    cps = cos(eta2[0]);
    sps = sin(eta2[0]);
    tth = tan(eta2[1]);
    Qi[0] = cps * tth; Qi[1] = sps * tth; Qi[2] = 1.0;
    Qi[3] = -sps;      Qi[4] = cps;       Qi[5] = 0.0;
    Qi[6] = cps / cos_t; Qi[7] = sps / cos_t; Qi[8] = 0.0;
    return 0;
}

/* Unroll the next loop (over the joints or the 6 task coordinates) completely: GCC's and clang's
 * pragma; other compilers just run the loop. The dynamics and CLIK are bound by instructions and
 * branches, and their triangular loops (Cholesky, CRBA, composite bodies, LU), whose trip counts
 * vary, take a tenth less time unrolled (c7dyn.c's RK4 tick). The same operations in the same
 * order: the same bits. */
#if defined(__GNUC__)
#define C7_UNROLL _Pragma("GCC unroll 8")
#else
#define C7_UNROLL
#endif

/* ---- 3-vector / 3x3 helpers of the dynamics core (c7dyn.c) and its derivatives (c7deriv.c): one
 * copy, so that c7deriv's tangents use the operations of the pass they differentiate. ---- */

static inline void c7_cross3(const double *a, const double *b, double *c)
{
    double c0 = a[1] * b[2] - a[2] * b[1];
    double c1 = a[2] * b[0] - a[0] * b[2];
    double c2 = a[0] * b[1] - a[1] * b[0];
    c[0] = c0;
    c[1] = c1;
    c[2] = c2;
}

static inline double c7_dot3(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline void c7_sub3(const double *a, const double *b, double *c)
{
    c[0] = a[0] - b[0];
    c[1] = a[1] - b[1];
    c[2] = a[2] - b[2];
}

/* c = A b, A 3x3 row-major */
static inline void c7_matvec3(const double *A, const double *b, double *c)
{
    double c0 = A[0] * b[0] + A[1] * b[1] + A[2] * b[2];
    double c1 = A[3] * b[0] + A[4] * b[1] + A[5] * b[2];
    double c2 = A[6] * b[0] + A[7] * b[1] + A[8] * b[2];
    c[0] = c0;
    c[1] = c1;
    c[2] = c2;
}

/* numpy's float remainder (np.mod, npy_divmod): the result has the sign of b. */
static inline double c7_np_mod(double a, double b)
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

/* x wrapped to (-pi, pi] as kinematics.wrap_angle does: pi - mod(pi - x, 2 pi). */
static inline double c7_wrap_angle(double x)
{
    return C7_PI - c7_np_mod(C7_PI - x, 2.0 * C7_PI);
}

/* 1 if x is finite: tested on the bits (NaN and +-inf have all exponent bits set), because
 * -ffast-math (-ffinite-math-only) lets the compiler fold isfinite(x) to 1. */
static inline int c7_isfinite_bits(double x)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof(bits));
    return (bits & UINT64_C(0x7ff0000000000000)) != UINT64_C(0x7ff0000000000000);
}

/* 1 if the n values at x are all finite (the C core's overflow checks); 0 otherwise. */
static inline int c7_all_finite(const double *x, long n)
{
    long i;
    for (i = 0; i < n; ++i) {
        if (!c7_isfinite_bits(x[i])) {
            return 0;
        }
    }
    return 1;
}

/* ---- Cholesky: the one copy (c7dyn.c's forward dynamics, c7deriv.c's derivatives, c7clik.c) */

/* Largest n of c7_cholesky (the 7 joints). */
#define C7_CHOL_MAX 7

/* A = L L^T for the symmetric positive definite n x n matrix A (row-major, lower triangle read,
 * n <= C7_CHOL_MAX): L row-major n x n, its lower triangle and diagonal written (the rest not
 * touched). Returns 0 if A is not positive definite (a pivot not > 0 or not finite), else 1.
 * Inlined with a constant n, its loops unroll as the fixed-size copies did: the same operations
 * in the same order, so the same bits. */
static inline int c7_cholesky(const double *A, int n, double *L)
{
    int i, j, k;
    C7_UNROLL
    for (j = 0; j < n; ++j) {
        double s = A[n * j + j];
        C7_UNROLL
        for (k = 0; k < j; ++k) {
            s -= L[n * j + k] * L[n * j + k];
        }
        if (!(s > 0.0) || !c7_isfinite_bits(s)) {
            return 0;
        }
        L[n * j + j] = sqrt(s);
        C7_UNROLL
        for (i = j + 1; i < n; ++i) {
            double t = A[n * i + j];
            C7_UNROLL
            for (k = 0; k < j; ++k) {
                t -= L[n * i + k] * L[n * j + k];
            }
            L[n * i + j] = t / L[n * j + j];
        }
    }
    return 1;
}

/* x = A^{-1} b from L of c7_cholesky(A): L y = b forward, then L^T x = y back; x may alias b. */
static inline void c7_cholesky_solve(const double *L, int n, const double *b, double *x)
{
    double y[C7_CHOL_MAX];
    int i, k;
    C7_UNROLL
    for (i = 0; i < n; ++i) {
        double t = b[i];
        C7_UNROLL
        for (k = 0; k < i; ++k) {
            t -= L[n * i + k] * y[k];
        }
        y[i] = t / L[n * i + i];
    }
    C7_UNROLL
    for (i = n - 1; i >= 0; --i) {
        double t = y[i];
        C7_UNROLL
        for (k = i + 1; k < n; ++k) {
            t -= L[n * k + i] * x[k];
        }
        x[i] = t / L[n * i + i];
    }
}

#endif /* C7GEOM_H */
