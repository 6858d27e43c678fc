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

Status rk4Step(ModelInstance *comp, double h)
{
    double x[NX], xs[NX], k1[NX], k2[NX], k3[NX], k4[NX];
    const double half = 0.5 * h;
    const size_t nx = getNumberOfContinuousStates(comp);
    size_t i;
    Status status;

    if (nx != NX) {
        logError(comp, "rk4Step: the model reports %u continuous states, config.h says %u.",
                 (unsigned)nx, (unsigned)NX);
        return Error;
    }
    if ((status = getContinuousStates(comp, x, nx)) > Warning) {
        return status;
    }
    /* The stage order and arithmetic match cobot7's c7_rk4_step, so that both give the same
     * bits for the same problem. */
    if ((status = getDerivatives(comp, k1, nx)) > Warning) {
        return status;
    }
    for (i = 0; i < nx; ++i) {
        xs[i] = x[i] + half * k1[i];
    }
    if ((status = setContinuousStates(comp, xs, nx)) > Warning ||
        (status = getDerivatives(comp, k2, nx)) > Warning) {
        return status;
    }
    for (i = 0; i < nx; ++i) {
        xs[i] = x[i] + half * k2[i];
    }
    if ((status = setContinuousStates(comp, xs, nx)) > Warning ||
        (status = getDerivatives(comp, k3, nx)) > Warning) {
        return status;
    }
    for (i = 0; i < nx; ++i) {
        xs[i] = x[i] + h * k3[i];
    }
    if ((status = setContinuousStates(comp, xs, nx)) > Warning ||
        (status = getDerivatives(comp, k4, nx)) > Warning) {
        return status;
    }
    for (i = 0; i < nx; ++i) {
        xs[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (!isFiniteReal(xs[i])) {
            logError(comp, "rk4Step: continuous state %u became %g at t = %.9g s (the model "
                     "diverged; reduce the step size or the inputs).", (unsigned)i, xs[i],
                     comp->s.time);
            return Error;
        }
    }
    return setContinuousStates(comp, xs, nx);
}

Status doCommunicationStep(ModelInstance *comp, double currentCommunicationPoint,
                           double communicationStepSize)
{
    const double h = getFixedStepSize(comp);
    /* Times closer than a millionth of a solver step are equal (1 ns at h = 1 ms): far above
     * the rounding of any master's time arithmetic, far below any meaningful step. */
    const double tol = 1e-6 * h;
    double endTime, rest;
    Status status = OK;

    if (!isFiniteReal(currentCommunicationPoint) || !isFiniteReal(communicationStepSize)) {
        logError(comp, "fmi2DoStep: currentCommunicationPoint = %g and communicationStepSize = "
                 "%g must be finite.", currentCommunicationPoint, communicationStepSize);
        return Error;
    }
    if (communicationStepSize <= 0.0) {
        logError(comp, "fmi2DoStep: communicationStepSize = %g must be > 0.",
                 communicationStepSize);
        return Error;
    }
    if (fabs(currentCommunicationPoint - comp->s.time) > tol) {
        logError(comp, "fmi2DoStep: currentCommunicationPoint = %.17g s differs from the FMU's "
                 "time %.17g s (steps must be contiguous; use fmi2SetFMUstate to go back).",
                 currentCommunicationPoint, comp->s.time);
        return Error;
    }
    endTime = currentCommunicationPoint + communicationStepSize;
    while (comp->s.anchorTime + (double)(comp->s.nSteps + 1) * h <= endTime + tol) {
        if ((status = rk4Step(comp, h)) > Warning) {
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
        logEvent(comp, "fmi2DoStep: communicationStepSize = %.17g s is not a multiple of the "
                 "solver step %.17g s: last substep shortened to %.17g s.",
                 communicationStepSize, h, rest);
        if ((status = rk4Step(comp, rest)) > Warning) {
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
