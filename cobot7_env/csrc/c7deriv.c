/*
 * c7deriv.c - exact derivatives of the cobot7 dynamics (see c7deriv.h).
 *
 * Method: forward-mode (tangent-linear) differentiation, by hand, of c7dyn.c's world-frame
 * recursive Newton-Euler algorithm (Luh, Walker & Paul 1980; the world-frame form of
 * Featherstone, "Rigid Body Dynamics Algorithms", 2008, ch. 5), one tangent direction at a time:
 * 7 directions e_j in q and 7 in qd. The kinematic tangents are those of a rigid rotation: a
 * unit rate of joint j turns everything distal to it about the axis z_j through o_j, so
 *     d x / d q_j = z_j x (x - o_j)  for a point x (frame origin o_f, f > j; centre of mass pc_l,
 *                                     link l >= j),
 *     d z / d q_j = z_j x z          for a direction (frame axis z_f, f > j),
 *     d Ic / d q_j = [z_j]x Ic - Ic [z_j]x                              (link l >= j),
 * and zero otherwise (the joint-motion-subspace derivative of Carpentier & Mansard, "Analytical
 * derivatives of rigid body dynamics algorithms", RSS 2018, eqs. 8-10, written in world
 * coordinates). The tangents of w, wd, the accelerations, forces and moments then follow each
 * line of the recursion by the product rule. The forward-dynamics derivatives use
 * d qdd = -M^{-1} d tau(q, qd, qdd) (Carpentier & Mansard 2018, eq. 15; M from c7_mass_matrix,
 * factorised by Cholesky). Plain C99, libc/libm only, no globals, reentrant.
 */
#include "c7deriv.h"
#include "c7dyn.h"
#include "c7geom.h"

#include <math.h>
#include <string.h>

#define NJ C7_NJ

/* The primal pass: c7dyn.c's own kinematics (c7_kinematics) and Newton-Euler pass
 * (c7_rnea_pass) with its intermediates, so that the tangents below differentiate exactly the
 * operations that compute tau. */
typedef struct {
    c7_kin k;
    c7_rnea_trace t;
} c7_nek;

/* a x b + c x d */
static void cross2(const double *a, const double *b, const double *c, const double *d, double *o)
{
    double t[3];
    c7_cross3(a, b, o);
    c7_cross3(c, d, t);
    o[0] += t[0];
    o[1] += t[1];
    o[2] += t[2];
}

/* d/dt of w x (w x r) along the tangent (dw, dr): dw x (w x r) + w x (dw x r + w x dr) */
static void dcentripetal(const double *w, const double *dw, const double *r, const double *dr,
                         double *o)
{
    double wr[3], u[3];
    c7_cross3(w, r, wr);
    cross2(dw, r, w, dr, u);
    cross2(dw, wr, w, u, o);
}

/* Tangent pass along e_j in q (isq = 1) or in qd (isq = 0): dtau = column j of d tau / d q or of
 * d tau / d qd. Forward tangents vanish on links < j, so the forward loop starts at link j. */
static void rnea_tangent(const double *p, const c7_nek *K, const double *qd, const double *qdd,
                         int j, int isq, double *dtau)
{
    double dO[NJ + 1][3] = {{0.0}}, dZ[NJ + 1][3] = {{0.0}}, dP[NJ][3] = {{0.0}};  /* o, z, pc */
    double dF[NJ][3] = {{0.0}}, dN[NJ][3] = {{0.0}};
    double dw[3] = {0.0, 0.0, 0.0}, dwd[3] = {0.0, 0.0, 0.0}, dao[3] = {0.0, 0.0, 0.0};
    double dfn[3] = {0.0, 0.0, 0.0}, dnn[3] = {0.0, 0.0, 0.0};
    const double zero[3] = {0.0, 0.0, 0.0};
    const double *zj = K->k.z[j], *oj = K->k.o[j];
    int f, l, i;

    if (isq) {              /* rigid rotation about (z_j, o_j) of frames f > j and links l >= j */
        for (f = j + 1; f <= NJ; ++f) {
            double r[3];
            c7_sub3(K->k.o[f], oj, r);
            c7_cross3(zj, r, dO[f]);
            c7_cross3(zj, K->k.z[f], dZ[f]);
            c7_sub3(K->k.pc[f - 1], oj, r);
            c7_cross3(zj, r, dP[f - 1]);
        }
    }
    for (l = j; l < NJ; ++l) {
        const double *z = K->k.z[l], *w = K->t.w[l], *wd = K->t.wd[l], *Ic = K->k.Ic[l];
        const double *wp = l > 0 ? K->t.w[l - 1] : zero;   /* w_prev */
        const double dqd = (!isq && l == j) ? 1.0 : 0.0;
        double dwz[3], d[3], dd[3], rc[3], drc[3], t[3], t2[3], u[3];
        f = l + 1;
        /* wz = w_prev x z; wd += z qdd + wz qd; w += z qd */
        cross2(dw, z, wp, dZ[l], dwz);
        for (i = 0; i < 3; ++i) {
            dwd[i] += dZ[l][i] * qdd[l] + dwz[i] * qd[l] + K->t.wz[l][i] * dqd;
            dw[i] += dZ[l][i] * qd[l] + z[i] * dqd;
        }
        /* ao += wd x d + w x (w x d), d = o_f - o_{f-1} */
        c7_sub3(K->k.o[f], K->k.o[f - 1], d);
        c7_sub3(dO[f], dO[f - 1], dd);
        cross2(dwd, d, wd, dd, t);
        dcentripetal(w, dw, d, dd, t2);
        for (i = 0; i < 3; ++i) {
            dao[i] += t[i] + t2[i];
        }
        /* F = m (ao + wd x rc + w x (w x rc)), rc = pc - o_f */
        c7_sub3(K->k.pc[l], K->k.o[f], rc);
        c7_sub3(dP[l], dO[f], drc);
        cross2(dwd, rc, wd, drc, t);
        dcentripetal(w, dw, rc, drc, t2);
        for (i = 0; i < 3; ++i) {
            dF[l][i] = p[C7_P_MASS + l] * (dao[i] + t[i] + t2[i]);
        }
        /* N = Ic wd + w x Ic w, with dIc v = z_j x (Ic v) - Ic (z_j x v) when isq */
        c7_matvec3(Ic, dwd, dN[l]);
        c7_matvec3(Ic, dw, u);                           /* u = d(Ic w) */
        if (isq) {
            double a[3], b[3], c[3], Iwd[3];
            c7_cross3(zj, K->t.Iw[l], a);
            c7_cross3(zj, w, b);
            c7_matvec3(Ic, b, c);
            c7_matvec3(Ic, wd, Iwd);
            for (i = 0; i < 3; ++i) {
                u[i] += a[i] - c[i];
            }
            c7_cross3(zj, Iwd, a);
            c7_cross3(zj, wd, b);
            c7_matvec3(Ic, b, c);
            for (i = 0; i < 3; ++i) {
                dN[l][i] += a[i] - c[i];
            }
        }
        cross2(dw, K->t.Iw[l], w, u, t);
        for (i = 0; i < 3; ++i) {
            dN[l][i] += t[i];
        }
    }
    /* backward: nl = N + r x F + nn + d x fc, r = pc - o_{f-1}; tau = z . nl + b qd (+ the
     * drives' a qdd + tau_c tanh(qd / v_eps)) */
    for (l = NJ - 1; l >= 0; --l) {
        double r[3], dr[3], d[3], dd[3], t[3], t2[3];
        f = l + 1;
        c7_sub3(K->k.pc[l], K->k.o[f - 1], r);
        c7_sub3(dP[l], dO[f - 1], dr);
        c7_sub3(K->k.o[f], K->k.o[f - 1], d);
        c7_sub3(dO[f], dO[f - 1], dd);
        cross2(dr, K->t.F[l], r, dF[l], t);
        cross2(dd, K->t.fc[l], d, dfn, t2);
        for (i = 0; i < 3; ++i) {
            dnn[i] += dN[l][i] + t[i] + t2[i];
            dfn[i] += dF[l][i];
        }
        dtau[l] = c7_dot3(dZ[l], K->t.nl[l]) + c7_dot3(K->k.z[l], dnn)
                  + ((!isq && l == j) ? p[C7_P_DAMPING + l] : 0.0);
        if (!isq && l == j && p[C7_P_COULOMB + l] != 0.0) {
            /* d/dqd of tau_c tanh(qd / v_eps); the armature term a qdd has none in q or qd */
            double th = tanh(qd[l] / p[C7_P_VEPS]);
            dtau[l] += p[C7_P_COULOMB + l] / p[C7_P_VEPS] * (1.0 - th * th);
        }
    }
}

/* tau and the two Jacobians (either may be NULL) on a filled c7_nek. */
static void rnea_derivs(const double *p, c7_nek *K, const double *qd, const double *qdd,
                        double *tau, double *dq, double *dqd)
{
    double col[NJ];
    int j, i, isq;
    c7_rnea_pass(p, &K->k, qd, qdd, tau, &K->t);
    for (isq = 0; isq <= 1; ++isq) {
        double *out = isq ? dq : dqd;
        if (!out) {
            continue;
        }
        for (j = 0; j < NJ; ++j) {
            rnea_tangent(p, K, qd, qdd, j, isq, col);
            for (i = 0; i < NJ; ++i) {
                out[NJ * i + j] = col[i];
            }
        }
    }
}

static int finite_inputs(const double *p, const double *a, const double *b, const double *c)
{
    return c7_all_finite(p, C7_NPARAMS) && c7_all_finite(a, NJ) && c7_all_finite(b, NJ)
           && c7_all_finite(c, NJ);
}

int c7_rnea_derivatives(const double *p, const double *q, const double *qd, const double *qdd,
                        double *tau, double *dtau_dq, double *dtau_dqd)
{
    c7_nek K;
    if (!p || !q || !qd || !qdd || !tau) {
        return C7_ERR_NULL;
    }
    if (!finite_inputs(p, q, qd, qdd)) {
        return C7_ERR_NONFINITE_INPUT;
    }
    c7_kinematics(p, q, &K.k);
    rnea_derivs(p, &K, qd, qdd, tau, dtau_dq, dtau_dqd);
    return C7_OK;
}

/* X = -M^{-1} B for 7x7 row-major B (column by column), L L^T = M (c7_cholesky); X may alias B. */
static void neg_solve(const double *L, const double *B, double *X)
{
    double b[NJ], x[NJ];
    int i, j;
    for (j = 0; j < NJ; ++j) {
        for (i = 0; i < NJ; ++i) {
            b[i] = -B[NJ * i + j];
        }
        c7_cholesky_solve(L, NJ, b, x);
        for (i = 0; i < NJ; ++i) {
            X[NJ * i + j] = x[i];
        }
    }
}

int c7_forward_dynamics_derivatives(const double *p, const double *q, const double *qd,
                                    const double *tau, double *qdd, double *dqdd_dq,
                                    double *dqdd_dqd, double *Minv)
{
    c7_nek K;
    double M[NJ * NJ], L[NJ * NJ], tau2[NJ];
    int rc, i, j, k;
    if (!p || !q || !qd || !tau || !qdd) {
        return C7_ERR_NULL;
    }
    if (!finite_inputs(p, q, qd, tau)) {
        return C7_ERR_NONFINITE_INPUT;
    }
    if ((rc = c7_forward_dynamics(p, q, qd, tau, qdd)) != C7_OK) {
        return rc;
    }
    if (!dqdd_dq && !dqdd_dqd && !Minv) {
        return C7_OK;
    }
    c7_mass_matrix(p, q, M);
    if (!c7_cholesky(M, NJ, L)) {
        return C7_ERR_NOT_PD;
    }
    if (dqdd_dq || dqdd_dqd) {
        /* d qdd = -M^{-1} (d tau/dq dq + d tau/dqd dqd) at (q, qd, qdd): differentiate
         * rnea(q, qd, fd(q, qd, tau)) = tau (Carpentier & Mansard 2018, eq. 15). */
        c7_kinematics(p, q, &K.k);
        rnea_derivs(p, &K, qd, qdd, tau2, dqdd_dq, dqdd_dqd);
        if (dqdd_dq) {
            neg_solve(L, dqdd_dq, dqdd_dq);
        }
        if (dqdd_dqd) {
            neg_solve(L, dqdd_dqd, dqdd_dqd);
        }
    }
    if (Minv) {
        /* M^{-1} = L^{-T} L^{-1}: Li = L^{-1} (lower), Minv_ij = sum_k Li_ki Li_kj (symmetric) */
        double Li[NJ][NJ];
        memset(Li, 0, sizeof Li);
        for (j = 0; j < NJ; ++j) {
            Li[j][j] = 1.0 / L[NJ * j + j];
            for (i = j + 1; i < NJ; ++i) {
                double t = 0.0;
                for (k = j; k < i; ++k) {
                    t -= L[NJ * i + k] * Li[k][j];
                }
                Li[i][j] = t / L[NJ * i + i];
            }
        }
        for (i = 0; i < NJ; ++i) {
            for (j = 0; j <= i; ++j) {
                double s = 0.0;
                for (k = i; k < NJ; ++k) {
                    s += Li[k][i] * Li[k][j];
                }
                Minv[NJ * i + j] = Minv[NJ * j + i] = s;
            }
        }
    }
    return C7_OK;
}
