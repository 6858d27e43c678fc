/* c7mode.c: the control modes' per-tick work and the ideal plant's env step (see c7mode.h).
 * Each line names the Python it follows (envs/modes.py, envs/arm.py); the operations are the
 * same, in the same order, so the results are the same bits (no contraction: -std=c99). */
#include <math.h>
#include <string.h>

#include "c7clik.h"
#include "c7ctrl.h"
#include "c7geom.h"
#include "c7mode.h"
#include "c7plant.h"

#define NJ C7_NJ

static const double ZERO7[NJ] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};

/* np.clip(x, lo, hi) on a float: numpy's _NPY_MIN(_NPY_MAX(x, lo), hi) (NaN propagates). */
static double np_clip(double x, double lo, double hi)
{
    const double m = (isnan(x) || x > lo) ? x : lo;
    return (isnan(m) || m < hi) ? m : hi;
}

int c7_mode_begin(const double *cfg, double *st, const double *a)
{
    int i, kind, na;
    if (!cfg || !st || !a) {
        return C7_ERR_NULL;
    }
    kind = (int)cfg[C7_MODE_KIND];
    na = kind == C7_MODE_TASK ? 6 : NJ;
    if (!c7_all_finite(a, na)) {
        return C7_ERR_INPUT;
    }
    memcpy(st + C7_MODE_ACTION, a, (size_t)na * sizeof(double));
    st[C7_MODE_SAT] = 0.0;
    st[C7_MODE_EFFORT] = 0.0;
    if (kind == C7_MODE_TASK) { /* TaskMode.begin */
        const double n = cfg[C7_MODE_NTICKS];
        for (i = 0; i < 6; ++i) {
            st[C7_MODE_V_NEW + i] = a[i] * cfg[C7_MODE_SCALE + i];
            st[C7_MODE_DV + i] = (st[C7_MODE_V_NEW + i] - st[C7_MODE_V_PREV + i]) / n;
        }
    }
    return C7_OK;
}

void c7_mode_end(const double *cfg, double *st)
{
    if (cfg && st && (int)cfg[C7_MODE_KIND] == C7_MODE_TASK) {
        memcpy(st + C7_MODE_V_PREV, st + C7_MODE_V_NEW, 6 * sizeof(double));
    }
}

/* TaskMode._advance(v_prev + (k + 0.5) dv) into nst (a copy of st): the goal (q_r, qd_r, qdd_r). */
static int task_advance(const double *cfg, const double *st, double *nst, long k, double *q_d,
                        double *qd_d, double *qdd_d)
{
    const double dt = cfg[C7_MODE_DT], pitch = cfg[C7_MODE_PITCH];
    const double *box = cfg + C7_MODE_BOX, *eta_c = st + C7_MODE_ETA_C, *q_r = st + C7_MODE_Q_R;
    const double kh = (double)k + 0.5;
    double v[6], nxt[6], lam2, hi;
    int i, rc;
    for (i = 0; i < 6; ++i) {
        v[i] = st[C7_MODE_V_PREV + i] + kh * st[C7_MODE_DV + i];
        nxt[i] = eta_c[i] + v[i] * dt;
    }
    for (i = 0; i < 3; ++i) { /* nxt[:3] = np.clip(nxt[:3], *TASK_BOX) */
        nxt[i] = np_clip(nxt[i], box[i], box[3 + i]);
    }
    /* nxt[4] = min(max(nxt[4], -PITCH), PITCH): Python's max(a, b) is b if b > a, else a */
    hi = -pitch > nxt[4] ? -pitch : nxt[4];
    nxt[4] = pitch < hi ? pitch : hi;
    for (i = 0; i < 6; ++i) {
        v[i] = (nxt[i] - eta_c[i]) / dt;
    }
    if (!c7_all_finite(nxt, 6) || !c7_all_finite(v, 6) || !c7_all_finite(q_r, NJ)) {
        return C7_ERR_INPUT;
    }
    rc = c7_clik_rate(cfg + C7_MODE_PARAMS, q_r, eta_c, v, cfg + C7_MODE_OPTS, qd_d, &lam2);
    if (rc == C7_ERR_SINGULAR_PITCH) { /* fk(q_r) at pitch +-90 deg: hold the reference a tick */
        memcpy(qd_d, ZERO7, sizeof ZERO7);
    } else if (rc != C7_OK) {
        return rc;
    } else if (!c7_all_finite(qd_d, NJ)) {
        return C7_ERR_INPUT;
    }
    for (i = 0; i < NJ; ++i) {
        q_d[i] = q_r[i];
        qdd_d[i] = (qd_d[i] - st[C7_MODE_QD_R + i]) / dt; /* backward difference */
        nst[C7_MODE_Q_R + i] = q_r[i] + qd_d[i] * dt;
        nst[C7_MODE_QD_R + i] = qd_d[i];
    }
    memcpy(nst + C7_MODE_ETA_C, nxt, sizeof nxt);
    return C7_OK;
}

/* c7_mode_tick into nst (st copied first), st itself untouched. */
static int mode_tick(const double *cfg, const double *st, double *nst, const c7_mode_ref *ref,
                     long tick, long k, const double *q, const double *qd, const double *noise,
                     double *u)
{
    const int kind = (int)cfg[C7_MODE_KIND];
    const double *tau_max = cfg + C7_MODE_TAU_MAX, *scale = cfg + C7_MODE_SCALE;
    const double *a = st + C7_MODE_ACTION;
    double goal[3][NJ], e = 0.0;
    const double *q_d, *qd_d, *qdd_d;
    int j, rc, sat = 0;
    memcpy(nst, st, C7_MODE_NST * sizeof(double));
    if (kind == C7_MODE_TORQUE) { /* TorqueMode.torque */
        for (j = 0; j < NJ; ++j) {
            u[j] = a[j] * scale[j];
        }
    } else {
        if (kind == C7_MODE_TASK) {
            if ((rc = task_advance(cfg, st, nst, k, goal[0], goal[1], goal[2])) != C7_OK) {
                return rc;
            }
            q_d = goal[0], qd_d = goal[1], qdd_d = goal[2];
        } else if (!ref || !ref->q || !ref->qd || !ref->qdd) {
            return C7_ERR_NULL;
        } else if (tick >= ref->n) { /* Reference.joint: at rest at the end point */
            q_d = ref->q + NJ * ref->n, qd_d = ZERO7, qdd_d = ZERO7;
        } else {
            q_d = ref->q + NJ * tick, qd_d = ref->qd + NJ * tick, qdd_d = ref->qdd + NJ * tick;
        }
        /* eq. (25), unsaturated: modes._tracking_torque (C7_ERR_INPUT on a non-finite state) */
        rc = c7_computed_torque(cfg + C7_MODE_PARAMS, q, qd, q_d, qd_d, qdd_d, cfg + C7_MODE_KP,
                                cfg + C7_MODE_KD, NULL, u, NULL);
        if (rc != C7_OK) {
            return rc;
        }
        if (kind == C7_MODE_RESIDUAL) {
            for (j = 0; j < NJ; ++j) {
                u[j] = u[j] + a[j] * scale[j];
            }
        }
    }
    if (noise) {
        for (j = 0; j < NJ; ++j) {
            u[j] = u[j] + noise[j];
        }
    }
    for (j = 0; j < NJ; ++j) { /* np.any(np.abs(u) > tau_max) */
        sat |= fabs(u[j]) > tau_max[j];
    }
    for (j = 0; sat && j < NJ; ++j) {
        u[j] = np_clip(u[j], -tau_max[j], tau_max[j]);
    }
    for (j = 0; j < NJ; ++j) { /* np.mean((u / tau_max) ** 2): numpy sums 7 numbers in order */
        const double x = u[j] / tau_max[j];
        e += x * x;
    }
    e = e / (double)NJ;
    if (!isfinite(e)) { /* the Python loop ends the step there */
        return C7_ERR_INPUT;
    }
    if (sat) {
        nst[C7_MODE_SAT] = 1.0;
    }
    nst[C7_MODE_EFFORT] = st[C7_MODE_EFFORT] + e;
    return C7_OK;
}

int c7_mode_tick(const double *cfg, double *st, const c7_mode_ref *ref, long tick, long k,
                 const double *q, const double *qd, const double *noise, double *u)
{
    double nst[C7_MODE_NST];
    int rc;
    if (!cfg || !st || !q || !qd || !u) {
        return C7_ERR_NULL;
    }
    if ((rc = mode_tick(cfg, st, nst, ref, tick, k, q, qd, noise, u)) == C7_OK) {
        memcpy(st, nst, sizeof nst);
    }
    return rc;
}

int c7_mode_ideal_step(const double *cfg, double *st, const c7_mode_ref *ref, long tick, long k0,
                       long n, const double *noise, const double *pp, const double *bounds,
                       const double *qd_limit, int stops, double *q, double *qd, long *done,
                       int *contacts)
{
    double nst[C7_MODE_NST], u[NJ];
    const double dt = cfg ? cfg[C7_MODE_DT] : 0.0;
    long k, one;
    int rc, hit;
    if (!cfg || !st || !pp || !bounds || !qd_limit || !q || !qd || !done || !contacts) {
        return C7_ERR_NULL;
    }
    *done = k0;
    *contacts = 0;
    for (k = k0; k < n; ++k) {
        rc = mode_tick(cfg, st, nst, ref, tick + (k - k0), k, q, qd, noise ? noise + NJ * k : NULL, u);
        if (rc != C7_OK) {
            return rc;
        }
        /* plant.step(u): IdealPlant.step_many(u, 1) */
        if ((rc = c7_ideal_run(pp, bounds, qd_limit, stops, u, dt, 1, q, qd, &one, &hit)) != C7_OK) {
            return rc;
        }
        memcpy(st, nst, sizeof nst);
        *contacts = hit;
        *done = k + 1;
    }
    return C7_OK;
}
