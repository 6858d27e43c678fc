/*
 * instance.c - creating, resetting and freeing a model instance, and logging.
 *
 * Model-agnostic: everything model-specific is behind model.h. Instances share no model data;
 * the one global is the registry of live instances (below), touched only by instantiate and
 * free, so that a second fmi2FreeInstance of the same pointer is recognised without reading
 * freed memory. Every allocation is released by freeModelInstance.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

/* FMI 2.0 status codes (fmi2OK .. fmi2Fatal) equal Status OK .. Fatal. */
#define LOG_BUFFER_SIZE 1024

int isFiniteReal(double x)
{
    /* On the bits: NaN and +-inf are the doubles whose exponent bits are all ones. Unlike
     * isfinite() or x - x == 0, -ffast-math (-ffinite-math-only) cannot fold this away. */
    uint64_t bits;
    memcpy(&bits, &x, sizeof(bits));
    return (bits & UINT64_C(0x7ff0000000000000)) != UINT64_C(0x7ff0000000000000);
}

/* --- registry of live instances ------------------------------------------------------------
 * A hash table of linked lists through ModelInstance.next, under a spin lock (instances may
 * live in several threads; the lock is held for a few pointer comparisons, so it is never
 * contended for long). Every API call looks its instance up in it first (isLiveInstance), so a
 * call with a freed or foreign pointer is refused without reading that memory: only live
 * instances' next pointers are read. The last RECENTLY_FREED instances keep a copy of their
 * logger (in this file's static memory, never in the freed instance), so that a call after the
 * free can be logged to the importer, which gave that logger for the instance's lifetime and
 * is still calling with its pointer. */

#define RECENTLY_FREED 16
#define REGISTRY_BUCKETS 64

typedef struct {
    const void *pointer;
    LoggerFunction logger;
    LogMessage3Function logMessage3;
    void *componentEnvironment;
    char instanceName[64];
} FreedInstance;

static ModelInstance *liveInstances[REGISTRY_BUCKETS];
static FreedInstance recentlyFreed[RECENTLY_FREED];
static unsigned nFreed = 0;

/* The bucket of a pointer: its address bits above malloc's alignment. */
static ModelInstance **bucketOf(const void *pointer)
{
    return &liveInstances[((uintptr_t)pointer >> 4) % REGISTRY_BUCKETS];
}

/* The lock's one atomic exchange, from what the compiler has: ISO C99 has no atomics, so each
 * compiler's own is behind its #if (C11 <stdatomic.h>, MSVC's Interlocked intrinsics, the
 * __sync builtins of GCC and clang), each an acquire on taking and a release on giving back.
 * A compiler with none of them (tcc, say) builds without the lock: correct as long as one thread
 * at a time instantiates and frees (across all instances of the process; the stepping functions
 * never touch the registry), not thread-safe. REGISTRY_LOCK names the choice (the tests read it
 * with the preprocessor). */
#if defined(__STDC_VERSION__) && __STDC_VERSION__ >= 201112L && !defined(__STDC_NO_ATOMICS__)
#include <stdatomic.h>
#define REGISTRY_LOCK "C11 atomic_flag"
static atomic_flag registryLock = ATOMIC_FLAG_INIT;
#define TAKE_LOCK() atomic_flag_test_and_set_explicit(&registryLock, memory_order_acquire)
#define GIVE_LOCK() atomic_flag_clear_explicit(&registryLock, memory_order_release)
#elif defined(_MSC_VER)
#include <intrin.h>
#define REGISTRY_LOCK "MSVC _InterlockedExchange"
static volatile long registryLock = 0;
#define TAKE_LOCK() _InterlockedExchange(&registryLock, 1)
#define GIVE_LOCK() ((void)_InterlockedExchange(&registryLock, 0))
#elif defined(__GNUC__)
#define REGISTRY_LOCK "GCC __sync builtins"
static volatile long registryLock = 0;
#define TAKE_LOCK() __sync_lock_test_and_set(&registryLock, 1)
#define GIVE_LOCK() __sync_lock_release(&registryLock)
#else
#define REGISTRY_LOCK "none (single-threaded use only)"
#define TAKE_LOCK() 0
#define GIVE_LOCK() ((void)0)
#endif

static void lockRegistry(void)
{
    while (TAKE_LOCK()) {
    }
}

static void unlockRegistry(void)
{
    GIVE_LOCK();
}

static void registerInstance(ModelInstance *comp)
{
    ModelInstance **bucket = bucketOf(comp);
    lockRegistry();
    comp->next = *bucket;
    *bucket = comp;
    unlockRegistry();
}

/* Remove comp from the live instances; 1 if it was live. Only pointers are compared: comp
 * itself is dereferenced only once it is known to be live. */
static int unregisterInstance(ModelInstance *comp)
{
    ModelInstance **link;
    unsigned i;
    int found = 0;
    lockRegistry();
    for (link = bucketOf(comp); *link; link = &(*link)->next) {
        if (*link == comp) {
            FreedInstance *f = &recentlyFreed[nFreed++ % RECENTLY_FREED];
            *link = comp->next;
            for (i = 0; i < RECENTLY_FREED; ++i) {  /* an address freed again: one record */
                if (recentlyFreed[i].pointer == comp) {
                    recentlyFreed[i].pointer = NULL;
                }
            }
            f->pointer = comp;
            f->logger = comp->logger;
            f->logMessage3 = comp->logMessage3;
            f->componentEnvironment = comp->componentEnvironment;
            snprintf(f->instanceName, sizeof(f->instanceName), "%s", comp->instanceName);
            found = 1;
            break;
        }
    }
    unlockRegistry();
    return found;
}

/* Log "<function>: <what>" through the logger of a recently freed instance at pointer, if
 * there is one (no '%' in what: an FMI 2.0 logger formats its message). */
static void logFreed(const void *pointer, const char *function, const char *what)
{
    FreedInstance f;
    char text[256];
    unsigned i;
    memset(&f, 0, sizeof(f));
    lockRegistry();
    for (i = 0; i < RECENTLY_FREED; ++i) {
        if (recentlyFreed[i].pointer == pointer) {
            f = recentlyFreed[i];
        }
    }
    unlockRegistry();
    if (!f.logger && !f.logMessage3) {
        return;
    }
    snprintf(text, sizeof(text), "%s: %s", function, what);
    if (f.logger) {
        f.logger(f.componentEnvironment, f.instanceName, (int)Error, "logStatusError", text);
    } else {
        f.logMessage3(f.componentEnvironment, (int)Error, "logStatusError", text);
    }
}

int isLiveInstance(const void *pointer, const char *function)
{
    const ModelInstance *comp;
    lockRegistry();
    for (comp = *bucketOf(pointer); comp && comp != pointer; comp = comp->next) {
    }
    unlockRegistry();
    if (comp) {
        return 1;
    }
    logFreed(pointer, function, "the instance was freed; the call is refused.");
    return 0;
}

int freeLiveInstance(void *pointer, const char *function)
{
    if (unregisterInstance((ModelInstance *)pointer)) {
        freeModelInstance((ModelInstance *)pointer);
        return 1;
    }
    logFreed(pointer, function, "the instance was already freed; the call is ignored.");
    return 0;
}

static char *duplicateString(const char *s)
{
    size_t n = strlen(s) + 1;
    char *copy = (char *)malloc(n);
    if (copy) {
        memcpy(copy, s, n);
    }
    return copy;
}

/* An FMI 2.0 importer's logger formats its message with printf rules: pass it pre-formatted,
 * with every '%' doubled, so that it is printed verbatim. FMI 3.0's takes plain text. */
static void logMessage(ModelInstance *comp, Status status, const char *category,
                       const char *format, va_list args)
{
    char text[LOG_BUFFER_SIZE];
    char escaped[2 * LOG_BUFFER_SIZE];
    size_t i, j = 0;
    if (!comp || !(comp->logger || comp->logMessage3)) {
        return;
    }
    vsnprintf(text, sizeof(text), format, args);
    if (comp->logMessage3) {
        comp->logMessage3(comp->componentEnvironment, (int)status, category, text);
        return;
    }
    for (i = 0; text[i] != '\0' && j + 2 < sizeof(escaped); ++i) {
        escaped[j++] = text[i];
        if (text[i] == '%') {
            escaped[j++] = '%';
        }
    }
    escaped[j] = '\0';
    comp->logger(comp->componentEnvironment, comp->instanceName, (int)status, category,
                 escaped);
}

void logEvent(ModelInstance *comp, const char *format, ...)
{
    va_list args;
    if (!comp || !comp->logEvents) {
        return;
    }
    va_start(args, format);
    logMessage(comp, OK, "logEvents", format, args);
    va_end(args);
}

void logError(ModelInstance *comp, const char *format, ...)
{
    va_list args;
    if (!comp) {
        return;
    }
    va_start(args, format);
    logMessage(comp, Error, "logStatusError", format, args);
    va_end(args);
}

static const char *stateName(ModelState state)
{
    switch (state) {
    case StartAndEnd: return "StartAndEnd";
    case Instantiated: return "Instantiated";
    case InitializationMode: return "InitializationMode";
    case EventMode: return "EventMode";
    case ContinuousTimeMode: return "ContinuousTimeMode";
    case StepComplete: return "StepComplete";
    case StepInProgress: return "StepInProgress";
    case StepFailed: return "StepFailed";
    case StepCanceled: return "StepCanceled";
    case Terminated: return "Terminated";
    default: return "unknown";
    }
}

Status setDebugLogging(ModelInstance *comp, int loggingOn, size_t nCategories,
                       const char *const categories[], const char *function)
{
    size_t i;
    if (nCategories == 0) {
        comp->logEvents = loggingOn ? 1 : 0;
        comp->logErrors = 1;
    }
    for (i = 0; i < nCategories; ++i) {
        if (!categories || !categories[i]) {
            logError(comp, "%s: category %u is NULL.", function, (unsigned)i);
            return Error;
        } else if (strcmp(categories[i], "logEvents") == 0) {
            comp->logEvents = loggingOn ? 1 : 0;
        } else if (strcmp(categories[i], "logStatusError") == 0) {
            comp->logErrors = loggingOn ? 1 : 0;
        } else {
            logError(comp, "%s: unknown log category \"%s\".", function, categories[i]);
            return Error;
        }
    }
    return OK;
}

Status setupExperiment(ModelInstance *comp, double startTime, int stopTimeDefined,
                       double stopTime, const char *function)
{
    if (!isFiniteReal(startTime)) {
        logError(comp, "%s: startTime = %g must be finite.", function, startTime);
        return Error;
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        logError(comp, "%s: stopTime = %g must not be before startTime = %g.", function, stopTime,
                 startTime);
        return Error;
    }
    comp->stopTimeDefined = stopTimeDefined ? 1 : 0;
    comp->stopTime = stopTimeDefined ? stopTime : 0.0;
    comp->s.startTime = startTime;
    comp->s.time = startTime;
    comp->s.anchorTime = startTime;
    comp->s.nSteps = 0;
    return OK;
}

Status exitInitializationMode(ModelInstance *comp)
{
    Status status = checkParameters(comp);
    if (status > Warning) {
        return status;
    }
    comp->s.isDirtyValues = 1;
    status = ensureValues(comp);  /* still in InitializationMode: the states take their start values */
    if (status > Warning) {
        return status;
    }
    comp->s.state = comp->type == ModelExchange ? EventMode : StepComplete;
    return OK;
}

Status checkNumberOfStates(ModelInstance *comp, size_t nx, const char *function)
{
    if (nx != getNumberOfContinuousStates(comp)) {
        logError(comp, API_NAME(comp, "%s: nx = %u, the model has %u continuous states.",
                                "%s: nContinuousStates = %u, the model has %u."),
                 function, (unsigned)nx, (unsigned)getNumberOfContinuousStates(comp));
        return Error;
    }
    return OK;
}

Status jacobianProduct(ModelInstance *comp, const unsigned int unknowns[], size_t nUnknowns,
                       const unsigned int knowns[], size_t nKnowns, const double seed[],
                       double sensitivity[], int adjoint)
{
    size_t i, j;
    for (i = 0; i < (adjoint ? nKnowns : nUnknowns); ++i) {
        sensitivity[i] = 0.0;
    }
    for (i = 0; i < nUnknowns; ++i) {
        for (j = 0; j < nKnowns; ++j) {
            double partial;
            const Status status = getPartialDerivative(comp, (ValueReference)unknowns[i],
                                                       (ValueReference)knowns[j], &partial);
            if (status > Warning) {
                return status;
            }
            if (adjoint) {
                sensitivity[j] += partial * seed[i];
            } else {
                sensitivity[i] += partial * seed[j];
            }
        }
    }
    return OK;
}

Status ensureValues(ModelInstance *comp)
{
    Status status = OK;
    if (comp->s.isDirtyValues) {
        status = calculateValues(comp);
        if (status <= Warning) {
            comp->s.isDirtyValues = 0;
        }
    }
    return status;
}

int allowedState(ModelInstance *comp, int mask, const char *function)
{
    if ((int)comp->s.state & mask) {
        return 1;
    }
    logError(comp, "%s: illegal call sequence: not allowed in state %s.", function,
             stateName(comp->s.state));
    return 0;
}

ModelInstance *createModelInstance(const char *instanceName, InterfaceType type,
                                   const char *instantiationToken, int fmiVersion,
                                   LoggerFunction logger, LogMessage3Function logMessage3,
                                   void *componentEnvironment, int loggingOn)
{
    ModelInstance *comp;
    if (!instanceName || !instanceName[0]) {
        /* FMI requires a non-empty name: no instance to log with, so log directly (no '%' in
         * the message: an FMI 2.0 logger may format it) */
        const char *why = instanceName ? "empty" : "NULL";
        char text[128];
        snprintf(text, sizeof(text), "fmi%dInstantiate: instanceName is %s; FMI %d.0 requires a "
                 "non-empty name.", fmiVersion, why, fmiVersion);
        if (logger) {
            logger(componentEnvironment, "", (int)Error, "logStatusError", text);
        } else if (logMessage3) {
            logMessage3(componentEnvironment, (int)Error, "logStatusError", text);
        }
        return NULL;
    }
    comp = (ModelInstance *)calloc(1, sizeof(ModelInstance));
    if (!comp) {
        return NULL;
    }
    comp->instanceName = duplicateString(instanceName);
    if (!comp->instanceName) {
        free(comp);
        return NULL;
    }
    comp->type = type;
    comp->fmiVersion = fmiVersion;
    comp->logger = logger;
    comp->logMessage3 = logMessage3;
    comp->componentEnvironment = componentEnvironment;
    comp->logEvents = loggingOn ? 1 : 0;
    comp->logErrors = 1;
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        logError(comp, "%s: wrong GUID %s, expected %s (the binary does not belong "
                 "to this modelDescription.xml).", INSTANTIATE(comp),
                 instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        freeModelInstance(comp);
        return NULL;
    }
    resetModelInstance(comp);
    registerInstance(comp);
    return comp;
}

void resetModelInstance(ModelInstance *comp)
{
    memset(&comp->s, 0, sizeof(comp->s));
    comp->s.state = Instantiated;
    comp->s.time = 0.0;
    comp->s.startTime = 0.0;
    comp->s.anchorTime = 0.0;
    comp->s.nSteps = 0;
    comp->stopTimeDefined = 0;  /* the next SetupExperiment sets it again */
    comp->stopTime = 0.0;
    setStartValues(comp);
    comp->s.isDirtyValues = 1;
}

void freeModelInstance(ModelInstance *comp)
{
    if (!comp) {
        return;
    }
    freeModelCache(comp);
    freeAllStates(comp);
    free(comp->instanceName);
    free(comp);
}
