/* c7plant.c: the ideal plant's n ticks in one call, and the joint-limit stops of
 * plants/stops.py (the same algorithm: see that module's docstring).
 *
 * The stop impulse solves M(q) x = e_j by Cholesky (numpy's inv in stops.py: the two agree to
 * rounding), and several joints on their stops at once solve the same small LCP by Murty's
 * least-index principal pivoting, starting from the joints moving outward. */
#include <math.h>
#include <string.h>

#include "c7dyn.h"
#include "c7plant.h"

#define NJ C7_NJ

/* L L^T = A (n x n, row-major, leading dimension ld); 0, or -1 if A is not positive definite. */
static int chol(const double *A, int n, int ld, double *L)
{
    int i, j, k;
    for (i = 0; i < n; ++i) {
        for (j = 0; j <= i; ++j) {
            double s = A[i * ld + j];
            for (k = 0; k < j; ++k) {
                s -= L[i * NJ + k] * L[j * NJ + k];
            }
            if (i == j) {
                if (!(s > 0.0)) {
                    return -1;
                }
                L[i * NJ + i] = sqrt(s);
            } else {
                L[i * NJ + j] = s / L[j * NJ + j];
            }
        }
    }
    return 0;
}

/* x = (L L^T)^-1 b (n). */
static void chol_solve(const double *L, int n, const double *b, double *x)
{
    int i, k;
    for (i = 0; i < n; ++i) {
        double s = b[i];
        for (k = 0; k < i; ++k) {
            s -= L[i * NJ + k] * x[k];
        }
        x[i] = s / L[i * NJ + i];
    }
    for (i = n - 1; i >= 0; --i) {
        double s = x[i];
        for (k = i + 1; k < n; ++k) {
            s -= L[k * NJ + i] * x[k];
        }
        x[i] = s / L[i * NJ + i];
    }
}

/* stops._lcp: mu >= 0, w = a mu - b >= 0, mu_j w_j = 0 (a: n x n SPD, leading dimension NJ). */
static int lcp(const double *a, const double *b, int n, double *mu)
{
    int active[NJ], idx[NJ], it, i, j, m, bad;
    double sub[NJ * NJ], L[NJ * NJ], rhs[NJ], x[NJ];
    for (i = 0; i < n; ++i) {
        active[i] = b[i] > C7_STOP_VELOCITY_TOL;
    }
    for (it = 0; it < (1 << n) + n; ++it) {
        for (i = 0, m = 0; i < n; ++i) {
            mu[i] = 0.0;
            if (active[i]) {
                idx[m++] = i;
            }
        }
        if (m) {
            for (i = 0; i < m; ++i) {
                for (j = 0; j < m; ++j) {
                    sub[i * NJ + j] = a[idx[i] * NJ + idx[j]];
                }
                rhs[i] = b[idx[i]];
            }
            if (chol(sub, m, NJ, L) < 0) {
                return C7_ERR_NOT_PD;
            }
            chol_solve(L, m, rhs, x);
            for (i = 0; i < m; ++i) {
                mu[idx[i]] = x[i];
            }
        }
        bad = -1;
        for (i = 0; i < n && bad < 0; ++i) {
            double w = -b[i];
            for (j = 0; j < n; ++j) {
                w += a[i * NJ + j] * mu[j];
            }
            if ((active[i] && mu[i] < 0.0) || (!active[i] && w < -C7_STOP_VELOCITY_TOL)) {
                bad = i;
            }
        }
        if (bad < 0) {
            return C7_OK;
        }
        active[bad] = !active[bad];
    }
    for (i = 0; i < n; ++i) { /* not reached for an SPD a (stops._lcp's fallback) */
        mu[i] = (b[i] > 0.0 ? b[i] : 0.0) / a[i * NJ + i];
    }
    return C7_OK;
}

/* c7_stops_apply, leaving in *at the kinematics and M of the final q when it computed them
 * (*prepared = 1): the next tick's first RK4 stage starts from the same q. */
static int stops_apply(const double *p, const double *bounds, double *q, double *qd, int *changed,
                       int *contacts, c7_at_q *at, int *prepared)
{
    const double *qmin = bounds, *qmax = bounds + NJ, *M = at->M;
    int on[NJ], high[NJ], n = 0, past = 0, i, j, rc;
    double L[NJ * NJ], minv[NJ][NJ], e[NJ], side[NJ], b[NJ], a[NJ * NJ], mu[NJ];
    double bmax = -INFINITY;
    *prepared = 0;
    *changed = 0;
    for (j = 0; j < NJ; ++j) {
        high[j] = q[j] >= qmax[j];
        if (high[j] || q[j] <= qmin[j]) {
            on[n++] = j;
            past |= q[j] > qmax[j] || q[j] < qmin[j];
        }
    }
    *contacts = n;
    if (n == 0) {
        return C7_OK;
    }
    if (past) {
        for (j = 0; j < NJ; ++j) { /* np.clip(q, q_min, q_max) */
            q[j] = q[j] < qmin[j] ? qmin[j] : (q[j] > qmax[j] ? qmax[j] : q[j]);
        }
    }
    *changed = past;
    for (i = 0; i < n; ++i) {
        side[i] = high[on[i]] ? 1.0 : -1.0;
        b[i] = side[i] * qd[on[i]];
        bmax = b[i] > bmax ? b[i] : bmax;
    }
    if (bmax <= C7_STOP_VELOCITY_TOL) {
        return C7_OK;
    }
    if ((rc = c7_prepare(p, q, at)) != C7_OK) { /* M(q) as c7_mass_matrix computes it */
        return rc;
    }
    *prepared = 1;
    if (chol(M, NJ, NJ, L) < 0) {
        return C7_ERR_NOT_PD;
    }
    for (i = 0; i < n; ++i) { /* minv[i] = M^-1 e_{on[i]} */
        memset(e, 0, sizeof e);
        e[on[i]] = 1.0;
        chol_solve(L, NJ, e, minv[i]);
    }
    if (n == 1) { /* that joint's outward velocity to zero */
        double r = qd[on[0]] / minv[0][on[0]];
        for (j = 0; j < NJ; ++j) {
            qd[j] -= minv[0][j] * r;
        }
        *changed = 1;
        return C7_OK;
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            a[i * NJ + j] = side[i] * minv[j][on[i]] * side[j];
        }
    }
    if ((rc = lcp(a, b, n, mu)) != C7_OK) {
        return rc;
    }
    for (j = 0; j < NJ; ++j) { /* qd -= minv @ (side * mu) */
        double s = 0.0;
        for (i = 0; i < n; ++i) {
            s += minv[i][j] * (side[i] * mu[i]);
        }
        qd[j] -= s;
    }
    *changed = 1;
    return C7_OK;
}

int c7_stops_apply(const double *p, const double *bounds, double *q, double *qd, int *changed,
                   int *contacts)
{
    c7_at_q at;
    int prepared;
    return stops_apply(p, bounds, q, qd, changed, contacts, &at, &prepared);
}

int c7_hold_speed_limit(const double *qd_limit, double dt, const double *q_start, double *q, double *qd)
{
    int j, moved = 0;
    for (j = 0; j < NJ; ++j) {
        const double lim = qd_limit[j], step = qd_limit[j] * dt, d = q[j] - q_start[j];
        if (qd[j] > lim) {
            qd[j] = lim;
        } else if (qd[j] < -lim) {
            qd[j] = -lim;
        }
        if (d > step) {
            q[j] = q_start[j] + step;
            moved = 1;
        } else if (d < -step) {
            q[j] = q_start[j] - step;
            moved = 1;
        }
    }
    return moved;
}

int c7_ideal_run(const double *p, const double *bounds, const double *qd_limit, int stops, const double *tau, double dt,
                 long n, double *q, double *qd, long *done, int *contacts)
{
    double qn[NJ], qdn[NJ], qdh[NJ], qs[NJ], p0[C7_NPARAMS], b[NJ];
    c7_at_q at;   /* a stop's kinematics and M of q: the next tick's first stage reuses them */
    int where, changed, prepared = 0, rc;
    /* Damping b > 0: Strang splitting, the exact damping (c7_damp_exact) half a tick on either
     * side of the undamped RK4 step, so that no b is too stiff for the tick; b = 0: the RK4 alone */
    const int damped = c7_split_damping(p, p0, b);
    const double *pu = damped ? p0 : p;
    long k;
    *done = 0;
    *contacts = 0;
    for (k = 0; k < n; ++k) {
        const double *qd_start = qd;  /* the tick's start velocity, after the first half flow */
        if (damped) {
            if (!prepared && (rc = c7_prepare(pu, q, &at)) != C7_OK) {
                return rc;
            }
            prepared = 1;
            memcpy(qdh, qd, sizeof qdh);  /* (q, qd) stay the tick's start if it overflows */
            if ((rc = c7_damp_exact(at.M, b, 0.5 * dt, qdh)) != C7_OK) {
                return rc;
            }
            qd_start = qdh;
        }
        rc = c7_rk4_step_at(pu, prepared ? &at : NULL, q, qd_start, tau, dt, qn, qdn, &where);
        if (rc != C7_OK) {
            return rc;
        }
        prepared = 0;
        if (damped) {
            if ((rc = c7_prepare(pu, qn, &at)) != C7_OK ||
                (rc = c7_damp_exact(at.M, b, 0.5 * dt, qdn)) != C7_OK) {
                return rc;
            }
            prepared = 1;
        }
        memcpy(qs, q, sizeof qs);
        memcpy(q, qn, sizeof qn);
        memcpy(qd, qdn, sizeof qdn);
        if (stops) {
            int stop_prepared;
            if ((rc = stops_apply(pu, bounds, q, qd, &changed, contacts, &at, &stop_prepared)) != C7_OK) {
                return rc;
            }
            prepared = stop_prepared || (prepared && !changed);
        }
        /* after the stops (their impulses move the other joints too): a clip only slows a joint
         * or pulls it back towards its start, so a stopped one stays stopped and inside */
        if (c7_hold_speed_limit(qd_limit, dt, qs, q, qd)) {
            prepared = 0;  /* M(q) of another q */
        }
        *done = k + 1;
    }
    return C7_OK;
}
