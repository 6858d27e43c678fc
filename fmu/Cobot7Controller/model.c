/*
 * model.c - Cobot7Controller: the paper's controller (cobot7_env/csrc/c7ctrl.c) behind the model
 * contract of fmu/src/model.h, for a Co-Simulation master that closes it around the arm.
 *
 * No continuous states. At initialisation: the path (eq. 26: the line A-B, or the half circle
 * with diameter AB), the start configuration by IK from q_seed, and the CLIK joint reference
 * Q, QD, QDD of the whole path (eq. 19 with the null-space term, RK4 at step_size) on the
 * nominal model, exactly as `cobot7 cosim` computes them in Python. At each communication point
 * t the outputs are computed torque (eq. 25) from the inputs q_meas, qd_meas to the reference
 * sample k = round((t - startTime) / step_size) (held after the end), the reference itself and
 * the position error (and whether the torque was clipped): a direct function of the inputs
 * (direct feedthrough).
 *
 * The reference depends only on the parameters; it lives in comp->cache (not in the FMU state),
 * computed again whenever the parameters differ from the ones it was computed for (e.g. after
 * fmi2SetFMUstate). config.h (generated from cobot7_env/export/fmu_controller.py) holds every
 * number: the nominal link parameters, tau_max, the CLIK options and the IK defaults.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "c7ctrl.h"
#include "c7geom.h"
#include "model.h"

#define STATIC_CHECK(name, condition) typedef char static_check_##name[(condition) ? 1 : -1]
STATIC_CHECK(n_params, N_C7_PARAMS == C7_NPARAMS);
STATIC_CHECK(n_opts, N_CLIK_OPTS == C7_CLIK_NOPTS);
STATIC_CHECK(nx, NX == 0);
STATIC_CHECK(inputs, vr_qd_meas7 - vr_q_meas1 == 2 * C7_NJ - 1);
STATIC_CHECK(outputs, vr_position_error == vr_eta_d6 + 1 && vr_tau1 == vr_qd_meas7 + 1);
STATIC_CHECK(parameters, vr_A1 == vr_saturated + 1 && vr_step_size == N_VALUE_REFERENCES - 1);
STATIC_CHECK(all_doubles, sizeof(ModelData) % sizeof(double) == 0);  /* checkModelData */

#define M(v) (comp->s.modelData.v)
#define IN_RANGE(vr, first, last) ((vr) >= (first) && (vr) <= (last))

static const double LINK_PARAMS[N_C7_PARAMS] = START_LINK_PARAMS;
static const double CLIK_OPTS[N_CLIK_OPTS] = START_CLIK_OPTS;
static const double TAU_LIMITS[C7_NJ] = TAU_MAX;
/* The storage of a variable, or NULL (time, unknown value references). */
static double *variable(ModelData *md, ValueReference vr)
{
    if (IN_RANGE(vr, vr_q_meas1, vr_q_meas7)) return &md->q_meas[vr - vr_q_meas1];
    if (IN_RANGE(vr, vr_qd_meas1, vr_qd_meas7)) return &md->qd_meas[vr - vr_qd_meas1];
    if (IN_RANGE(vr, vr_tau1, vr_tau7)) return &md->tau[vr - vr_tau1];
    if (IN_RANGE(vr, vr_q_d1, vr_q_d7)) return &md->q_d[vr - vr_q_d1];
    if (IN_RANGE(vr, vr_qd_d1, vr_qd_d7)) return &md->qd_d[vr - vr_qd_d1];
    if (IN_RANGE(vr, vr_eta_d1, vr_eta_d6)) return &md->eta_d[vr - vr_eta_d1];
    if (vr == vr_position_error) return &md->position_error;
    if (vr == vr_saturated) return &md->saturated;
    if (IN_RANGE(vr, vr_A1, vr_A3)) return &md->A[vr - vr_A1];
    if (IN_RANGE(vr, vr_B1, vr_B3)) return &md->B[vr - vr_B1];
    if (vr == vr_shape) return &md->shape;
    if (vr == vr_t_f) return &md->t_f;
    if (IN_RANGE(vr, vr_eta21, vr_eta23)) return &md->eta2[vr - vr_eta21];
    if (IN_RANGE(vr, vr_q_seed1, vr_q_seed7)) return &md->q_seed[vr - vr_q_seed1];
    if (vr == vr_K) return &md->K;
    if (vr == vr_alpha) return &md->alpha;
    if (vr == vr_null_space) return &md->null_space;
    if (vr == vr_kp) return &md->kp;
    if (vr == vr_kd) return &md->kd;
    if (vr == vr_step_size) return &md->step_size;
    return NULL;
}

static int isParameter(ValueReference vr) { return vr >= vr_A1 && vr <= vr_step_size; }
static int isInput(ValueReference vr) { return IN_RANGE(vr, vr_q_meas1, vr_qd_meas7); }

/* The first parameter that no path or controller accepts, or NULL (the ranges the setters
 * check, and what a deserialised state must satisfy too). */
static const char *invalidParameter(const ModelData *md)
{
    if (!(md->shape == 0.0 || md->shape == 1.0)) return "shape (0: line, 1: half circle)";
    if (!(md->t_f >= C7_MIN_DURATION)) return "t_f (>= 1e-6 s)";
    if (!(md->K >= 0.0) || !(md->kp >= 0.0) || !(md->kd >= 0.0)) return "K, kp, kd (>= 0)";
    if (!(md->null_space == 0.0 || md->null_space == 1.0)) return "null_space (0 or 1)";
    if (!(md->step_size >= STEP_SIZE_MIN && md->step_size <= STEP_SIZE_MAX))
        return "step_size (in [STEP_SIZE_MIN, STEP_SIZE_MAX])";
    return NULL;
}

/* --- the reference (comp->cache) -------------------------------------------------------------- */

#define N_KEY (3 + 3 + 1 + 1 + 3 + C7_NJ + 3 + 1)  /* A, B, shape, t_f, eta2, q_seed, K alpha ns, h */

struct ModelCache {
    double key[N_KEY];
    c7_path path;
    double opts[N_CLIK_OPTS];
    long n;
    double *Q, *QD, *QDD;  /* n x 7 each */
    int rc;                /* C7_OK, or the failure these parameters give (kept: not recomputed) */
    const char *what;      /* the step that failed */
};

void freeModelCache(ModelInstance *comp)
{
    if (comp->cache) {
        free(comp->cache->Q);
        free(comp->cache->QD);
        free(comp->cache->QDD);
        free(comp->cache);
        comp->cache = NULL;
    }
}

static void cacheKey(ModelInstance *comp, double *key)
{
    double *k = key;
    memcpy(k, M(A), sizeof(M(A))); k += 3;
    memcpy(k, M(B), sizeof(M(B))); k += 3;
    *k++ = M(shape);
    *k++ = M(t_f);
    memcpy(k, M(eta2), sizeof(M(eta2))); k += 3;
    memcpy(k, M(q_seed), sizeof(M(q_seed))); k += C7_NJ;
    *k++ = M(K);
    *k++ = M(alpha);
    *k++ = M(null_space);
    *k = M(step_size);
}

/* The path of the parameters, as motion/cases.py paper_case builds it: Line(A, B), or
 * Arc(C, R, e1, z x e1 / |z x e1|, 0, pi) with C = (A + B) / 2, R = |AB| / 2, e1 = (A - C) / R. */
static void makePath(ModelInstance *comp, c7_path *path)
{
    int i;
    memset(path, 0, sizeof(*path));
    path->t_f = M(t_f);
    memcpy(path->eta2_start, M(eta2), sizeof(path->eta2_start));
    memcpy(path->eta2_end, M(eta2), sizeof(path->eta2_end));
    if (M(shape) == 0.0) {
        path->kind = C7_PATH_LINE;
        memcpy(path->a, M(A), sizeof(path->a));
        memcpy(path->b, M(B), sizeof(path->b));
    } else {
        double d[3], r2 = 0.0, un;
        path->kind = C7_PATH_ARC;
        for (i = 0; i < 3; ++i) {
            path->centre[i] = (M(A)[i] + M(B)[i]) / 2;
            d[i] = M(B)[i] - M(A)[i];
            r2 += d[i] * d[i];
        }
        path->radius = sqrt(r2) / 2;
        for (i = 0; i < 3; ++i) {
            path->e1[i] = (M(A)[i] - path->centre[i]) / path->radius;
        }
        /* u = [0, 0, 1] x e1 = (-e1y, e1x, 0), normalised */
        un = sqrt(path->e1[1] * path->e1[1] + path->e1[0] * path->e1[0]);
        path->e2[0] = -path->e1[1] / un;
        path->e2[1] = path->e1[0] / un;
        path->e2[2] = 0.0;
        path->s0 = 0.0;
        path->s1 = C7_PI;
    }
}

static Status failed(ModelInstance *comp, const char *what, int rc)
{
    logError(comp, "the controller's reference: %s failed (c7 error %d: %s).", what, rc,
             rc == C7_ERR_IK ? "no in-limit IK solution at A from q_seed" :
             rc == C7_ERR_LIMITS ? "the CLIK path leaves the joint limits" :
             rc == C7_ERR_ARG ? "a path parameter is out of its domain (e.g. A = B, or "
                                "step_size > t_f / 2)" :
             rc == C7_ERR_SINGULAR_PITCH ? "the orientation is at pitch +-90 deg" :
             "the path is not trackable from this start");
    return Error;
}

/* The step `what` failed with c7 code rc: kept with the key, so that an importer that calls again
 * with the same parameters gets the same error at once, not another IK of IK_MAX_ITER iterations. */
static Status keepFailure(ModelInstance *comp, const char *what, int rc)
{
    struct ModelCache *c = comp->cache;
    free(c->Q);
    free(c->QD);
    free(c->QDD);
    c->Q = c->QD = c->QDD = NULL;
    c->n = 0;
    c->rc = rc;
    c->what = what;
    return failed(comp, what, rc);
}

/* The reference of the current parameters, computed unless the cache already holds it (or the
 * failure they give). */
static Status updateReference(ModelInstance *comp)
{
    double key[N_KEY], q0[C7_NJ];
    struct ModelCache *c;
    long n;
    int rc;
    cacheKey(comp, key);
    if (comp->cache && memcmp(comp->cache->key, key, sizeof(key)) == 0) {
        return comp->cache->rc == C7_OK ? OK : failed(comp, comp->cache->what, comp->cache->rc);
    }
    freeModelCache(comp);
    if (!(c = (struct ModelCache *)calloc(1, sizeof(*c)))) {
        logError(comp, "the controller's reference: out of memory.");
        return Error;
    }
    comp->cache = c;
    memcpy(c->key, key, sizeof(key));
    makePath(comp, &c->path);
    memcpy(c->opts, CLIK_OPTS, sizeof(c->opts));
    for (rc = 0; rc < 6; ++rc) {
        c->opts[C7_CLIK_K + rc] = M(K);
    }
    c->opts[C7_CLIK_ALPHA] = M(alpha);
    c->opts[C7_CLIK_NULL] = M(null_space);
    if ((rc = c7_reference_length(&c->path, M(step_size), &n)) != C7_OK) {
        return keepFailure(comp, "the number of samples", rc);
    }
    c->Q = (double *)malloc((size_t)n * C7_NJ * sizeof(double));
    c->QD = (double *)malloc((size_t)n * C7_NJ * sizeof(double));
    c->QDD = (double *)malloc((size_t)n * C7_NJ * sizeof(double));
    if (!c->Q || !c->QD || !c->QDD) {
        freeModelCache(comp);  /* not kept: memory may be free on the next call */
        logError(comp, "the controller's reference: out of memory (%ld samples).", n);
        return Error;
    }
    if ((rc = c7_solve_ik(LINK_PARAMS, c->opts, M(A), M(eta2), M(q_seed), IK_TOL, IK_MAX_ITER,
                          IK_MARGIN, q0)) != C7_OK) {
        return keepFailure(comp, "the start configuration (IK)", rc);
    }
    if ((rc = c7_reference(LINK_PARAMS, c->opts, &c->path, q0, M(step_size), n, c->Q, c->QD,
                           c->QDD)) != C7_OK) {
        return keepFailure(comp, "the CLIK path", rc);
    }
    c->n = n;
    return OK;
}

/* --- the model contract -------------------------------------------------------------------- */

#define MODEL_ROLE "controller"
#include "discrete.h"  /* the Float64 access and the contract of no continuous states */

void setStartValues(ModelInstance *comp)
{
    ModelData *md = &comp->s.modelData;
    startValues(md);
}

Status calculateValues(ModelInstance *comp)
{
    const struct ModelCache *c;
    double T[16], t, e2 = 0.0, rate[6], kp[C7_NJ], kd[C7_NJ];
    long k;
    int rc, i, saturated = 0;
    Status status;
    if ((status = updateReference(comp)) > Warning) {
        return status;
    }
    for (i = 0; i < C7_NJ; ++i) {  /* the same gains on every joint (docs/model.md#gains) */
        kp[i] = M(kp);
        kd[i] = M(kd);
    }
    c = comp->cache;
    t = (comp->s.time - comp->s.startTime) / M(step_size);
    k = t <= 0.0 ? 0 : t >= (double)(c->n - 1) ? c->n - 1 : (long)floor(t + 0.5);
    memcpy(M(q_d), c->Q + C7_NJ * k, sizeof(M(q_d)));
    memcpy(M(qd_d), c->QD + C7_NJ * k, sizeof(M(qd_d)));
    if ((rc = c7_path_sample(&c->path, (double)k * M(step_size), M(eta_d), rate, NULL)) != C7_OK ||
        (rc = c7_computed_torque(LINK_PARAMS, M(q_meas), M(qd_meas), c->Q + C7_NJ * k,
                                 c->QD + C7_NJ * k, c->QDD + C7_NJ * k, kp, kd, TAU_LIMITS,
                                 M(tau), &saturated)) != C7_OK ||
        (rc = c7_fk(LINK_PARAMS, M(q_meas), T)) != C7_OK) {
        logError(comp, "the controller's output at t = %.9g s failed (c7 error %d: the measured "
                 "state gives no finite torque).", comp->s.time, rc);
        return Error;
    }
    for (i = 0; i < 3; ++i) {
        const double d = T[4 * i + 3] - M(eta_d)[i];
        e2 += d * d;
    }
    M(position_error) = sqrt(e2);
    M(saturated) = saturated ? 1.0 : 0.0;
    return OK;
}

Status checkParameters(ModelInstance *comp)
{
    const char *bad = invalidParameter(&comp->s.modelData);
    if (bad) {
        logError(comp, "invalid parameters: %s.", bad);
        return Error;
    }
    return updateReference(comp);  /* a path that cannot be tracked fails here, not later */
}

Status eventUpdate(ModelInstance *comp)
{
    comp->s.isDirtyValues = 1;  /* a new sample: the outputs follow the time */
    return OK;
}

Status checkModelData(ModelInstance *comp, const ModelData *md, const char *function)
{
    const double *x = (const double *)md;
    const char *bad = invalidParameter(md);
    size_t i;
    if (!bad && !(md->saturated == 0.0 || md->saturated == 1.0)) {
        bad = "saturated (0 or 1)";
    }
    for (i = 0; !bad && i < sizeof(*md) / sizeof(double); ++i) {
        if (!isFiniteReal(x[i])) {
            bad = "a value is not finite";
        }
    }
    if (bad) {
        logError(comp, "%s: the state's model data is invalid: %s.", function, bad);
        return Error;
    }
    return OK;
}
