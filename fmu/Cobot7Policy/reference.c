/*
 * reference.c - the policy FMU's reference (see reference.h): the case's path, TrackRandom's path
 * parameters or Reach's line to the goal, and from it the pose and its rate at each tick (c7ctrl.c c7_path_sample) and the
 * joint reference (csrc/c7ref.c c7_task_reference), as tasks/base.py make_reference computes them
 * in the env: the same C, so the same bits.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "c7ref.h"
#include "model.h"
#include "reference.h"

#define STATIC_CHECK(name, condition) typedef char static_check_##name[(condition) ? 1 : -1]
STATIC_CHECK(ref_params, N_POLICY_REF_PARAMS == C7_NPARAMS);
STATIC_CHECK(ref_clik_opts, N_POLICY_REF_CLIK_OPTS == C7_CLIK_NOPTS);
STATIC_CHECK(ref_opts, N_POLICY_REF_OPTS == C7_REF_NOPTS);
#if !POLICY_REACH && !POLICY_RANDOM
STATIC_CHECK(case_paths, N_POLICY_CASE_PATHS == POLICY_N_CASES * C7_PATH_NPACKED &&
             N_POLICY_CASE_Q0 == POLICY_N_CASES * C7_NJ);
#endif

#define M(v) (comp->s.modelData.v)

static const double REF_PARAMS[N_POLICY_REF_PARAMS] = POLICY_REF_PARAMS;
static const double REF_CLIK_OPTS[N_POLICY_REF_CLIK_OPTS] = POLICY_REF_CLIK_OPTS;
static const double REF_OPTS[N_POLICY_REF_OPTS] = POLICY_REF_OPTS;
#if POLICY_REACH
#define N_KEY 3  /* the goal */
static const double REACH_START[3] = POLICY_REACH_START;
static const double REACH_Q0[C7_NJ] = POLICY_REACH_Q0;
#elif POLICY_RANDOM
#define N_KEY (1 + 3 + 3 + 3 + 1 + 3 + 3 + 1 + 1 + 1 + C7_NJ)  /* the path parameters */
#else
#define N_KEY 1  /* the case */
static const double CASE_PATHS[N_POLICY_CASE_PATHS] = POLICY_CASE_PATHS;
static const double CASE_Q0[N_POLICY_CASE_Q0] = POLICY_CASE_Q0;
#endif

STATIC_CHECK(key, N_KEY <= (int)(sizeof(((struct ModelCache *)0)->key) / sizeof(double)));

void freeModelCache(ModelInstance *comp)
{
    struct ModelCache *c = comp->cache;
    if (c) {
        free(c->eta);
        free(c->eta_dot);
        free(c->q);
        free(c->qd);
        free(c->qdd);
        free(c);
        comp->cache = NULL;
    }
}

#if POLICY_REACH
/* What the reference goes to, for messages. */
static void referenceName(ModelInstance *comp, char *text, size_t size)
{
    snprintf(text, size, "the goal (%.9g, %.9g, %.9g) m", M(goal)[0], M(goal)[1], M(goal)[2]);
}

/* tasks/reach.py ReachTask.reset's Trajectory(Line(start, goal), duration, tool down, tool down),
 * packed as Trajectory._c_path packs it. */
static void makePath(ModelInstance *comp, c7_path *path, const double **q0)
{
    static const double TOOL_DOWN[3] = POLICY_TOOL_DOWN;
    memset(path, 0, sizeof(*path));
    path->kind = C7_PATH_LINE;
    memcpy(path->a, REACH_START, sizeof(path->a));
    memcpy(path->b, M(goal), sizeof(path->b));
    path->s0 = 0.0;
    path->s1 = 1.0;
    path->t_f = POLICY_REACH_T_F;
    memcpy(path->eta2_start, TOOL_DOWN, sizeof(path->eta2_start));
    memcpy(path->eta2_end, TOOL_DOWN, sizeof(path->eta2_end));
    *q0 = REACH_Q0;
}
#elif POLICY_RANDOM
/* What the reference goes to, for messages. */
static void referenceName(ModelInstance *comp, char *text, size_t size)
{
    snprintf(text, size, "the path parameters' %s", M(path_kind) == 0.0 ? "line" : "arc");
}

/* The path parameters in value-reference order (the cache's key). */
static void pathKey(ModelInstance *comp, double *key)
{
    double *k = key;
    *k++ = M(path_kind);
    memcpy(k, M(line_start), 3 * sizeof(double)); k += 3;
    memcpy(k, M(line_end), 3 * sizeof(double)); k += 3;
    memcpy(k, M(arc_center), 3 * sizeof(double)); k += 3;
    *k++ = M(arc_radius);
    memcpy(k, M(arc_e1), 3 * sizeof(double)); k += 3;
    memcpy(k, M(arc_u), 3 * sizeof(double)); k += 3;
    *k++ = M(arc_start_angle);
    *k++ = M(arc_sweep);
    *k++ = M(yaw_change);
    memcpy(k, M(q0), C7_NJ * sizeof(double));
}

/* tasks/track.py random_trajectory's Trajectory(path, RANDOM_DURATION_S, TOOL_DOWN, TOOL_DOWN +
 * [yaw, 0, 0]) of the parameters, packed as Trajectory._c_path packs it: Line(start, end), s from
 * 0 to 1, or Arc(center, radius, e1, u, start_angle, sweep), s from start_angle to start_angle +
 * sweep; the start configuration q0. */
static void makePath(ModelInstance *comp, c7_path *path, const double **q0)
{
    static const double TOOL_DOWN[3] = POLICY_TOOL_DOWN;
    int i;
    memset(path, 0, sizeof(*path));
    if (M(path_kind) == 0.0) {
        path->kind = C7_PATH_LINE;
        memcpy(path->a, M(line_start), sizeof(path->a));
        memcpy(path->b, M(line_end), sizeof(path->b));
        path->s0 = 0.0;
        path->s1 = 1.0;
    } else {
        path->kind = C7_PATH_ARC;
        memcpy(path->centre, M(arc_center), sizeof(path->centre));
        path->radius = M(arc_radius);
        memcpy(path->e1, M(arc_e1), sizeof(path->e1));
        memcpy(path->e2, M(arc_u), sizeof(path->e2));
        path->s0 = M(arc_start_angle);
        path->s1 = M(arc_start_angle) + M(arc_sweep);
    }
    path->t_f = POLICY_RANDOM_T_F;
    for (i = 0; i < 3; ++i) {
        path->eta2_start[i] = TOOL_DOWN[i];
        path->eta2_end[i] = TOOL_DOWN[i] + (i == 0 ? M(yaw_change) : 0.0);
    }
    *q0 = M(q0);
}
#else
/* What the reference goes to, for messages. */
static void referenceName(ModelInstance *comp, char *text, size_t size)
{
    snprintf(text, size, "the case %s", (int)M(path_case) == 0 ? "line" : "circle");
}

/* tasks/track.py paper_reference: the case's path (motion/cases.py paper_case) and start. */
static void makePath(ModelInstance *comp, c7_path *path, const double **q0)
{
    const int i = (int)M(path_case);
    c7_path_unpack(CASE_PATHS + C7_PATH_NPACKED * i, path);
    *q0 = CASE_Q0 + C7_NJ * i;
}
#endif

static Status referenceFailed(ModelInstance *comp, int rc)
{
    char name[96];
    referenceName(comp, name, sizeof name);
    logError(comp, "the policy's reference to %s failed (c7 error %d: %s).", name, rc,
             rc == C7_ERR_LIMITS ? "its CLIK reference leaves the joint limits" :
             rc == C7_ERR_WORKSPACE ? "its path leaves the arm's workspace (the reach sphere, "
                                      "the floor) or is not finite" :
             rc == C7_ERR_TRACKING ? "CLIK loses the path" :
             rc == C7_ERR_SINGULAR_PITCH ? "CLIK meets the orientation at pitch +-90 deg" :
             rc == C7_ERR_ARG || rc == C7_ERR_INPUT ? "a path parameter is outside its domain (an arc's "
                                                     "radius <= 0, axes not orthonormal, a sweep not in "
                                                     "0 < |sweep| <= 2 pi)" :
             "CLIK cannot follow it from the start configuration");
    return Error;
}

static double *allocRows(long rows, int width)
{
    return (double *)malloc((size_t)rows * (size_t)width * sizeof(double));
}

Status updateReference(ModelInstance *comp, int joint)
{
    double key[N_KEY] = {0.0}, step, *work = NULL;
    const double *q0;
    struct ModelCache *c;
    long k, knots = 0;
    int rc = C7_OK;
#if POLICY_REACH
    memcpy(key, M(goal), sizeof(key));
#elif POLICY_RANDOM
    pathKey(comp, key);
#else
    key[0] = M(path_case);
#endif
    if (comp->cache && memcmp(comp->cache->key, key, sizeof(key)) == 0) {
        return comp->cache->rc == C7_OK ? OK : referenceFailed(comp, comp->cache->rc);
    }
    freeModelCache(comp);
    if (!(c = (struct ModelCache *)calloc(1, sizeof(*c)))) {
        logError(comp, "the policy's reference: out of memory.");
        return Error;
    }
    comp->cache = c;
    memcpy(c->key, key, sizeof(key));
    makePath(comp, &c->path, &q0);
    c->n = (long)rint(c->path.t_f / POLICY_DT);  /* check_reference_ticks: round(t_f / dt) */
    if (!POLICY_REACH) {
        c->eta = allocRows(c->n + 1, 6);
        c->eta_dot = allocRows(c->n + 1, 6);
    }
    if (joint) {
        c->q = allocRows(c->n + 1, C7_NJ);
        c->qd = allocRows(c->n + 1, C7_NJ);
        c->qdd = allocRows(c->n + 1, C7_NJ);
        rc = c7_ref_knots(&c->path, REF_OPTS, &knots, &step);
        work = rc == C7_OK ? allocRows(c7_ref_work(knots), 1) : NULL;
    }
    if ((!POLICY_REACH && (!c->eta || !c->eta_dot)) ||
        (joint && rc == C7_OK && (!c->q || !c->qd || !c->qdd || !work))) {
        free(work);
        freeModelCache(comp);  /* not kept: memory may be free on the next call */
        logError(comp, "the policy's reference: out of memory (%ld ticks).", c->n + 1);
        return Error;
    }
    for (k = 0; !POLICY_REACH && rc == C7_OK && k <= c->n; ++k) {  /* make_reference's sample */
        rc = c7_path_sample(&c->path, (double)k * POLICY_DT, c->eta + 6 * k, c->eta_dot + 6 * k,
                            NULL);
    }
    if (joint && rc == C7_OK) {
        rc = c7_task_reference(REF_PARAMS, REF_CLIK_OPTS, REF_OPTS, &c->path, q0, POLICY_DT,
                               c->n + 1, work, c->q, c->qd, c->qdd);
    }
    free(work);
    if ((c->rc = rc) != C7_OK) {
        return referenceFailed(comp, rc);
    }
    return OK;
}
