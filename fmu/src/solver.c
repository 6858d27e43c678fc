/*
 * solver.c - the fixed-step solver of Co-Simulation: classical RK4 on the model's continuous
 * states, inputs held constant over the step (zero-order hold, as a fixed-step master such as
 * Simulink's applies them).
 *
 * Time is never accumulated: after k full steps since the grid anchor it is
 * anchorTime + k * h, so that 1000 steps of 1 ms end at exactly 1.0 s (Reference-FMUs rule).
 */
#include <math.h>

#include "model.h"

/* Divergence is the step's fault, not a setter's: report it from fmi2DoStep, naming the time,
 * the RK4 stage and the first bad state, and put the states back to the start of the substep so
 * that the outputs stay the last finite ones. */
static Status diverged(ModelInstance *comp, const double x0[], const double xs[], size_t nx,
                       const char *where, double h)
{
    double bound = 0.0;
    const int i = firstDivergedState(comp, xs, nx, &bound);
    if (i < 0) {
        return OK;
    }
    if (isFiniteReal(xs[i])) {
        logError(comp, "%s: the solution diverged in the RK4 step from t = %.9g s to "
                 "%.9g s (%s): %s = %g is beyond the runaway bound %g (reduce step_size or the "
                 "inputs).", DO_STEP(comp), comp->s.time, comp->s.time + h, where,
                 getStateName(comp, (size_t)i), xs[i], bound);
    } else {
        logError(comp, "%s: the solution diverged in the RK4 step from t = %.9g s to "
                 "%.9g s (%s): %s = %g is not finite (reduce step_size or the inputs).", DO_STEP(comp),
                 comp->s.time, comp->s.time + h, where, getStateName(comp, (size_t)i), xs[i]);
    }
    (void)setContinuousStates(comp, x0, nx);
    return Error;
}

/* One RK4 stage: xs = x + a * k, checked, set as the model's states, and k_next = f(xs). */
static Status stage(ModelInstance *comp, const double x[], const double k[], double a,
                    double xs[], double kNext[], size_t nx, const char *name, double h)
{
    size_t i;
    Status status;
    for (i = 0; i < nx; ++i) {
        xs[i] = x[i] + a * k[i];
    }
    if ((status = diverged(comp, x, xs, nx, name, h)) > Warning ||
        (status = setContinuousStates(comp, xs, nx)) > Warning ||
        (status = getDerivatives(comp, kNext, nx)) > Warning) {
        return status;
    }
    return OK;
}

static Status rk4Plain(ModelInstance *comp, double h)
{
    double x[NX_ALLOC], xs[NX_ALLOC], k1[NX_ALLOC], k2[NX_ALLOC], k3[NX_ALLOC], k4[NX_ALLOC];
    const double half = 0.5 * h;
    const size_t nx = getNumberOfContinuousStates(comp);
    size_t i;
    Status status;

    if (nx == 0) {
        return OK;  /* a model without continuous states (e.g. a sampled controller) */
    }
    if (nx != NX) {
        logError(comp, "rk4Step: the model reports %u continuous states, config.h says %u.",
                 (unsigned)nx, (unsigned)NX);
        return Error;
    }
    if ((status = getContinuousStates(comp, x, nx)) > Warning ||
        (status = getDerivatives(comp, k1, nx)) > Warning) {
        return status;
    }
    /* The stage order and arithmetic match cobot7's c7_rk4_step, so that both give the same
     * bits for the same problem. */
    if ((status = stage(comp, x, k1, half, xs, k2, nx, "stage 2", h)) > Warning ||
        (status = stage(comp, x, k2, half, xs, k3, nx, "stage 3", h)) > Warning ||
        (status = stage(comp, x, k3, h, xs, k4, nx, "stage 4", h)) > Warning) {
        return status;
    }
    for (i = 0; i < nx; ++i) {
        xs[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    if ((status = diverged(comp, x, xs, nx, "the update", h)) > Warning) {
        return status;
    }
    return setContinuousStates(comp, xs, nx);
}

/* One solver step: RK4, or with a split part (a stiff damping), its exact flow for h / 2, RK4 of
 * the rest, its exact flow for h / 2 (Strang splitting: second order, stable for any damping). */
Status rk4Step(ModelInstance *comp, double h)
{
    Status status;
    if (getNumberOfContinuousStates(comp) == 0 || !hasSplitPart(comp)) {
        return rk4Plain(comp, h);
    }
    if ((status = applySplitPart(comp, 0.5 * h)) > Warning) {
        return status;
    }
    leaveOutSplitPart(comp, 1);
    status = rk4Plain(comp, h);
    leaveOutSplitPart(comp, 0);
    if (status > Warning) {
        return status;
    }
    return applySplitPart(comp, 0.5 * h);
}

#if NZ > 0
/* Event location: an event is placed within this fraction of the solver step (1 ps at 1 ms);
 * each step may hold at most MAX_EVENTS_PER_STEP events (more is chattering, refused). */
#define EVENT_TIME_TOL 1e-9
#define MAX_EVENTS_PER_STEP 64

/* Whether an indicator changed sign from z0 to z1; zero counts as positive (after an event an
 * indicator starts at zero, e.g. a joint released on its limit: it must not leave unseen). */
static int crossed(const double z0[], const double z1[])
{
    int i;
    for (i = 0; i < NZ; ++i) {
        if ((z0[i] >= 0.0 && z1[i] < 0.0) || (z0[i] < 0.0 && z1[i] >= 0.0)) {
            return 1;
        }
    }
    return 0;
}

/* One solver step of length h with state events: an RK4 step; if an indicator changed sign in
 * it, the event time is found by bisection on the step length (each trial one RK4 step from the
 * step's start, to EVENT_TIME_TOL * h), the state is taken just past it, eventUpdate handles the
 * event, and the rest of the step follows from there. */
static Status eventStep(ModelInstance *comp, double h)
{
    double x0[NX_ALLOC], z0[NZ], z1[NZ];
    const size_t nx = getNumberOfContinuousStates(comp);
    const double tol = EVENT_TIME_TOL * h;
    double rest = h;
    int events = 0;
    Status status;
    while (rest > 0.0) {
        double lo = 0.0, hi = rest;
        if ((status = getContinuousStates(comp, x0, nx)) > Warning ||
            (status = getEventIndicators(comp, z0, NZ)) > Warning ||
            (status = rk4Step(comp, rest)) > Warning ||
            (status = getEventIndicators(comp, z1, NZ)) > Warning) {
            return status;
        }
        if (!crossed(z0, z1)) {
            return OK;
        }
        while (hi - lo > tol) {
            const double mid = 0.5 * (lo + hi);
            if ((status = setContinuousStates(comp, x0, nx)) > Warning ||
                (status = rk4Step(comp, mid)) > Warning ||
                (status = getEventIndicators(comp, z1, NZ)) > Warning) {
                return status;
            }
            if (crossed(z0, z1)) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        if ((status = setContinuousStates(comp, x0, nx)) > Warning ||
            (status = rk4Step(comp, hi)) > Warning) {
            return status;
        }
        logEvent(comp, "%s: state event at t = %.17g s (within %.3g s).", DO_STEP(comp),
                 comp->s.time + (h - rest) + hi, tol);
        if ((status = eventUpdate(comp)) > Warning) {
            return status;
        }
        if (++events > MAX_EVENTS_PER_STEP) {
            logError(comp, "%s: more than %d state events in the solver step from t = %.17g s "
                     "(chattering).", DO_STEP(comp), MAX_EVENTS_PER_STEP, comp->s.time);
            return Error;
        }
        rest -= hi;
    }
    return OK;
}
#endif

/* One solver step of length h: with state events where the model has active ones. */
static Status solverStep(ModelInstance *comp, double h)
{
#if NZ > 0
    if (eventsActive(comp)) {
        return eventStep(comp, h);
    }
#endif
    return rk4Step(comp, h);
}

/* The arguments of fmi2DoStep: finite, a step > 0 that needs at most MAX_SUBSTEPS RK4 steps
 * of h, from the FMU's own time (within tol). */
static Status checkStep(ModelInstance *comp, double currentCommunicationPoint,
                        double communicationStepSize, double h, double tol)
{
    if (!isFiniteReal(currentCommunicationPoint) || !isFiniteReal(communicationStepSize)) {
        logError(comp, "%s: currentCommunicationPoint = %g and communicationStepSize = "
                 "%g must be finite.", DO_STEP(comp), currentCommunicationPoint, communicationStepSize);
        return Error;
    }
    if (communicationStepSize <= 0.0) {
        logError(comp, "%s: communicationStepSize = %g must be > 0.", DO_STEP(comp),
                 communicationStepSize);
        return Error;
    }
    if (fabs(currentCommunicationPoint - comp->s.time) > tol) {
        logError(comp, "%s: currentCommunicationPoint = %.17g s differs from the FMU's "
                 "time %.17g s (steps must be contiguous; set a saved FMU state to go back).",
                 DO_STEP(comp),
                 currentCommunicationPoint, comp->s.time);
        return Error;
    }
    /* "if the environment tries to compute past stopTime the FMU has to return fmi2Error" (FMI
     * 2.0.4 section 2.1.6, fmi2SetupExperiment; FMI 3.0 the same of fmi3EnterInitializationMode);
     * a communication point within tol of stopTime is stopTime */
    if (comp->stopTimeDefined &&
        currentCommunicationPoint + communicationStepSize > comp->stopTime + tol) {
        logError(comp, "%s: the step from %.17g s by %.17g s ends after stopTime = %.17g s "
                 "(defined in %s).", DO_STEP(comp), currentCommunicationPoint,
                 communicationStepSize, comp->stopTime,
                 API_NAME(comp, "fmi2SetupExperiment", "fmi3EnterInitializationMode"));
        return Error;
    }
    /* A bounded step: refuse up front what would take more than MAX_SUBSTEPS RK4 steps, and
     * count them too (at a time so large that t + h == t, the loop would never end). */
    if (communicationStepSize / h > (double)MAX_SUBSTEPS) {
        logError(comp, "%s: communicationStepSize = %g s needs %.3g RK4 steps of "
                 "step_size = %g s, more than MAX_SUBSTEPS = %d; use shorter communication "
                 "steps.", DO_STEP(comp), communicationStepSize, communicationStepSize / h, h, MAX_SUBSTEPS);
        return Error;
    }
    return OK;
}

Status doCommunicationStep(ModelInstance *comp, double currentCommunicationPoint,
                           double communicationStepSize)
{
    const double h = getFixedStepSize(comp);
    /* Times closer than a millionth of a solver step are equal (1 ns at h = 1 ms): far above
     * the rounding of any master's time arithmetic, far below any meaningful step. */
    const double tol = 1e-6 * h;
    double endTime, rest;
    long substeps = 0;
    Status status = OK;

    if ((status = checkStep(comp, currentCommunicationPoint, communicationStepSize, h, tol)) >
        Warning) {
        return status;
    }
    endTime = currentCommunicationPoint + communicationStepSize;
#if NZ > 0
    /* the inputs set since the last step may engage or release a stop: an event at the
     * communication point, before the step */
    if (eventsActive(comp) && (status = eventUpdate(comp)) > Warning) {
        return status;
    }
#endif
    /* Where a double's resolution is coarser than h, the step grid stands still: refuse that up
     * front rather than after MAX_SUBSTEPS steps that advance nothing (found by fuzz/) */
    if (!(comp->s.anchorTime + (double)(comp->s.nSteps + 1) * h > comp->s.time)) {
        logError(comp, "%s: at t = %.17g s the time no longer advances by step_size = %g s (a "
                 "double's resolution is coarser there).", DO_STEP(comp), comp->s.time, h);
        return Error;
    }
    while (comp->s.anchorTime + (double)(comp->s.nSteps + 1) * h <= endTime + tol) {
        if (++substeps > MAX_SUBSTEPS) {
            logError(comp, "%s: more than MAX_SUBSTEPS = %d RK4 steps from t = %.17g s "
                     "(time no longer advances by step_size = %g s at this magnitude).", DO_STEP(comp),
                     MAX_SUBSTEPS, currentCommunicationPoint, h);
            return Error;
        }
        if ((status = solverStep(comp, h)) > Warning) {
            return status;
        }
        comp->s.nSteps += 1;
        comp->s.time = comp->s.anchorTime + (double)comp->s.nSteps * h;
        if ((status = eventUpdate(comp)) > Warning) {
            return status;
        }
    }
    rest = endTime - comp->s.time;
    if (rest > tol) {
        /* Not a multiple of h: one shorter step to the communication point, and the step
         * grid restarts there. */
        logEvent(comp, "%s: communicationStepSize = %.17g s is not a multiple of the "
                 "solver step %.17g s: last substep shortened to %.17g s.", DO_STEP(comp),
                 communicationStepSize, h, rest);
        if ((status = solverStep(comp, rest)) > Warning) {
            return status;
        }
        comp->s.anchorTime = endTime;
        comp->s.nSteps = 0;
        comp->s.time = endTime;
        if ((status = eventUpdate(comp)) > Warning) {
            return status;
        }
    }
    comp->s.isDirtyValues = 1;
    return status;
}
