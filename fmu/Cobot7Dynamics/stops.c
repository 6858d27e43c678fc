/*
 * stops.c - the joint-limit stops of Cobot7Dynamics (stops.h): the constrained dynamics of the
 * held joints, the event indicators and the event update (impulse and hold set).
 */
#include <math.h>
#include <string.h>

#include "c7dyn.h"
#include "c7geom.h"
#include "stops.h"

#define NJ C7_NJ
/* Velocities and torques within this of zero count as zero (round-off of the solves below). */
#define STOP_TOL 1e-12
/* Slower than this on its limit, a joint leaving it is at rest there (rad/s; the Zeno cut below). */
#define V_REST 1e-6

int stopsOn(const ModelData *md)
{
    return md->limit_stops != 0.0;
}

int anyHeld(const ModelData *md)
{
    int j;
    for (j = 0; j < NJ; ++j) {
        if (md->held[j]) {
            return 1;
        }
    }
    return 0;
}

/* Cholesky L L^T of the n x n block of M (row stride NJ) on the joints idx[0..n-1], by
 * c7geom.h's one copy (L packed, row stride n, as c7_cholesky_solve reads it); -1 if not
 * positive definite. */
static int cholesky(const double *M, const int *idx, int n, double *L)
{
    double A[NJ * NJ];
    int i, j;
    if (n < 1 || n > NJ) { /* never here; tells the compiler the bound of A and L */
        return -1;
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            A[n * i + j] = M[idx[i] * NJ + idx[j]];
        }
    }
    return c7_cholesky(A, n, L) ? 0 : -1;
}

/* qdd_F = M_FF^-1 r_F on the free joints F, qdd_S = 0 on the held ones S, and the stops'
 * torques lambda_S = M_SF qdd_F - r_S (M qdd = r + lambda), r = tau - bias. */
static int solveHeld(const double *M, const double *r, const int *held, double *qdd,
                     double *lambda)
{
    int freeIdx[NJ], nf = 0, i, j;
    double L[NJ * NJ], x[NJ];
    for (j = 0; j < NJ; ++j) {
        if (!held[j]) {
            x[nf] = r[j];
            freeIdx[nf++] = j;
        }
    }
    if (nf > 0 && cholesky(M, freeIdx, nf, L) != 0) {
        return C7_ERR_NOT_PD;
    }
    if (nf > 0 && nf <= NJ) { /* nf <= NJ always; said so that gcc -O3 bounds the unrolled loops */
        c7_cholesky_solve(L, nf, x, x);
    }
    memset(qdd, 0, NJ * sizeof(double));
    for (i = 0; i < nf; ++i) {
        qdd[freeIdx[i]] = x[i];
    }
    for (j = 0; j < NJ; ++j) {
        lambda[j] = 0.0;
        if (held[j]) {
            double s = -r[j];
            for (i = 0; i < NJ; ++i) {
                s += M[j * NJ + i] * qdd[i];
            }
            lambda[j] = s;
        }
    }
    return C7_OK;
}

/* r = tau - (C qd + g + b qd): the inverse dynamics at qdd = 0 (eq. 19), and M(q) (eq. 21). */
static int massAndForce(const double *p, const ModelData *md, double *M, double *r)
{
    const double zero[NJ] = {0.0};
    double bias[NJ];
    int rc, j;
    if ((rc = c7_mass_matrix(p, md->q, M)) != C7_OK ||
        (rc = c7_rnea(p, md->q, md->qd, zero, bias)) != C7_OK) {
        return rc;
    }
    for (j = 0; j < NJ; ++j) {
        r[j] = md->tau[j] - bias[j];
    }
    return C7_OK;
}

int constrainedDynamics(const double *p, const ModelData *md, double *qdd, double *lambda)
{
    double M[NJ * NJ], r[NJ];
    int rc = massAndForce(p, md, M, r);
    return rc != C7_OK ? rc : solveHeld(M, r, md->held, qdd, lambda);
}

void stopIndicators(const ModelData *md, double *z)
{
    int j;
    for (j = 0; j < NJ; ++j) {
        if (!stopsOn(md)) {
            z[2 * j] = z[2 * j + 1] = 1.0;  /* no stops: never a sign change */
            continue;
        }
        /* free: the distance to each limit; held on a limit: that stop's inward torque
         * (-side * lambda, >= 0 while it pushes), which turns negative at the release */
        z[2 * j] = md->held[j] == -1 ? md->lambda[j] : md->q[j] - md->q_min[j];
        z[2 * j + 1] = md->held[j] == 1 ? -md->lambda[j] : md->q_max[j] - md->q[j];
    }
}

/* The impact: the velocities of a set A of the joints on a stop (side[j] != 0) to zero by
 * impulses of their stops, each pushing inward (side * mu >= 0, the impulse -mu), every other
 * joint on a stop left moving inward (side * qd <= 0): the impact's complementarity problem,
 * solved by Murty's least-index principal pivoting from A = all (plants/stops.py solves the same
 * one). On return side[j] != 0 only on A. */
static int impact(const double *M, double *qd, int *side)
{
    int on[NJ], cand[NJ], n, i, j, k, iter, all[NJ];
    double L[NJ * NJ], Minv[NJ][NJ], W[NJ * NJ], LW[NJ * NJ], mu[NJ], e[NJ], v[NJ];
    for (j = 0; j < NJ; ++j) {
        all[j] = j;
        cand[j] = side[j];
    }
    if (cholesky(M, all, NJ, L) != 0) {
        return C7_ERR_NOT_PD;
    }
    for (j = 0; j < NJ; ++j) { /* column j of M^-1 */
        memset(e, 0, sizeof e);
        e[j] = 1.0;
        c7_cholesky_solve(L, NJ, e, Minv[j]);
    }
    for (iter = 0; iter < (1 << NJ) + NJ; ++iter) {
        int flip = -1;
        for (n = 0, j = 0; j < NJ; ++j) {
            if (side[j]) {
                on[n++] = j;
            }
        }
        for (i = 0; i < n; ++i) { /* W = (M^-1)_AA: row stride NJ, as cholesky reads it */
            for (k = 0; k < n; ++k) {
                W[on[i] * NJ + on[k]] = Minv[on[k]][on[i]];
            }
            mu[i] = qd[on[i]];
        }
        if (n > 0 && cholesky(W, on, n, LW) != 0) {
            return C7_ERR_NOT_PD;
        }
        if (n > 0) {
            c7_cholesky_solve(LW, n, mu, mu); /* qd+ = qd - M^-1 E mu: zero on A */
        }
        for (j = 0; j < NJ; ++j) {
            v[j] = qd[j];
            for (i = 0; i < n; ++i) {
                v[j] -= Minv[on[i]][j] * mu[i];
            }
        }
        for (i = 0; i < n; ++i) {
            v[on[i]] = 0.0;  /* exactly at rest on the stop */
        }
        for (j = 0, i = 0; j < NJ && flip < 0; ++j) {
            if (side[j]) {
                flip = side[j] * mu[i++] < -STOP_TOL ? j : -1;
            } else if (cand[j] && cand[j] * v[j] > STOP_TOL) {
                flip = j;
            }
        }
        if (flip < 0) {
            memcpy(qd, v, sizeof v);
            return C7_OK;
        }
        side[flip] = side[flip] ? 0 : cand[flip];
    }
    return C7_ERR_NOT_PD;  /* not reached for a positive definite M */
}

int stopsEventUpdate(ModelData *md, int *changed)
{
    double M[NJ * NJ], r[NJ], qdd[NJ];
    int side[NJ], cand[NJ], j, rc, iter, moving = 0;
    *changed = 0;
    if (!stopsOn(md)) {
        return C7_OK;
    }
    for (j = 0; j < NJ; ++j) { /* the joints on a stop and not leaving it */
        const int hi = md->q[j] >= md->q_max[j], lo = md->q[j] <= md->q_min[j];
        side[j] = md->held[j];
        if (side[j] || !(hi || lo)) {
            continue;
        }
        side[j] = hi ? 1 : -1;
        if ((hi && md->q[j] > md->q_max[j]) || (lo && md->q[j] < md->q_min[j])) {
            md->q[j] = hi ? md->q_max[j] : md->q_min[j];
            *changed = 1;
        }
        if (side[j] * md->qd[j] < -STOP_TOL) {
            side[j] = 0;  /* on the limit but moving inward: free */
        } else if (md->qd[j] != 0.0) {
            moving = 1;
        }
    }
    if ((rc = massAndForce(md->p, md, M, r)) != C7_OK) {
        return rc;
    }
    if (moving) {
        if ((rc = impact(M, md->qd, side)) != C7_OK) {
            return rc;
        }
        *changed = 1;
        if ((rc = massAndForce(md->p, md, M, r)) != C7_OK) {  /* the bias of the new qd */
            return rc;
        }
    }
    /* A joint on its limit leaving slower than V_REST comes to rest on it: coupled joints pushed
     * onto their stops would otherwise trade ever smaller impacts (a Zeno sequence, which the
     * event location's tolerance keeps from converging); the cut changes a velocity by at most
     * V_REST, and the hold set below decides whether the joint stays. */
    for (j = 0; j < NJ; ++j) {
        const int at = md->q[j] == md->q_max[j] ? 1 : md->q[j] == md->q_min[j] ? -1 : 0;
        if (!side[j] && at && at * md->qd[j] < 0.0 && at * md->qd[j] >= -V_REST) {
            md->qd[j] = 0.0;
            side[j] = at;
            *changed = 1;
            if ((rc = massAndForce(md->p, md, M, r)) != C7_OK) {
                return rc;
            }
        }
    }
    /* The hold set among the joints at rest on a stop (cand): each held one pushed outward (its
     * stop's torque inward, side * lambda <= 0), each other one not accelerating outward (side *
     * qdd <= 0): a complementarity problem, solved by Murty's least-index principal pivoting (as
     * plants/stops.py's impulses), which ends for the positive definite M from any start; it
     * starts from holding them all. */
    memcpy(cand, side, sizeof cand);
    for (iter = 0; iter < (1 << NJ) + NJ; ++iter) {
        int flip = -1;
        if ((rc = solveHeld(M, r, side, qdd, md->lambda)) != C7_OK) {
            return rc;
        }
        for (j = 0; j < NJ && flip < 0; ++j) {
            if ((side[j] && side[j] * md->lambda[j] > 0.0) ||
                (!side[j] && cand[j] && cand[j] * qdd[j] > STOP_TOL)) {
                flip = j;
            }
        }
        if (flip < 0) {
            break;
        }
        side[flip] = side[flip] ? 0 : cand[flip];
    }
    for (j = 0; j < NJ; ++j) {
        md->held[j] = side[j];
    }
    md->derivativesValid = 0;
    return C7_OK;
}

int firstStartOutsideLimits(const ModelData *md)
{
    int j;
    for (j = 0; j < NJ; ++j) {
        if (!(md->q_min[j] < md->q_max[j]) || md->q0[j] < md->q_min[j] || md->q0[j] > md->q_max[j]) {
            return j;
        }
    }
    return -1;
}
