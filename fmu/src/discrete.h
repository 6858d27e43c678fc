/*
 * discrete.h - the part of model.c that the Co-Simulation models without continuous states share
 * (Cobot7Controller, Cobot7Policy): the Float64 getters and setters (inputs and fixed parameters,
 * checked before anything changes), and the model contract's functions of continuous states,
 * splitting and derivatives, which such a model has none of.
 *
 * Included once, by the model's model.c, after it defines:
 *   static double *variable(ModelData *md, ValueReference vr)   the storage of a variable or NULL
 *   static int isInput(ValueReference vr), static int isParameter(ValueReference vr)
 *   static const char *invalidParameter(const ModelData *md)    the first refused parameter or NULL
 *   MODEL_ROLE                                                  "controller", "policy" (messages)
 * and a ModelData with a step_size (the fixed solver step).
 */
#ifndef DISCRETE_H
#define DISCRETE_H

#include <string.h>

#include "model.h"

static const double START_VALUES[N_VALUE_REFERENCES] = START_VALUES_BY_VR;
static const char *const VARIABLE_NAMES[N_VALUE_REFERENCES] = VARIABLE_NAMES_BY_VR;

static const char *variableName(ValueReference vr)
{
    return (unsigned)vr < (unsigned)N_VALUE_REFERENCES ? VARIABLE_NAMES[vr] : "(unknown)";
}

/* Every variable at its start value (config.h's START_VALUES_BY_VR), the rest of md zero. */
static void startValues(ModelData *md)
{
    int vr;
    memset(md, 0, sizeof(*md));
    for (vr = 0; vr < N_VALUE_REFERENCES; ++vr) {
        double *slot = variable(md, (ValueReference)vr);
        if (slot) {
            *slot = START_VALUES[vr];
        }
    }
}

Status getFloat64(ModelInstance *comp, ValueReference vr, double *value)
{
    double *slot;
    if (vr == vr_time) {
        *value = comp->s.time;
        return OK;
    }
    if (!(slot = variable(&comp->s.modelData, vr))) {
        logError(comp, "%s: unknown value reference %u.", GET_REAL(comp), (unsigned)vr);
        return Error;
    }
    *value = *slot;
    return OK;
}

Status setFloat64(ModelInstance *comp, ValueReference vr, double value)
{
    double *slot = variable(&comp->s.modelData, vr);
    ModelData trial;
    const char *bad;
    if (!slot || vr == vr_time || !(isInput(vr) || isParameter(vr))) {
        logError(comp, "%s: %s (value reference %u) is not an input or a parameter and cannot be "
                 "set.", SET_REAL(comp), variableName(vr), (unsigned)vr);
        return Error;
    }
    if (!isFiniteReal(value)) {
        logError(comp, "%s: %s = %g is not finite (value reference %u).", SET_REAL(comp),
                 variableName(vr), value, (unsigned)vr);
        return Error;
    }
    if (isParameter(vr)) {
        if (!(comp->s.state & (Instantiated | InitializationMode))) {
            logError(comp, "%s: %s is a fixed parameter: set it before initialization mode is "
                     "left.", SET_REAL(comp), variableName(vr));
            return Error;
        }
        trial = comp->s.modelData;
        *variable(&trial, vr) = value;
        if ((bad = invalidParameter(&trial)) != NULL) {
            logError(comp, "%s: %s = %g refused: %s.", SET_REAL(comp), variableName(vr), value,
                     bad);
            return Error;
        }
    }
    *slot = value;
    return OK;
}

size_t getNumberOfContinuousStates(ModelInstance *comp)
{
    (void)comp;
    return NX;
}

Status getContinuousStates(ModelInstance *comp, double x[], size_t nx)
{
    (void)comp; (void)x; (void)nx;
    return OK;
}

Status setContinuousStates(ModelInstance *comp, const double x[], size_t nx)
{
    (void)comp; (void)x; (void)nx;
    return OK;
}

Status getNominalsOfContinuousStates(ModelInstance *comp, double x_nominal[], size_t nx)
{
    (void)comp; (void)x_nominal; (void)nx;
    return OK;
}

Status getDerivatives(ModelInstance *comp, double dx[], size_t nx)
{
    (void)comp; (void)dx; (void)nx;
    return OK;
}

int hasSplitPart(ModelInstance *comp)
{
    (void)comp;
    return 0;  /* no continuous states */
}

void leaveOutSplitPart(ModelInstance *comp, int on)
{
    (void)comp;
    (void)on;
}

Status applySplitPart(ModelInstance *comp, double h)
{
    (void)comp;
    (void)h;
    return OK;
}

double getFixedStepSize(ModelInstance *comp)
{
    return comp->s.modelData.step_size;
}

int firstDivergedState(ModelInstance *comp, const double x[], size_t nx, double *bound)
{
    (void)comp; (void)x; (void)nx; (void)bound;
    return -1;
}

const char *getStateName(ModelInstance *comp, size_t i)
{
    (void)comp; (void)i;
    return "(none)";
}

Status getPartialDerivative(ModelInstance *comp, ValueReference unknown, ValueReference known,
                            double *partialDerivative)
{
    (void)unknown; (void)known; (void)partialDerivative;
    logError(comp, "partial derivatives: not provided by the " MODEL_ROLE
             " (providesDirectionalDerivative=\"false\").");
    return Error;
}

#endif /* DISCRETE_H */
