/*
 * reference.h - the policy FMU's reference (reference.c), computed from its parameters with the C
 * the env calls and kept in comp->cache (no part of the FMU state: a function of the parameters).
 */
#ifndef POLICY_REFERENCE_H
#define POLICY_REFERENCE_H

#include "c7ctrl.h"
#include "model.h"

struct ModelCache {
    double key[32];         /* the case, the path parameters (TrackRandom) or the goal (Reach) it
                               was computed for (the first N_KEY of reference.c) */
    c7_path path;           /* the case's path, the parameters', or Reach's line to the goal */
    long n;                 /* the last tick of the motion (tasks/base.py Reference.n) */
    double *eta, *eta_dot;  /* Track: the pose and its rate at the ticks, (n + 1) x 6 each */
    double *q, *qd, *qdd;   /* the joint reference, (n + 1) x 7 each; NULL unless `joint` */
    int rc;                 /* C7_OK, or the failure these parameters give (kept: not recomputed) */
};

/* The reference of the current parameters into comp->cache, unless it holds it already (or the
 * failure they give: the same Error again, at once). `joint`: with the joint reference (the
 * residual mode reads it). An Error names the case or the goal and what failed. */
Status updateReference(ModelInstance *comp, int joint);

#endif /* POLICY_REFERENCE_H */
