/*
 * fmi3Functions.c - the FMI 3.0 API (Model Exchange and Co-Simulation) over the model contract
 * of model.h, after modelica/Reference-FMUs: the same model.c, instance.c, state.c and
 * solver.c as the FMI 2.0 wrapper, so a model is written once for both FMI versions.
 *
 * Variables are FMI 3.0 arrays where the model has groups (q, qd, tau, ...): an FMI 3.0 value
 * reference is the scalar value reference of its first element in config.h, and
 * FMI3_ELEMENTS_BY_VR gives its number of elements (1 for a scalar, 0 for a scalar value
 * reference that is an inner element of an array, hence not an FMI 3.0 variable). Values of
 * several value references are serialised one after the other (FMI 3.0, 2.2.6.2).
 *
 * The state machine is FMI 3.0's (sections 3.2 and 4.2): Co-Simulation without event mode
 * (hasEventMode="false"), so StepComplete stands for Step Mode; no clocks, no configuration
 * mode (no structural parameters). The error rule is the FMI 2.0 wrapper's: a call out of
 * order is refused and leaves the instance as it was; every other Error terminates it.
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

#define API_STATUS fmi3Status
#include "api.h"

#if !defined(MODEL_IDENTIFIER) || !defined(INSTANTIATION_TOKEN) || !defined(NX)
#error "config.h must define MODEL_IDENTIFIER, INSTANTIATION_TOKEN and NX"
#endif

static const unsigned char ELEMENTS[N_VALUE_REFERENCES] = FMI3_ELEMENTS_BY_VR;

/* --- masks: the states in which each call is allowed ------------------------------------- */

#define AFTER_INSTANTIATION (Instantiated | InitializationMode | EventMode | ContinuousTimeMode \
                             | StepComplete | StepFailed | StepCanceled | Terminated)
#define READABLE (InitializationMode | EventMode | ContinuousTimeMode | StepComplete \
                  | StepFailed | StepCanceled | Terminated)
#define WRITABLE (Instantiated | InitializationMode | EventMode | ContinuousTimeMode \
                  | StepComplete)

#define MASK_fmi3SetDebugLogging             AFTER_INSTANTIATION
#define MASK_fmi3EnterInitializationMode     Instantiated
#define MASK_fmi3ExitInitializationMode      InitializationMode
#define MASK_fmi3EnterEventMode              (EventMode | ContinuousTimeMode)
#define MASK_fmi3Terminate                   (EventMode | ContinuousTimeMode | StepComplete \
                                              | StepFailed)
#define MASK_fmi3Reset                       AFTER_INSTANTIATION
#define MASK_fmi3GetFloat64                  READABLE
#define MASK_fmi3SetFloat64                  WRITABLE
#define MASK_fmi3OtherType                   AFTER_INSTANTIATION
#define MASK_fmi3GetNumberOfVariableDependencies AFTER_INSTANTIATION
#define MASK_fmi3GetVariableDependencies     AFTER_INSTANTIATION
#define MASK_fmi3GetFMUState                 AFTER_INSTANTIATION
#define MASK_fmi3SetFMUState                 AFTER_INSTANTIATION
#define MASK_fmi3FreeFMUState                AFTER_INSTANTIATION
#define MASK_fmi3SerializedFMUStateSize      AFTER_INSTANTIATION
#define MASK_fmi3SerializeFMUState           AFTER_INSTANTIATION
#define MASK_fmi3DeserializeFMUState         AFTER_INSTANTIATION
#define MASK_fmi3GetDirectionalDerivative    READABLE
#define MASK_fmi3GetAdjointDerivative        READABLE
#define MASK_fmi3Unsupported                 AFTER_INSTANTIATION
#define MASK_fmi3EvaluateDiscreteStates      (EventMode | ContinuousTimeMode)
#define MASK_fmi3UpdateDiscreteStates        EventMode
#define MASK_fmi3EnterContinuousTimeMode     EventMode
#define MASK_fmi3CompletedIntegratorStep     ContinuousTimeMode
#define MASK_fmi3SetTime                     (EventMode | ContinuousTimeMode)
#define MASK_fmi3SetContinuousStates         ContinuousTimeMode
#define MASK_fmi3GetContinuousStateDerivatives (EventMode | ContinuousTimeMode | Terminated)
#define MASK_fmi3GetEventIndicators          (InitializationMode | EventMode \
                                              | ContinuousTimeMode | Terminated)
#define MASK_fmi3GetContinuousStates         MASK_fmi3GetEventIndicators
#define MASK_fmi3GetNominalsOfContinuousStates (Instantiated | EventMode | ContinuousTimeMode \
                                                | Terminated)
#define MASK_fmi3GetNumberOfEventIndicators  AFTER_INSTANTIATION
#define MASK_fmi3GetNumberOfContinuousStates AFTER_INSTANTIATION
#define MASK_fmi3EnterStepMode               EventMode
#define MASK_fmi3DoStep                      StepComplete

/* --- common functions ---------------------------------------------------------------------- */

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    BEGIN_FUNCTION(fmi3SetDebugLogging)
    CALL(setDebugLogging(S, loggingOn, nCategories, (const char *const *)categories,
                         "fmi3SetDebugLogging"));
    END_FUNCTION()
}

static fmi3Instance instantiate(fmi3String instanceName, InterfaceType type,
                                fmi3String instantiationToken, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment,
                                fmi3LogMessageCallback logMessage)
{
    if (!logMessage) {
        return NULL;
    }
    return (fmi3Instance)createModelInstance(instanceName, type, instantiationToken, 3, NULL,
                                             (LogMessage3Function)logMessage, environment,
                                             loggingOn);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath;  /* the model has no resources */
    (void)visible;
#ifndef MODEL_EXCHANGE
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: the FMU provides Co-Simulation only.");
    }
    (void)instanceName; (void)instantiationToken; (void)loggingOn;
    return NULL;
#else
    return instantiate(instanceName, ModelExchange, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
#endif
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;  /* doStep never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;  /* no intermediate updates */
    if (logMessage && (eventModeUsed || nRequiredIntermediateVariables > 0)) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateCoSimulation: eventModeUsed and intermediate variables are "
                   "not supported (hasEventMode=\"false\", no intermediate updates).");
        return NULL;
    }
    return instantiate(instanceName, CoSimulation, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: the FMU provides Model Exchange and "
                   "Co-Simulation only.");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c)
{
    /* Allowed in every state; a pointer that is not a live instance is only logged. */
    if (c) {
        (void)freeLiveInstance(c, "fmi3FreeInstance");
    }
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    BEGIN_FUNCTION(fmi3EnterInitializationMode)
    (void)toleranceDefined;  /* fixed-step in CS; ME leaves accuracy to the importer */
    (void)tolerance;
    CALL(setupExperiment(S, startTime, stopTimeDefined, stopTime,
                         "fmi3EnterInitializationMode"));
    S->s.state = InitializationMode;
    S->s.isDirtyValues = 1;
    END_FUNCTION()
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3ExitInitializationMode)
    CALL(exitInitializationMode(S));
    END_FUNCTION()
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3EnterEventMode)
    S->s.state = EventMode;
    END_FUNCTION()
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3Terminate)
    S->s.state = Terminated;
    END_FUNCTION()
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3Reset)
    resetModelInstance(S);
    END_FUNCTION()
}

/* --- getting and setting variable values --------------------------------------------------- */

/* The number of scalars of FMI 3.0 value reference vr (0: not an FMI 3.0 variable). */
static size_t elementsOf(fmi3ValueReference vr)
{
    return vr < (fmi3ValueReference)N_VALUE_REFERENCES ? (size_t)ELEMENTS[vr] : 0;
}

/* The scalar value references of nvr FMI 3.0 value references, in serialisation order, into
 * scalars[max]; their number, or -1 (logged) for an unknown value reference or too many. */
static long expand(ModelInstance *S, const fmi3ValueReference vr[], size_t nvr,
                   unsigned int scalars[], size_t max, const char *function)
{
    size_t i, e, n = 0;
    for (i = 0; i < nvr; ++i) {
        const size_t count = elementsOf(vr[i]);
        if (count == 0) {
            logError(S, "%s: unknown value reference %u.", function, (unsigned)vr[i]);
            return -1;
        }
        for (e = 0; e < count; ++e) {
            if (n == max) {
                logError(S, "%s: more than %u values.", function, (unsigned)max);
                return -1;
            }
            scalars[n++] = (unsigned int)(vr[i] + e);
        }
    }
    return (long)n;
}

/* The scalars of vr[], checked against the caller's count nValues. */
static Status scalarsOf(ModelInstance *S, const fmi3ValueReference vr[], size_t nvr,
                        size_t nValues, unsigned int scalars[], const char *function)
{
    const long n = expand(S, vr, nvr, scalars, N_VALUE_REFERENCES, function);
    if (n < 0) {
        return Error;
    }
    if ((size_t)n != nValues) {
        logError(S, "%s: nValues = %u, but the value references have %ld values.", function,
                 (unsigned)nValues, n);
        return Error;
    }
    return OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    unsigned int scalars[N_VALUE_REFERENCES];
    size_t i;
    BEGIN_FUNCTION(fmi3GetFloat64)
    if (nvr > 0 && (!vr || !values)) {
        FAIL("fmi3GetFloat64: valueReferences or values is NULL.");
    }
    CALL(scalarsOf(S, vr, nvr, nValues, scalars, "fmi3GetFloat64"));
    CALL(ensureValues(S));
    for (i = 0; i < nValues; ++i) {
        CALL(getFloat64(S, (ValueReference)scalars[i], &values[i]));
    }
    END_FUNCTION()
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    unsigned int scalars[N_VALUE_REFERENCES];
    size_t i;
    BEGIN_FUNCTION(fmi3SetFloat64)
    if (nvr > 0 && (!vr || !values)) {
        FAIL("fmi3SetFloat64: valueReferences or values is NULL.");
    }
    CALL(scalarsOf(S, vr, nvr, nValues, scalars, "fmi3SetFloat64"));
    for (i = 0; i < nValues; ++i) {
        CALL(setFloat64(S, (ValueReference)scalars[i], values[i]));
    }
    if (nValues > 0) {
        S->s.isDirtyValues = 1;
    }
    END_FUNCTION()
}

/* Every variable is a Float64: a getter or setter of another type with value references is
 * an Error, with none a no-op. */
static fmi3Status otherType(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                            const char *function)
{
    BEGIN_FUNCTION_NAMED(fmi3OtherType, function)
    if (nvr > 0) {
        FAIL("%s: unknown value reference %u (the model has only Float64 variables).", function,
             vr ? (unsigned)vr[0] : 0u);
    }
    END_FUNCTION()
}

#define OTHER_GETTER(Type, fmi3Type) \
    fmi3Status fmi3Get##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             fmi3Type values[], size_t nValues) \
    { \
        (void)values; (void)nValues; \
        return otherType(c, vr, nvr, "fmi3Get" #Type); \
    }
#define OTHER_SETTER(Type, fmi3Type) \
    fmi3Status fmi3Set##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             const fmi3Type values[], size_t nValues) \
    { \
        (void)values; (void)nValues; \
        return otherType(c, vr, nvr, "fmi3Set" #Type); \
    }
#define OTHER_TYPE(Type, fmi3Type) OTHER_GETTER(Type, fmi3Type) OTHER_SETTER(Type, fmi3Type)

OTHER_TYPE(Float32, fmi3Float32)
OTHER_TYPE(Int8, fmi3Int8)
OTHER_TYPE(UInt8, fmi3UInt8)
OTHER_TYPE(Int16, fmi3Int16)
OTHER_TYPE(UInt16, fmi3UInt16)
OTHER_TYPE(Int32, fmi3Int32)
OTHER_TYPE(UInt32, fmi3UInt32)
OTHER_TYPE(Int64, fmi3Int64)
OTHER_TYPE(UInt64, fmi3UInt64)
OTHER_TYPE(Boolean, fmi3Boolean)
OTHER_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return otherType(c, vr, nvr, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return otherType(c, vr, nvr, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return otherType(c, vr, nvr, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return otherType(c, vr, nvr, "fmi3SetClock");
}

/* The functions of features the FMU does not declare (modelDescription.xml): an Error that
 * names the function, as every other Error terminating the instance. */
static fmi3Status unsupported(fmi3Instance c, const char *function, const char *why)
{
    BEGIN_FUNCTION_NAMED(fmi3Unsupported, function)
    FAIL("%s: not supported (%s).", function, why);
    END_FUNCTION()
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies",
                       "the dependencies are in modelDescription.xml's ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return unsupported(c, "fmi3GetVariableDependencies",
                       "the dependencies are in modelDescription.xml's ModelStructure");
}

/* --- FMU state (state.c) ------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    BEGIN_FUNCTION(fmi3GetFMUState)
    CALL(getState(S, (void **)FMUState, "fmi3GetFMUState"));
    END_FUNCTION()
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    BEGIN_FUNCTION(fmi3SetFMUState)
    CALL(setState(S, FMUState, "fmi3SetFMUState"));
    END_FUNCTION()
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    BEGIN_FUNCTION(fmi3FreeFMUState)
    CALL(freeState(S, (void **)FMUState, "fmi3FreeFMUState"));
    END_FUNCTION()
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    BEGIN_FUNCTION(fmi3SerializedFMUStateSize)
    (void)FMUState;
    if (!size) {
        FAIL("fmi3SerializedFMUStateSize: size is NULL.");
    }
    *size = serializedStateSize();
    END_FUNCTION()
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    BEGIN_FUNCTION(fmi3SerializeFMUState)
    CALL(serializeState(S, FMUState, serializedState, size, "fmi3SerializeFMUState"));
    END_FUNCTION()
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    BEGIN_FUNCTION(fmi3DeserializeFMUState)
    CALL(deserializeState(S, serializedState, size, (void **)FMUState,
                          "fmi3DeserializeFMUState"));
    END_FUNCTION()
}

/* --- partial derivatives (model.c's getPartialDerivative) --------------------------------- */

/* sensitivity = J seed (directional) or J^T seed (adjoint), J[u][k] = d unknown_u / d known_k
 * of the scalars of unknowns and knowns. */
static Status derivative(ModelInstance *S, const fmi3ValueReference unknowns[], size_t nUnknowns,
                         const fmi3ValueReference knowns[], size_t nKnowns, const double seed[],
                         size_t nSeed, double sensitivity[], size_t nSensitivity, int adjoint,
                         const char *function)
{
    unsigned int u[N_VALUE_REFERENCES], k[N_VALUE_REFERENCES];
    long nu, nk;
    if ((nUnknowns > 0 && (!unknowns || !sensitivity)) || (nKnowns > 0 && (!knowns || !seed))) {
        logError(S, "%s: unknowns, knowns, seed or sensitivity is NULL.", function);
        return Error;
    }
    nu = expand(S, unknowns, nUnknowns, u, N_VALUE_REFERENCES, function);
    nk = expand(S, knowns, nKnowns, k, N_VALUE_REFERENCES, function);
    if (nu < 0 || nk < 0) {
        return Error;
    }
    if (nSeed != (size_t)(adjoint ? nu : nk) || nSensitivity != (size_t)(adjoint ? nk : nu)) {
        logError(S, "%s: nSeed = %u and nSensitivity = %u, expected %ld and %ld (the values of "
                 "the %s and the %s).", function, (unsigned)nSeed, (unsigned)nSensitivity,
                 adjoint ? nu : nk, adjoint ? nk : nu, adjoint ? "unknowns" : "knowns",
                 adjoint ? "knowns" : "unknowns");
        return Error;
    }
    return jacobianProduct(S, u, (size_t)nu, k, (size_t)nk, seed, sensitivity, adjoint);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN_FUNCTION(fmi3GetDirectionalDerivative)
    CALL(derivative(S, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity,
                    nSensitivity, 0, "fmi3GetDirectionalDerivative"));
    END_FUNCTION()
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN_FUNCTION(fmi3GetAdjointDerivative)
    CALL(derivative(S, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity,
                    nSensitivity, 1, "fmi3GetAdjointDerivative"));
    END_FUNCTION()
}

/* --- configuration mode and clocks: none ---------------------------------------------------- */

#define NO_CONFIGURATION "the model has no structural parameters"
#define NO_CLOCKS "the model has no clocks"

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3EnterConfigurationMode", NO_CONFIGURATION);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return unsupported(c, "fmi3ExitConfigurationMode", NO_CONFIGURATION);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return unsupported(c, "fmi3ActivateModelPartition", NO_CLOCKS);
}

/* --- discrete states and events: none ------------------------------------------------------- */

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3EvaluateDiscreteStates)
    CALL(eventUpdate(S));
    END_FUNCTION()
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    BEGIN_FUNCTION(fmi3UpdateDiscreteStates)
    S->valuesChanged = 0;
    CALL(eventUpdate(S));
    if (S->valuesChanged) {
        S->s.isDirtyValues = 1;
    }
    /* every output argument may be NULL (FMI 3.0: the importer is not interested) */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) {
        *valuesOfContinuousStatesChanged = S->valuesChanged ? fmi3True : fmi3False;
    }
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    END_FUNCTION()
}

/* --- Model Exchange ------------------------------------------------------------------------ */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3EnterContinuousTimeMode)
    S->s.state = ContinuousTimeMode;
    END_FUNCTION()
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    BEGIN_FUNCTION(fmi3CompletedIntegratorStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        FAIL("fmi3CompletedIntegratorStep: enterEventMode or terminateSimulation is NULL.");
    }
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    END_FUNCTION()
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    BEGIN_FUNCTION(fmi3SetTime)
    if (!isFiniteReal(time)) {
        FAIL("fmi3SetTime: time = %g must be finite.", time);
    }
    S->s.time = time;
    S->s.isDirtyValues = 1;
    END_FUNCTION()
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    BEGIN_FUNCTION(fmi3SetContinuousStates)
    if (!x) {
        FAIL("fmi3SetContinuousStates: continuousStates is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi3SetContinuousStates"));
    CALL(setContinuousStates(S, x, nx));
    S->s.isDirtyValues = 1;
    END_FUNCTION()
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nx)
{
    BEGIN_FUNCTION(fmi3GetContinuousStateDerivatives)
    if (!derivatives) {
        FAIL("fmi3GetContinuousStateDerivatives: derivatives is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi3GetContinuousStateDerivatives"));
    CALL(getDerivatives(S, derivatives, nx));
    END_FUNCTION()
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t ni)
{
    BEGIN_FUNCTION(fmi3GetEventIndicators)
    if (ni != NZ) {
        FAIL("fmi3GetEventIndicators: nEventIndicators = %u, the model has %u.", (unsigned)ni,
             (unsigned)NZ);
    }
#if NZ > 0
    if (!eventIndicators) {
        FAIL("fmi3GetEventIndicators: eventIndicators is NULL.");
    }
    CALL(getEventIndicators(S, eventIndicators, ni));
#else
    (void)eventIndicators;
#endif
    END_FUNCTION()
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    BEGIN_FUNCTION(fmi3GetContinuousStates)
    if (!x) {
        FAIL("fmi3GetContinuousStates: continuousStates is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi3GetContinuousStates"));
    CALL(ensureValues(S));
    CALL(getContinuousStates(S, x, nx));
    END_FUNCTION()
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    BEGIN_FUNCTION(fmi3GetNominalsOfContinuousStates)
    if (!nominals) {
        FAIL("fmi3GetNominalsOfContinuousStates: nominals is NULL.");
    }
    CALL(checkNumberOfStates(S, nx, "fmi3GetNominalsOfContinuousStates"));
    CALL(getNominalsOfContinuousStates(S, nominals, nx));
    END_FUNCTION()
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    BEGIN_FUNCTION(fmi3GetNumberOfEventIndicators)
    if (!nEventIndicators) {
        FAIL("fmi3GetNumberOfEventIndicators: nEventIndicators is NULL.");
    }
    *nEventIndicators = NZ;
    END_FUNCTION()
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    BEGIN_FUNCTION(fmi3GetNumberOfContinuousStates)
    if (!nContinuousStates) {
        FAIL("fmi3GetNumberOfContinuousStates: nContinuousStates is NULL.");
    }
    *nContinuousStates = getNumberOfContinuousStates(S);
    END_FUNCTION()
}

/* --- Co-Simulation ------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    BEGIN_FUNCTION(fmi3EnterStepMode)
    S->s.state = StepComplete;
    END_FUNCTION()
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=\"0\"");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    BEGIN_FUNCTION(fmi3DoStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        FAIL("fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn or "
             "lastSuccessfulTime is NULL.");
    }
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    status = doCommunicationStep(S, currentCommunicationPoint, communicationStepSize);
    *lastSuccessfulTime = S->s.time;
    CALL(status);
    END_FUNCTION()
}
