/*
 * fmi2Functions.c - the FMI 2.0 API (Model Exchange and Co-Simulation) over the model contract
 * of model.h, after modelica/Reference-FMUs.
 *
 * Every function first checks that the instance is in a state that allows it: each call has a
 * mask MASK_fmi2<Name> of the states (model.h) of the FMI 2.0 state machine in which it may be
 * called (FMI 2.0.4, sections 3.2.3 and 4.2.4); other calls are refused with fmi2Error and a
 * logged message, and leave the instance as it was. Every other fmi2Error (a bad argument such
 * as a NULL pointer or an unknown log category, a refused value, a failed step, a refused FMU
 * state) terminates the instance, as in the Reference-FMUs' wrapper (its CALL and
 * ASSERT_NOT_NULL): afterwards only the getters, fmi2SetFMUstate, fmi2Reset and
 * fmi2FreeInstance are allowed. fmi2Fatal (never returned today) would end it (StartAndEnd).
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define API_STATUS fmi2Status
#include "api.h"

/* Both interfaces live in one binary; config.h names the model. */
#if !defined(MODEL_IDENTIFIER) || !defined(INSTANTIATION_TOKEN) || !defined(NX)
#error "config.h must define MODEL_IDENTIFIER, INSTANTIATION_TOKEN and NX"
#endif

/* --- masks: the states in which each call is allowed ------------------------------------- */

#define ALL_STATES (StartAndEnd | Instantiated | InitializationMode | EventMode \
                    | ContinuousTimeMode | StepComplete | StepInProgress | StepFailed \
                    | StepCanceled | Terminated)
#define AFTER_INSTANTIATION (Instantiated | InitializationMode | EventMode | ContinuousTimeMode \
                             | StepComplete | StepFailed | StepCanceled | Terminated)

#define MASK_fmi2GetTypesPlatform        ALL_STATES
#define MASK_fmi2GetVersion              ALL_STATES
#define MASK_fmi2SetDebugLogging         AFTER_INSTANTIATION
#define MASK_fmi2Instantiate             StartAndEnd
#define MASK_fmi2SetupExperiment         Instantiated
#define MASK_fmi2EnterInitializationMode Instantiated
#define MASK_fmi2ExitInitializationMode  InitializationMode
#define MASK_fmi2Terminate               (EventMode | ContinuousTimeMode | StepComplete \
                                          | StepFailed)
#define MASK_fmi2Reset                   AFTER_INSTANTIATION
#define MASK_fmi2GetReal                 (InitializationMode | EventMode | ContinuousTimeMode \
                                          | StepComplete | StepFailed | StepCanceled \
                                          | Terminated)
#define MASK_fmi2GetInteger              MASK_fmi2GetReal
#define MASK_fmi2GetBoolean              MASK_fmi2GetReal
#define MASK_fmi2GetString               MASK_fmi2GetReal
#define MASK_fmi2SetReal                 (Instantiated | InitializationMode | EventMode \
                                          | ContinuousTimeMode | StepComplete)
#define MASK_fmi2SetInteger              (Instantiated | InitializationMode | EventMode \
                                          | StepComplete)
#define MASK_fmi2SetBoolean              MASK_fmi2SetInteger
#define MASK_fmi2SetString               MASK_fmi2SetInteger
#define MASK_fmi2GetFMUstate             AFTER_INSTANTIATION
#define MASK_fmi2SetFMUstate             AFTER_INSTANTIATION
#define MASK_fmi2FreeFMUstate            AFTER_INSTANTIATION
#define MASK_fmi2SerializedFMUstateSize  AFTER_INSTANTIATION
#define MASK_fmi2SerializeFMUstate       AFTER_INSTANTIATION
#define MASK_fmi2DeSerializeFMUstate     AFTER_INSTANTIATION
#define MASK_fmi2GetDirectionalDerivative (InitializationMode | EventMode | ContinuousTimeMode \
                                           | StepComplete | StepFailed | StepCanceled \
                                           | Terminated)

/* Model Exchange */
#define MASK_fmi2EnterEventMode          (EventMode | ContinuousTimeMode)
#define MASK_fmi2NewDiscreteStates       EventMode
#define MASK_fmi2EnterContinuousTimeMode EventMode
#define MASK_fmi2CompletedIntegratorStep ContinuousTimeMode
#define MASK_fmi2SetTime                 (EventMode | ContinuousTimeMode)
#define MASK_fmi2SetContinuousStates     ContinuousTimeMode
#define MASK_fmi2GetEventIndicators      (InitializationMode | EventMode | ContinuousTimeMode \
                                          | Terminated)
#define MASK_fmi2GetContinuousStates     MASK_fmi2GetEventIndicators
#define MASK_fmi2GetDerivatives          (EventMode | ContinuousTimeMode | Terminated)
#define MASK_fmi2GetNominalsOfContinuousStates (Instantiated | EventMode | ContinuousTimeMode \
                                                | Terminated)

/* Co-Simulation */
#define MASK_fmi2SetRealInputDerivatives (Instantiated | InitializationMode | StepComplete)
#define MASK_fmi2GetRealOutputDerivatives (StepComplete | StepFailed | StepCanceled | Terminated)
#define MASK_fmi2DoStep                  StepComplete
#define MASK_fmi2CancelStep              StepInProgress
#define MASK_fmi2GetStatus               (StepComplete | StepInProgress | StepFailed | Terminated)
#define MASK_fmi2GetRealStatus           MASK_fmi2GetStatus
#define MASK_fmi2GetIntegerStatus        MASK_fmi2GetStatus
#define MASK_fmi2GetBooleanStatus        MASK_fmi2GetStatus
#define MASK_fmi2GetStringStatus         MASK_fmi2GetStatus

/* --- common functions ---------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    BEGIN_FUNCTION(fmi2SetDebugLogging)
    CALL(setDebugLogging(S, loggingOn, nCategories, (const char *const *)categories,
                         "fmi2SetDebugLogging"));
    END_FUNCTION()
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;  /* the model has no resources */
    (void)visible;
    if (!functions || !functions->logger) {
        return NULL;
    }
#ifndef MODEL_EXCHANGE
    if (fmuType == fmi2ModelExchange) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "fmi2Instantiate: the FMU provides Co-Simulation "
                          "only.");
        return NULL;
    }
#endif
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "fmi2Instantiate: unknown fmuType.");
        return NULL;
    }
    return (fmi2Component)createModelInstance(
        instanceName, fmuType == fmi2CoSimulation ? CoSimulation : ModelExchange, fmuGUID, 2,
        (LoggerFunction)functions->logger, NULL, functions->componentEnvironment, loggingOn);
}

void fmi2FreeInstance(fmi2Component c)
{
    /* Allowed in every state; a pointer that is not a live instance (a second free) is only
     * logged, through the registry of instance.c, which never dereferences it. */
    if (c) {
        (void)freeLiveInstance(c, "fmi2FreeInstance");
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    BEGIN_FUNCTION(fmi2SetupExperiment)
    (void)toleranceDefined;  /* fixed-step in CS; ME leaves accuracy to the importer */
    (void)tolerance;
    CALL(setupExperiment(S, startTime, stopTimeDefined, stopTime, "fmi2SetupExperiment"));
    END_FUNCTION()
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2EnterInitializationMode)
    S->s.state = InitializationMode;
    S->s.isDirtyValues = 1;
    END_FUNCTION()
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2ExitInitializationMode)
    CALL(exitInitializationMode(S));
    END_FUNCTION()
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2Terminate)
    S->s.state = Terminated;
    END_FUNCTION()
}

fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2Reset)
    resetModelInstance(S);
    END_FUNCTION()
}

/* --- getting and setting variable values --------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    size_t i;
    BEGIN_FUNCTION(fmi2GetReal)
    if (nvr > 0 && (!vr || !value)) {
        FAIL("fmi2GetReal: vr or value is NULL.");
    }
    CALL(ensureValues(S));
    for (i = 0; i < nvr; ++i) {
        CALL(getFloat64(S, (ValueReference)vr[i], &value[i]));
    }
    END_FUNCTION()
}

static Status noVariablesOfType(ModelInstance *S, size_t nvr, const fmi2ValueReference vr[],
                                const char *function)
{
    if (nvr > 0) {
        logError(S, "%s: unknown value reference %u (the model has no variables of this type).",
                 function, vr ? (unsigned)vr[0] : 0u);
        return Error;
    }
    return OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    BEGIN_FUNCTION(fmi2GetInteger)
    (void)value;
    CALL(noVariablesOfType(S, nvr, vr, "fmi2GetInteger"));
    END_FUNCTION()
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    BEGIN_FUNCTION(fmi2GetBoolean)
    (void)value;
    CALL(noVariablesOfType(S, nvr, vr, "fmi2GetBoolean"));
    END_FUNCTION()
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    BEGIN_FUNCTION(fmi2GetString)
    (void)value;
    CALL(noVariablesOfType(S, nvr, vr, "fmi2GetString"));
    END_FUNCTION()
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    size_t i;
    BEGIN_FUNCTION(fmi2SetReal)
    if (nvr > 0 && (!vr || !value)) {
        FAIL("fmi2SetReal: vr or value is NULL.");
    }
    for (i = 0; i < nvr; ++i) {
        CALL(setFloat64(S, (ValueReference)vr[i], value[i]));
    }
    if (nvr > 0) {
        S->s.isDirtyValues = 1;
    }
    END_FUNCTION()
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    BEGIN_FUNCTION(fmi2SetInteger)
    (void)value;
    CALL(noVariablesOfType(S, nvr, vr, "fmi2SetInteger"));
    END_FUNCTION()
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    BEGIN_FUNCTION(fmi2SetBoolean)
    (void)value;
    CALL(noVariablesOfType(S, nvr, vr, "fmi2SetBoolean"));
    END_FUNCTION()
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    BEGIN_FUNCTION(fmi2SetString)
    (void)value;
    CALL(noVariablesOfType(S, nvr, vr, "fmi2SetString"));
    END_FUNCTION()
}

/* --- FMU state (state.c) ------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN_FUNCTION(fmi2GetFMUstate)
    CALL(getState(S, (void **)FMUstate, "fmi2GetFMUstate"));
    END_FUNCTION()
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    BEGIN_FUNCTION(fmi2SetFMUstate)
    CALL(setState(S, FMUstate, "fmi2SetFMUstate"));
    END_FUNCTION()
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    BEGIN_FUNCTION(fmi2FreeFMUstate)
    CALL(freeState(S, (void **)FMUstate, "fmi2FreeFMUstate"));
    END_FUNCTION()
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    BEGIN_FUNCTION(fmi2SerializedFMUstateSize)
    (void)FMUstate;
    if (!size) {
        FAIL("fmi2SerializedFMUstateSize: size is NULL.");
    }
    *size = serializedStateSize();
    END_FUNCTION()
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    BEGIN_FUNCTION(fmi2SerializeFMUstate)
    CALL(serializeState(S, FMUstate, (unsigned char *)serializedState, size,
                        "fmi2SerializeFMUstate"));
    END_FUNCTION()
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    BEGIN_FUNCTION(fmi2DeSerializeFMUstate)
    CALL(deserializeState(S, (const unsigned char *)serializedState, size, (void **)FMUstate,
                          "fmi2DeSerializeFMUstate"));
    END_FUNCTION()
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    BEGIN_FUNCTION(fmi2GetDirectionalDerivative)
    if ((nUnknown > 0 && (!vUnknown_ref || !dvUnknown)) ||
        (nKnown > 0 && (!vKnown_ref || !dvKnown))) {
        FAIL("fmi2GetDirectionalDerivative: a value reference or value array is NULL.");
    }
    /* dvUnknown = J dvKnown, J exact (model.c) */
    CALL(jacobianProduct(S, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown, 0));
    END_FUNCTION()
}

/* --- Model Exchange ------------------------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2EnterEventMode)
    S->s.state = EventMode;
    END_FUNCTION()
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    BEGIN_FUNCTION(fmi2NewDiscreteStates)
    if (!eventInfo) {
        FAIL("fmi2NewDiscreteStates: eventInfo is NULL.");
    }
    S->valuesChanged = 0;
    CALL(eventUpdate(S));
    if (S->valuesChanged) {
        S->s.isDirtyValues = 1;
    }
    eventInfo->newDiscreteStatesNeeded = fmi2False;  /* eventUpdate iterates to consistency */
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = S->valuesChanged ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    END_FUNCTION()
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2EnterContinuousTimeMode)
    S->s.state = ContinuousTimeMode;
    END_FUNCTION()
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    BEGIN_FUNCTION(fmi2CompletedIntegratorStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        FAIL("fmi2CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL.");
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    END_FUNCTION()
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    BEGIN_FUNCTION(fmi2SetTime)
    if (!isFiniteReal(time)) {
        FAIL("fmi2SetTime: time = %g must be finite.", time);
    }
    S->s.time = time;
    S->s.isDirtyValues = 1;
    END_FUNCTION()
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    BEGIN_FUNCTION(fmi2SetContinuousStates)
    if (!x) {
        FAIL("fmi2SetContinuousStates: x is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi2SetContinuousStates"));
    CALL(setContinuousStates(S, x, nx));
    S->s.isDirtyValues = 1;
    END_FUNCTION()
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    BEGIN_FUNCTION(fmi2GetDerivatives)
    if (!derivatives) {
        FAIL("fmi2GetDerivatives: derivatives is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi2GetDerivatives"));
    CALL(getDerivatives(S, derivatives, nx));
    END_FUNCTION()
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    BEGIN_FUNCTION(fmi2GetEventIndicators)
    if (ni != NZ) {
        FAIL("fmi2GetEventIndicators: ni = %u, the model has %u event indicators.", (unsigned)ni,
             (unsigned)NZ);
    }
#if NZ > 0
    if (!eventIndicators) {
        FAIL("fmi2GetEventIndicators: eventIndicators is NULL.");
    }
    CALL(getEventIndicators(S, eventIndicators, ni));
#else
    (void)eventIndicators;
#endif
    END_FUNCTION()
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    BEGIN_FUNCTION(fmi2GetContinuousStates)
    if (!x) {
        FAIL("fmi2GetContinuousStates: x is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi2GetContinuousStates"));
    CALL(ensureValues(S));
    CALL(getContinuousStates(S, x, nx));
    END_FUNCTION()
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    BEGIN_FUNCTION(fmi2GetNominalsOfContinuousStates)
    if (!x_nominal) {
        FAIL("fmi2GetNominalsOfContinuousStates: x_nominal is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi2GetNominalsOfContinuousStates"));
    CALL(getNominalsOfContinuousStates(S, x_nominal, nx));
    END_FUNCTION()
}

/* --- Co-Simulation ------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    BEGIN_FUNCTION(fmi2SetRealInputDerivatives)
    (void)vr; (void)nvr; (void)order; (void)value;
    FAIL("fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=\"false\").");
    END_FUNCTION()
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    BEGIN_FUNCTION(fmi2GetRealOutputDerivatives)
    (void)vr; (void)nvr; (void)order; (void)value;
    FAIL("fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=\"0\").");
    END_FUNCTION()
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    BEGIN_FUNCTION(fmi2DoStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    CALL(doCommunicationStep(S, currentCommunicationPoint, communicationStepSize));
    END_FUNCTION()
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN_FUNCTION(fmi2CancelStep)
    FAIL("fmi2CancelStep: fmi2DoStep never returns fmi2Pending.");
    END_FUNCTION()
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    BEGIN_FUNCTION(fmi2GetStatus)
    if (s != fmi2DoStepStatus || !value) {
        FAIL("fmi2GetStatus: only fmi2DoStepStatus is provided.");
    }
    *value = fmi2OK;  /* doStep is synchronous */
    END_FUNCTION()
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    BEGIN_FUNCTION(fmi2GetRealStatus)
    if (s != fmi2LastSuccessfulTime || !value) {
        FAIL("fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided.");
    }
    *value = S->s.time;
    END_FUNCTION()
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    BEGIN_FUNCTION(fmi2GetIntegerStatus)
    (void)s; (void)value;
    FAIL("fmi2GetIntegerStatus: no integer status is provided.");
    END_FUNCTION()
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    BEGIN_FUNCTION(fmi2GetBooleanStatus)
    if (s != fmi2Terminated || !value) {
        FAIL("fmi2GetBooleanStatus: only fmi2Terminated is provided.");
    }
    *value = fmi2False;  /* the model never asks to end the simulation */
    END_FUNCTION()
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    BEGIN_FUNCTION(fmi2GetStringStatus)
    (void)s; (void)value;
    FAIL("fmi2GetStringStatus: no string status is provided.");
    END_FUNCTION()
}
