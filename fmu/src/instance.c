/*
 * instance.c - creating, resetting and freeing a model instance, and logging.
 *
 * Model-agnostic: everything model-specific is behind model.h. No globals, so that several
 * instances in one process are independent; every allocation is released by
 * freeModelInstance.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

/* FMI 2.0 status codes (fmi2OK .. fmi2Fatal) equal Status OK .. Fatal. */
#define LOG_BUFFER_SIZE 1024

int isFiniteReal(double x)
{
    /* x - x is 0 for every finite x and NaN for NaN and +-inf; NaN != NaN. */
    double d = x - x;
    return d == d;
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

/* The importer's logger formats its message with printf rules: pass it pre-formatted, with
 * every '%' doubled, so that it is printed verbatim. */
static void logMessage(ModelInstance *comp, Status status, const char *category,
                       const char *format, va_list args)
{
    char text[LOG_BUFFER_SIZE];
    char escaped[2 * LOG_BUFFER_SIZE];
    size_t i, j = 0;
    if (!comp || !comp->logger) {
        return;
    }
    vsnprintf(text, sizeof(text), format, args);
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
                                   const char *instantiationToken, LoggerFunction logger,
                                   void *componentEnvironment, int loggingOn)
{
    ModelInstance *comp;
    if (!instanceName || !instanceName[0]) {
        return NULL;  /* no name to log under; FMI 2.0 requires a non-empty name */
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
    comp->logger = logger;
    comp->componentEnvironment = componentEnvironment;
    comp->logEvents = loggingOn ? 1 : 0;
    comp->logErrors = 1;
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        logError(comp, "fmi2Instantiate: wrong GUID %s, expected %s (the binary does not belong "
                 "to this modelDescription.xml).",
                 instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        freeModelInstance(comp);
        return NULL;
    }
    resetModelInstance(comp);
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
    setStartValues(comp);
    comp->s.isDirtyValues = 1;
}

void freeModelInstance(ModelInstance *comp)
{
    if (!comp) {
        return;
    }
    free(comp->instanceName);
    free(comp);
}
