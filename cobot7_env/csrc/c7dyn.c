/*
 * c7dyn.c - rigid-body kinematics and dynamics of the cobot7 7-DOF arm (see c7dyn.h).
 *
 * Plain C99, libc/libm only, no globals, reentrant. All quantities are expressed in the base
 * frame 0 ("world"). Indices: frame f = 0..7; link l = 0..6 (the paper's link l+1) is attached
 * to frame l+1 and is moved by joint l, whose axis is z_l (the z axis of frame l) through o_l.
 */
#include "c7dyn.h"
#include "c7geom.h"

#include <math.h>
#include <string.h>

/* A function to copy into each caller, so that each copy is specialised to its constant
 * arguments (rnea_k's tr = NULL: the RK4 tick pays nothing for c7_rnea_pass's trace; otherwise
 * 1% more instructions per tick). GCC's and clang's attribute; other compilers may or may not. */
#if defined(__GNUC__)
#define C7_ALWAYS_INLINE static inline __attribute__((always_inline))
#else
#define C7_ALWAYS_INLINE static inline
#endif

/* ---- small 3x3 helpers (the 3-vector ones are c7geom.h's) ------------------------------ */

static void matmul3(const double *A, const double *B, double *C)
{
    int i, j;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
        }
    }
}

/* I += m (r.r E - r r^T), the parallel-axis shift of a mass m at offset r */
static void add_shift(double *I, double m, const double *r)
{
    double rr = c7_dot3(r, r);
    int i, j;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            I[3 * i + j] += m * ((i == j ? rr : 0.0) - r[i] * r[j]);
        }
    }
}

/* ---- forward kinematics ------------------------------------------------------------------ */

/* cos and sin of the DH twists alpha_i: constants of p, so an RK4 step computes them once for its
 * four forward-dynamics evaluations (7 sin/cos pairs instead of 28; the same values). */
typedef struct {
    double ca[C7_NJ], sa[C7_NJ];
} c7_twists;

static void twists(const double *p, c7_twists *tw)
{
    int f;
    for (f = 0; f < C7_NJ; ++f) {
        tw->ca[f] = cos(p[C7_P_ALPHA + f]);
        tw->sa[f] = sin(p[C7_P_ALPHA + f]);
    }
}

/* The frames R, o, z (eqs. 1-2) with the twists tw: all that the kinematics functions need. */
static void frames_tw(const double *p, const c7_twists *tw, const double *q, c7_kin *K)
{
    int f;

    memset(K->R[0], 0, 9 * sizeof(double));
    K->R[0][0] = K->R[0][4] = K->R[0][8] = 1.0;
    K->o[0][0] = K->o[0][1] = K->o[0][2] = 0.0;
    K->z[0][0] = 0.0;
    K->z[0][1] = 0.0;
    K->z[0][2] = 1.0;
    for (f = 1; f <= C7_NJ; ++f) {
        double ct = cos(q[f - 1]), st = sin(q[f - 1]);
        double ca = tw->ca[f - 1], sa = tw->sa[f - 1];
        double a = p[C7_P_A + f - 1], d = p[C7_P_D + f - 1];
        double A[9];
        double t[3], rt[3];
        A[0] = ct;  A[1] = -st * ca; A[2] = st * sa;
        A[3] = st;  A[4] = ct * ca;  A[5] = -ct * sa;
        A[6] = 0.0; A[7] = sa;       A[8] = ca;
        t[0] = a * ct;
        t[1] = a * st;
        t[2] = d;
        matmul3(K->R[f - 1], A, K->R[f]);
        c7_matvec3(K->R[f - 1], t, rt);
        K->o[f][0] = K->o[f - 1][0] + rt[0];
        K->o[f][1] = K->o[f - 1][1] + rt[1];
        K->o[f][2] = K->o[f - 1][2] + rt[2];
        K->z[f][0] = K->R[f][2];
        K->z[f][1] = K->R[f][5];
        K->z[f][2] = K->R[f][8];
    }
}

/* The frames, then each link's centre of mass and world-axes inertia (the dynamics' needs). */
static void kinematics_tw(const double *p, const c7_twists *tw, const double *q, c7_kin *K)
{
    int l, i, j, k;
    frames_tw(p, tw, q, K);
    for (l = 0; l < C7_NJ; ++l) {
        const double *R = K->R[l + 1];
        const double *I = p + C7_P_INERTIA + 9 * l;
        double RI[9], rc[3];
        c7_matvec3(R, p + C7_P_COM + 3 * l, rc);
        K->pc[l][0] = K->o[l + 1][0] + rc[0];
        K->pc[l][1] = K->o[l + 1][1] + rc[1];
        K->pc[l][2] = K->o[l + 1][2] + rc[2];
        matmul3(R, I, RI);
        for (i = 0; i < 3; ++i) {       /* Ic = R I R^T */
            for (j = 0; j < 3; ++j) {
                double s = 0.0;
                for (k = 0; k < 3; ++k) {
                    s += RI[3 * i + k] * R[3 * j + k];
                }
                K->Ic[l][3 * i + j] = s;
            }
        }
    }
}

static void kinematics(const double *p, const double *q, c7_kin *K)
{
    c7_twists tw;
    twists(p, &tw);
    kinematics_tw(p, &tw, q, K);
}

static void frames_only(const double *p, const double *q, c7_kin *K)
{
    c7_twists tw;
    twists(p, &tw);
    frames_tw(p, &tw, q, K);
}

/* Composite bodies: mc[l], cc[l], Icc[l] = mass, centre of mass and inertia (about cc[l],
 * world axes) of links l..6. Index 7 is the empty body. Icc may be NULL. */
static void composite(const double *p, const c7_kin *K, double *mc, double (*cc)[3],
                      double (*Icc)[9])
{
    int l, i;
    mc[C7_NJ] = 0.0;
    cc[C7_NJ][0] = cc[C7_NJ][1] = cc[C7_NJ][2] = 0.0;
    if (Icc) {
        memset(Icc[C7_NJ], 0, 9 * sizeof(double));
    }
    C7_UNROLL
    for (l = C7_NJ - 1; l >= 0; --l) {
        double m = p[C7_P_MASS + l];
        mc[l] = m + mc[l + 1];
        for (i = 0; i < 3; ++i) {
            cc[l][i] = mc[l] != 0.0 ? (m * K->pc[l][i] + mc[l + 1] * cc[l + 1][i]) / mc[l]
                                    : K->pc[l][i];
        }
        if (Icc) {
            double r[3];
            for (i = 0; i < 9; ++i) {
                Icc[l][i] = K->Ic[l][i] + Icc[l + 1][i];
            }
            c7_sub3(K->pc[l], cc[l], r);
            add_shift(Icc[l], m, r);
            c7_sub3(cc[l + 1], cc[l], r);
            add_shift(Icc[l], mc[l + 1], r);
        }
    }
}

/* ---- dynamics kernels on precomputed kinematics ------------------------------------------- */

/* Composite-rigid-body algorithm. Column j: the bodies j..6 turning about z_j at unit rate have
 * linear momentum h = mc (z_j x (cc - o_j)) and angular momentum about cc Icc z_j; M_ij is that
 * momentum's moment about o_i projected on z_i (i <= j). Equals eq. (21). */
static void crba_k(const double *p, const c7_kin *K, double *M)
{
    double mc[C7_NJ + 1], cc[C7_NJ + 1][3], Icc[C7_NJ + 1][9];
    int i, j;
    composite(p, K, mc, cc, Icc);
    C7_UNROLL
    for (j = 0; j < C7_NJ; ++j) {
        double r[3], h[3], L[3];
        c7_sub3(cc[j], K->o[j], r);
        c7_cross3(K->z[j], r, h);
        h[0] *= mc[j];
        h[1] *= mc[j];
        h[2] *= mc[j];
        c7_matvec3(Icc[j], K->z[j], L);
        C7_UNROLL
        for (i = 0; i <= j; ++i) {
            double ri[3], n[3];
            c7_sub3(cc[j], K->o[i], ri);
            c7_cross3(ri, h, n);
            n[0] += L[0];
            n[1] += L[1];
            n[2] += L[2];
            M[C7_NJ * i + j] = c7_dot3(K->z[i], n);
            M[C7_NJ * j + i] = M[C7_NJ * i + j];
        }
        /* the reflected rotor inertia (0 without drives: M_jj + 0 is M_jj, bit for bit) */
        M[C7_NJ * j + j] += p[C7_P_ARMATURE + j];
    }
}

/* Recursive Newton-Euler in world coordinates; gravity enters as a base acceleration -g0.
 * If with_gravity is 0 the gravity term is left out. Adds b .* qd. tr (may be NULL) receives
 * the intermediates (c7_rnea_trace); they change nothing of the computation. */
C7_ALWAYS_INLINE void rnea_k(const double *p, const c7_kin *K, const double *qd, const double *qdd,
                   int with_gravity, double *tau, c7_rnea_trace *tr)
{
    double F[C7_NJ][3], N[C7_NJ][3];
    double w[3] = {0.0, 0.0, 0.0}, wd[3] = {0.0, 0.0, 0.0}, ao[3];
    double fn[3] = {0.0, 0.0, 0.0}, nn[3] = {0.0, 0.0, 0.0};
    int f, l, i;
    const double *g0 = p + C7_P_GRAVITY;

    for (i = 0; i < 3; ++i) {
        ao[i] = with_gravity ? -g0[i] : 0.0;
    }
    for (f = 1; f <= C7_NJ; ++f) {
        const double *z = K->z[f - 1];
        double wz[3], d[3], t[3], t2[3], rc[3], ac[3], Iw[3];
        l = f - 1;
        /* wd = wd_prev + z qdd + w_prev x z qd ; w = w_prev + z qd */
        c7_cross3(w, z, wz);
        for (i = 0; i < 3; ++i) {
            wd[i] += z[i] * qdd[l] + wz[i] * qd[l];
            w[i] += z[i] * qd[l];
        }
        /* origin acceleration */
        c7_sub3(K->o[f], K->o[f - 1], d);
        c7_cross3(wd, d, t);
        c7_cross3(w, d, t2);
        c7_cross3(w, t2, t2);
        for (i = 0; i < 3; ++i) {
            ao[i] += t[i] + t2[i];
        }
        /* centre-of-mass acceleration */
        c7_sub3(K->pc[l], K->o[f], rc);
        c7_cross3(wd, rc, t);
        c7_cross3(w, rc, t2);
        c7_cross3(w, t2, t2);
        for (i = 0; i < 3; ++i) {
            ac[i] = ao[i] + t[i] + t2[i];
            F[l][i] = p[C7_P_MASS + l] * ac[i];
        }
        /* Euler: N = Ic wd + w x Ic w */
        c7_matvec3(K->Ic[l], wd, N[l]);
        c7_matvec3(K->Ic[l], w, Iw);
        c7_cross3(w, Iw, t);
        for (i = 0; i < 3; ++i) {
            N[l][i] += t[i];
        }
        if (tr) {
            memcpy(tr->wz[l], wz, sizeof wz);
            memcpy(tr->w[l], w, sizeof w);
            memcpy(tr->wd[l], wd, sizeof wd);
            memcpy(tr->F[l], F[l], sizeof F[l]);
            memcpy(tr->N[l], N[l], sizeof N[l]);
            memcpy(tr->Iw[l], Iw, sizeof Iw);
        }
    }
    /* backward: force f and moment n about o_{f-1} transmitted through joint f-1 */
    for (f = C7_NJ; f >= 1; --f) {
        double r[3], d[3], t[3], t2[3], nl[3];
        l = f - 1;
        if (tr) {
            memcpy(tr->fc[l], fn, sizeof fn);
        }
        c7_sub3(K->pc[l], K->o[f - 1], r);
        c7_sub3(K->o[f], K->o[f - 1], d);
        c7_cross3(r, F[l], t);
        c7_cross3(d, fn, t2);
        for (i = 0; i < 3; ++i) {
            nl[i] = N[l][i] + t[i] + nn[i] + t2[i];
            fn[i] += F[l][i];
            nn[i] = nl[i];
        }
        if (tr) {
            memcpy(tr->nl[l], nl, sizeof nl);
        }
        tau[l] = c7_dot3(K->z[f - 1], nl) + p[C7_P_DAMPING + l] * qd[l];
        /* the rotor's inertia and the gear's Coulomb friction, smoothed (docs/model.md#drives);
         * skipped where zero, so that a model without drives keeps its bits and its speed */
        if (p[C7_P_ARMATURE + l] != 0.0) {
            tau[l] += p[C7_P_ARMATURE + l] * qdd[l];
        }
        if (p[C7_P_COULOMB + l] != 0.0) {
            tau[l] += p[C7_P_COULOMB + l] * tanh(qd[l] / p[C7_P_VEPS]);
        }
    }
}

/* rnea_k without the trace (its copy with tr = NULL, C7_ALWAYS_INLINE). */
static void rnea_plain(const double *p, const c7_kin *K, const double *qd, const double *qdd,
                       double *tau)
{
    rnea_k(p, K, qd, qdd, 1, tau, NULL);
}

/* Solve A x = b for symmetric positive definite 7x7 A by Cholesky; x may alias b. */
static int chol_solve7(const double *A, const double *b, double *x)
{
    double L[C7_NJ * C7_NJ];
    if (!c7_cholesky(A, C7_NJ, L)) {
        return C7_ERR_NOT_PD;
    }
    c7_cholesky_solve(L, C7_NJ, b, x);
    return C7_OK;
}

/* qdd of eq. (20) from the kinematics K and M = M(q) of q (the RNEA's bias, then Cholesky). */
static int fd_at(const double *p, const c7_kin *K, const double *M, const double *qd,
                 const double *tau, double *qdd)
{
    double bias[C7_NJ], zero[C7_NJ] = {0.0};
    int i;
    rnea_plain(p, K, qd, zero, bias);
    for (i = 0; i < C7_NJ; ++i) {
        bias[i] = tau[i] - bias[i];
    }
    return chol_solve7(M, bias, qdd);
}

static int fd_q(const double *p, const c7_twists *tw, const double *q, const double *qd,
                const double *tau, double *qdd)
{
    c7_kin K;
    double M[C7_NJ * C7_NJ];
    kinematics_tw(p, tw, q, &K);
    crba_k(p, &K, M);
    return fd_at(p, &K, M, qd, tau, qdd);
}

/* ---- public API ---------------------------------------------------------------------------- */

/* Tf (4x4) = T_f^0, the pose of frame f. */
static void pose_k(const c7_kin *K, int f, double *Tf)
{
    int i;
    for (i = 0; i < 3; ++i) {
        Tf[4 * i + 0] = K->R[f][3 * i + 0];
        Tf[4 * i + 1] = K->R[f][3 * i + 1];
        Tf[4 * i + 2] = K->R[f][3 * i + 2];
        Tf[4 * i + 3] = K->o[f][i];
    }
    Tf[12] = Tf[13] = Tf[14] = 0.0;
    Tf[15] = 1.0;
}

int c7_frames(const double *p, const double *q, double *T)
{
    c7_kin K;
    int f;
    if (!p || !q || !T) {
        return C7_ERR_NULL;
    }
    frames_only(p, q, &K);
    for (f = 0; f <= C7_NJ; ++f) {
        pose_k(&K, f, T + 16 * f);
    }
    return C7_OK;
}

int c7_fk(const double *p, const double *q, double *T7)
{
    double T[8 * 16];
    int rc = c7_frames(p, q, T7 ? T : NULL);
    if (rc == C7_OK) {
        memcpy(T7, T + 16 * C7_NJ, 16 * sizeof(double));
    }
    return rc;
}

/* J (6x7) of the frame-7 origin from the frames, eqs. (6)-(7). */
static void jacobian_k(const c7_kin *K, double *J)
{
    int j, i;
    for (j = 0; j < C7_NJ; ++j) {
        double r[3], v[3];
        c7_sub3(K->o[C7_NJ], K->o[j], r);
        c7_cross3(K->z[j], r, v);
        for (i = 0; i < 3; ++i) {
            J[C7_NJ * i + j] = v[i];
            J[C7_NJ * (i + 3) + j] = K->z[j][i];
        }
    }
}

int c7_jacobian(const double *p, const double *q, double *J)
{
    c7_kin K;
    if (!p || !q || !J) {
        return C7_ERR_NULL;
    }
    frames_only(p, q, &K);
    jacobian_k(&K, J);
    return C7_OK;
}

int c7_fk_jacobian(const double *p, const double *q, double *T7, double *J)
{
    c7_kin K;
    if (!p || !q || !T7 || !J) {
        return C7_ERR_NULL;
    }
    frames_only(p, q, &K);
    pose_k(&K, C7_NJ, T7);
    jacobian_k(&K, J);
    return C7_OK;
}

int c7_mass_matrix(const double *p, const double *q, double *M)
{
    c7_kin K;
    if (!p || !q || !M) {
        return C7_ERR_NULL;
    }
    kinematics(p, q, &K);
    crba_k(p, &K, M);
    return C7_OK;
}

int c7_gravity(const double *p, const double *q, double *g)
{
    c7_kin K;
    double mc[C7_NJ + 1], cc[C7_NJ + 1][3];
    const double *g0;
    int i;
    if (!p || !q || !g) {
        return C7_ERR_NULL;
    }
    g0 = p + C7_P_GRAVITY;
    kinematics(p, q, &K);
    composite(p, &K, mc, cc, NULL);
    /* g_i = -sum_{l>=i} m_l (z_i x (p_cl - o_i)) . g0 = -mc_i (z_i x (cc_i - o_i)) . g0 */
    for (i = 0; i < C7_NJ; ++i) {
        double r[3], v[3];
        c7_sub3(cc[i], K.o[i], r);
        c7_cross3(K.z[i], r, v);
        g[i] = -mc[i] * c7_dot3(v, g0);
    }
    return C7_OK;
}

/* Angular velocity W[f] and origin velocity V[f] of frame f (f = 0..7), and zd[j] = d z_j / dt. */
static void frame_velocities(const c7_kin *K, const double *qd, double (*W)[3], double (*V)[3],
                             double (*zd)[3])
{
    int f, i, j;
    W[0][0] = W[0][1] = W[0][2] = 0.0;
    V[0][0] = V[0][1] = V[0][2] = 0.0;
    for (f = 1; f <= C7_NJ; ++f) {
        double d[3], t[3];
        for (i = 0; i < 3; ++i) {
            W[f][i] = W[f - 1][i] + K->z[f - 1][i] * qd[f - 1];
        }
        c7_sub3(K->o[f], K->o[f - 1], d);
        c7_cross3(W[f], d, t);
        for (i = 0; i < 3; ++i) {
            V[f][i] = V[f - 1][i] + t[i];
        }
    }
    for (j = 0; j < C7_NJ; ++j) {
        c7_cross3(W[j], K->z[j], zd[j]);
    }
}

/* Per link l: C += m Jv^T Jdot_v + Jw^T (Ic Jdot_w + B(w) Jw), B(w) = 1/2([w]x Ic - Ic [w]x -
 * [Ic w]x), with Jv, Jw the link's centre-of-mass Jacobian, w = Jw qd and Jdot along qd. */
int c7_coriolis(const double *p, const double *q, const double *qd, double *C)
{
    c7_kin K;
    double W[C7_NJ + 1][3], V[C7_NJ + 1][3], zd[C7_NJ][3];
    double Jv[C7_NJ][3], Jdv[C7_NJ][3], a[C7_NJ][3];
    int l, i, j;
    if (!p || !q || !qd || !C) {
        return C7_ERR_NULL;
    }
    kinematics(p, q, &K);
    frame_velocities(&K, qd, W, V, zd);
    memset(C, 0, C7_NJ * C7_NJ * sizeof(double));
    for (l = 0; l < C7_NJ; ++l) {
        const double m = p[C7_P_MASS + l];
        const double *Ic = K.Ic[l];
        const double *w = W[l + 1];
        double vc[3], r[3], t[3], Iw[3];
        c7_sub3(K.pc[l], K.o[l + 1], r);
        c7_cross3(w, r, t);
        for (i = 0; i < 3; ++i) {
            vc[i] = V[l + 1][i] + t[i];
        }
        c7_matvec3(Ic, w, Iw);
        for (j = 0; j <= l; ++j) {
            double dv[3], t1[3], t2[3], Iz[3], wz[3], Iwz[3], Izd[3], c1[3], c3[3];
            /* Jv_j = z_j x (pc - o_j); Jdot_v_j = zd_j x (pc - o_j) + z_j x (vc - V_j) */
            c7_sub3(K.pc[l], K.o[j], r);
            c7_cross3(K.z[j], r, Jv[j]);
            c7_cross3(zd[j], r, t1);
            c7_sub3(vc, V[j], dv);
            c7_cross3(K.z[j], dv, t2);
            for (i = 0; i < 3; ++i) {
                Jdv[j][i] = t1[i] + t2[i];
            }
            /* a_j = Ic zd_j + 1/2 (w x Ic z_j - Ic (w x z_j) - (Ic w) x z_j) */
            c7_matvec3(Ic, K.z[j], Iz);
            c7_cross3(w, Iz, c1);
            c7_cross3(w, K.z[j], wz);
            c7_matvec3(Ic, wz, Iwz);
            c7_cross3(Iw, K.z[j], c3);
            c7_matvec3(Ic, zd[j], Izd);
            for (i = 0; i < 3; ++i) {
                a[j][i] = Izd[i] + 0.5 * (c1[i] - Iwz[i] - c3[i]);
            }
        }
        for (i = 0; i <= l; ++i) {
            for (j = 0; j <= l; ++j) {
                C[C7_NJ * i + j] += m * c7_dot3(Jv[i], Jdv[j]) + c7_dot3(K.z[i], a[j]);
            }
        }
    }
    return C7_OK;
}

int c7_rnea(const double *p, const double *q, const double *qd, const double *qdd, double *tau)
{
    c7_kin K;
    if (!p || !q || !qd || !qdd || !tau) {
        return C7_ERR_NULL;
    }
    kinematics(p, q, &K);
    rnea_plain(p, &K, qd, qdd, tau);
    return C7_OK;
}

void c7_kinematics(const double *p, const double *q, c7_kin *K)
{
    kinematics(p, q, K);
}

void c7_rnea_pass(const double *p, const c7_kin *K, const double *qd, const double *qdd,
                  double *tau, c7_rnea_trace *tr)
{
    rnea_k(p, K, qd, qdd, 1, tau, tr);
}

int c7_forward_dynamics(const double *p, const double *q, const double *qd, const double *tau,
                        double *qdd)
{
    c7_twists tw;
    if (!p || !q || !qd || !tau || !qdd) {
        return C7_ERR_NULL;
    }
    twists(p, &tw);
    return fd_q(p, &tw, q, qd, tau, qdd);
}

/* k = fd(qs, v) of RK4 stage s (1..4), from at (the kinematics and M of qs) when not NULL. With
 * where != NULL, a non-finite stage state (qs, v) or acceleration k returns C7_ERR_OVERFLOW with
 * *where = C7_RK4_STATE(s) / C7_RK4_ACCEL(s). */
static int rk4_stage(const double *p, const c7_twists *tw, const c7_at_q *at, const double *qs,
                     const double *v, const double *tau, double *k, int s, int *where)
{
    int rc;
    if (where && !(c7_all_finite(qs, C7_NJ) && c7_all_finite(v, C7_NJ))) {
        *where = C7_RK4_STATE(s);
        return C7_ERR_OVERFLOW;
    }
    rc = at ? fd_at(p, &at->K, at->M, v, tau, k) : fd_q(p, tw, qs, v, tau, k);
    if (rc != C7_OK) {
        return rc;
    }
    if (where && !c7_all_finite(k, C7_NJ)) {
        *where = C7_RK4_ACCEL(s);
        return C7_ERR_OVERFLOW;
    }
    return C7_OK;
}

int c7_prepare(const double *p, const double *q, c7_at_q *at)
{
    if (!p || !q || !at) {
        return C7_ERR_NULL;
    }
    kinematics(p, q, &at->K);
    crba_k(p, &at->K, at->M);
    return C7_OK;
}

int c7_rk4_step_checked(const double *p, const double *q, const double *qd, const double *tau,
                        double dt, double *q_out, double *qd_out, int *where)
{
    return c7_rk4_step_at(p, NULL, q, qd, tau, dt, q_out, qd_out, where);
}

int c7_rk4_step_at(const double *p, const c7_at_q *at, const double *q, const double *qd,
                   const double *tau, double dt, double *q_out, double *qd_out, int *where)
{
    double k1[C7_NJ], k2[C7_NJ], k3[C7_NJ], k4[C7_NJ];
    double v2[C7_NJ], v3[C7_NJ], v4[C7_NJ], qs[C7_NJ], qn[C7_NJ], vn[C7_NJ];
    double h = 0.5 * dt;
    c7_twists tw;
    int i, rc;
    if (!p || !q || !qd || !tau || !q_out || !qd_out) {
        return C7_ERR_NULL;
    }
    twists(p, &tw);
    /* velocity stages: v1 = qd, v2 = qd + h k1, v3 = qd + h k2, v4 = qd + dt k3 */
    if ((rc = rk4_stage(p, &tw, at, q, qd, tau, k1, 1, where)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < C7_NJ; ++i) {
        qs[i] = q[i] + h * qd[i];
        v2[i] = qd[i] + h * k1[i];
    }
    if ((rc = rk4_stage(p, &tw, NULL, qs, v2, tau, k2, 2, where)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < C7_NJ; ++i) {
        qs[i] = q[i] + h * v2[i];
        v3[i] = qd[i] + h * k2[i];
    }
    if ((rc = rk4_stage(p, &tw, NULL, qs, v3, tau, k3, 3, where)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < C7_NJ; ++i) {
        qs[i] = q[i] + dt * v3[i];
        v4[i] = qd[i] + dt * k3[i];
    }
    if ((rc = rk4_stage(p, &tw, NULL, qs, v4, tau, k4, 4, where)) != C7_OK) {
        return rc;
    }
    for (i = 0; i < C7_NJ; ++i) {
        qn[i] = q[i] + dt / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        vn[i] = qd[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    if (where && !(c7_all_finite(qn, C7_NJ) && c7_all_finite(vn, C7_NJ))) {
        *where = C7_RK4_UPDATE;
        return C7_ERR_OVERFLOW;
    }
    memcpy(q_out, qn, sizeof qn);    /* after all reads: q_out / qd_out may alias q / qd */
    memcpy(qd_out, vn, sizeof vn);
    return C7_OK;
}

int c7_rk4_step(const double *p, const double *q, const double *qd, const double *tau, double dt,
                double *q_out, double *qd_out)
{
    return c7_rk4_step_checked(p, q, qd, tau, dt, q_out, qd_out, NULL);
}

/* Cyclic Jacobi: A (n x n symmetric, row-major, destroyed) = V diag(w) V^T, V's columns the
 * eigenvectors. Rotations until the off-diagonal part is below the rounding of the diagonal. */
static void jacobi_eig(double *A, int n, double *w, double *V)
{
    int i, j, k, sweep;
    for (i = 0; i < n * n; ++i) {
        V[i] = 0.0;
    }
    for (i = 0; i < n; ++i) {
        V[n * i + i] = 1.0;
    }
    for (sweep = 0; sweep < 64; ++sweep) {
        double off = 0.0, diag = 0.0;
        for (i = 0; i < n; ++i) {
            diag += A[n * i + i] * A[n * i + i];
            for (j = i + 1; j < n; ++j) {
                off += A[n * i + j] * A[n * i + j];
            }
        }
        if (!(off > 1e-36 * diag)) {  /* also: diag == 0 (b = 0), or a NaN (then w is NaN) */
            break;
        }
        for (i = 0; i < n; ++i) {
            for (j = i + 1; j < n; ++j) {
                double aij = A[n * i + j], theta, t, c, sn;
                if (aij == 0.0) {
                    continue;
                }
                theta = (A[n * j + j] - A[n * i + i]) / (2.0 * aij);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                sn = t * c;
                for (k = 0; k < n; ++k) {  /* A <- A J (columns i, j) */
                    double aki = A[n * k + i], akj = A[n * k + j];
                    A[n * k + i] = c * aki - sn * akj;
                    A[n * k + j] = sn * aki + c * akj;
                }
                for (k = 0; k < n; ++k) {  /* A <- J^T A (rows i, j) */
                    double aik = A[n * i + k], ajk = A[n * j + k];
                    A[n * i + k] = c * aik - sn * ajk;
                    A[n * j + k] = sn * aik + c * ajk;
                }
                for (k = 0; k < n; ++k) {  /* V <- V J */
                    double vki = V[n * k + i], vkj = V[n * k + j];
                    V[n * k + i] = c * vki - sn * vkj;
                    V[n * k + j] = sn * vki + c * vkj;
                }
            }
        }
    }
    for (i = 0; i < n; ++i) {
        w[i] = A[n * i + i];
    }
}

int c7_damp_exact(const double *M, const double *b, double h, double *qd)
{
    return c7_damp_flow(M, b, h, NULL, qd);
}

int c7_damp_flow(const double *M, const double *b, double h, const double *f, double *qd)
{
    double L[C7_NJ * C7_NJ], G[C7_NJ * C7_NJ], S[C7_NJ * C7_NJ], V[C7_NJ * C7_NJ];
    double w[C7_NJ], y[C7_NJ], z[C7_NJ], u[C7_NJ];
    int i, j, k;
    if (!M || !b || !qd) {
        return C7_ERR_NULL;
    }
    memset(L, 0, sizeof L);
    if (!c7_cholesky(M, C7_NJ, L)) {
        return C7_ERR_NOT_PD;
    }
    /* G = L^-1 diag(sqrt(b)) (forward substitution, column by column), so S = G G^T */
    for (j = 0; j < C7_NJ; ++j) {
        for (i = 0; i < C7_NJ; ++i) {
            double t = i == j ? sqrt(b[j]) : 0.0;
            for (k = 0; k < i; ++k) {
                t -= L[C7_NJ * i + k] * G[C7_NJ * k + j];
            }
            G[C7_NJ * i + j] = t / L[C7_NJ * i + i];
        }
    }
    for (i = 0; i < C7_NJ; ++i) {
        for (j = 0; j < C7_NJ; ++j) {
            double t = 0.0;
            for (k = 0; k < C7_NJ; ++k) {
                t += G[C7_NJ * i + k] * G[C7_NJ * j + k];
            }
            S[C7_NJ * i + j] = t;
        }
    }
    jacobi_eig(S, C7_NJ, w, V);
    for (i = 0; i < C7_NJ; ++i) {  /* y = L^T qd */
        double t = 0.0;
        for (k = i; k < C7_NJ; ++k) {
            t += L[C7_NJ * k + i] * qd[k];
        }
        y[i] = t;
    }
    for (i = 0; i < C7_NJ; ++i) {  /* z = exp(-w h) V^T y */
        double t = 0.0;
        for (k = 0; k < C7_NJ; ++k) {
            t += V[C7_NJ * k + i] * y[k];
        }
        z[i] = t * exp(-(w[i] > 0.0 ? w[i] : 0.0) * h);  /* w >= 0 but for rounding */
    }
    if (f) {  /* z += phi(w) V^T L^-1 f, phi(w) = (1 - exp(-w h)) / w (h at w = 0) */
        for (i = 0; i < C7_NJ; ++i) {  /* u = L^-1 f (forward substitution) */
            double t = f[i];
            for (k = 0; k < i; ++k) {
                t -= L[C7_NJ * i + k] * u[k];
            }
            u[i] = t / L[C7_NJ * i + i];
        }
        for (i = 0; i < C7_NJ; ++i) {
            const double wi = w[i] > 0.0 ? w[i] : 0.0;
            double t = 0.0;
            for (k = 0; k < C7_NJ; ++k) {
                t += V[C7_NJ * k + i] * u[k];
            }
            z[i] += t * (wi > 0.0 ? -expm1(-wi * h) / wi : h);
        }
    }
    for (i = 0; i < C7_NJ; ++i) {  /* y = V z */
        double t = 0.0;
        for (k = 0; k < C7_NJ; ++k) {
            t += V[C7_NJ * i + k] * z[k];
        }
        y[i] = t;
    }
    for (i = C7_NJ - 1; i >= 0; --i) {  /* qd = L^-T y (back substitution) */
        double t = y[i];
        for (k = i + 1; k < C7_NJ; ++k) {
            t -= L[C7_NJ * k + i] * qd[k];
        }
        qd[i] = t / L[C7_NJ * i + i];
    }
    return C7_OK;
}

int c7_split_damping(const double *p, double *p0, double *b)
{
    int i, any = 0;
    for (i = 0; i < C7_NJ; ++i) {
        any |= p[C7_P_DAMPING + i] != 0.0;
    }
    if (!any) {
        return 0;
    }
    memcpy(p0, p, C7_NPARAMS * sizeof(double));
    for (i = 0; i < C7_NJ; ++i) {
        b[i] = p[C7_P_DAMPING + i];
        p0[C7_P_DAMPING + i] = 0.0;
    }
    return 1;
}

int c7_merge_payload(double *p, double mass, const double *offset)
{
    double *m7 = p + C7_P_MASS + 6, *c7 = p + C7_P_COM + 18, *I7 = p + C7_P_INERTIA + 54;
    double c[3], r1[3], r2[3];
    int i;
    if (!p || !offset) {
        return C7_ERR_NULL;
    }
    if (!(mass > 0.0)) {
        return C7_OK;  /* no payload (Model.body_inertials merges only a positive mass) */
    }
    /* the combined centre of mass, then both bodies shifted to it: I7 + m7 S(r1) + mp S(r2) */
    for (i = 0; i < 3; ++i) {
        c[i] = (*m7 * c7[i] + mass * offset[i]) / (*m7 + mass);
    }
    c7_sub3(c7, c, r1);
    c7_sub3(offset, c, r2);
    add_shift(I7, *m7, r1);
    add_shift(I7, mass, r2);
    memcpy(c7, c, sizeof c);
    *m7 += mass;
    return C7_OK;
}

int c7_kinetic_energy(const double *p, const double *q, const double *qd, double *T)
{
    double M[C7_NJ * C7_NJ];
    double s = 0.0;
    int i, j;
    if (!p || !q || !qd || !T) {
        return C7_ERR_NULL;
    }
    c7_mass_matrix(p, q, M);
    for (i = 0; i < C7_NJ; ++i) {
        double t = 0.0;
        for (j = 0; j < C7_NJ; ++j) {
            t += M[C7_NJ * i + j] * qd[j];
        }
        s += qd[i] * t;
    }
    *T = 0.5 * s;
    return C7_OK;
}

int c7_potential_energy(const double *p, const double *q, double *V)
{
    c7_kin K;
    double s = 0.0;
    int l;
    if (!p || !q || !V) {
        return C7_ERR_NULL;
    }
    kinematics(p, q, &K);
    for (l = 0; l < C7_NJ; ++l) {
        s -= p[C7_P_MASS + l] * c7_dot3(p + C7_P_GRAVITY, K.pc[l]);
    }
    *V = s;
    return C7_OK;
}
