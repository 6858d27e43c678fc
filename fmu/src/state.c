/*
 * state.c - FMU states of both wrappers: snapshots of InstanceState (plain data, so a snapshot
 * is a copy and its serialisation is its bytes: a bit-exact round trip), and their validation.
 *
 * A serialised state is a header (magic with the FMI version, the instantiation token, the
 * size, the interface) and an FNV-1a 64 checksum of the body: bytes of another build, version
 * or interface, and any corrupted byte, are refused. A body that passes is then checked field
 * by field (checkSnapshot here, checkModelData of model.c), so that a state the setters could
 * not have produced never reaches the solver.
 *
 * An FMU state belongs to the instance that made it (GetFMUstate, DeSerializeFMUstate): it is a
 * Snapshot in that instance's list, every call that takes one first finds it there (a freed or
 * foreign pointer is refused without being read), and freeModelInstance frees those the
 * importer did not.
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

struct Snapshot {
    struct Snapshot *next;  /* the instance's list (ModelInstance.snapshots) */
    InstanceState s;
};

typedef struct {
    char magic[8];        /* "FMI2SNP2" / "FMI3SNP2" */
    char token[64];       /* INSTANTIATION_TOKEN, zero-padded: a state fits only this build */
    unsigned int stateSize;
    unsigned int interfaceType;
    unsigned long long checksum;  /* FNV-1a 64 of the body: any single changed byte is seen */
} SerialHeader;

static unsigned long long fnv1a(const unsigned char *bytes, size_t n)
{
    unsigned long long h = 14695981039346656037ULL;
    size_t i;
    for (i = 0; i < n; ++i) {
        h = (h ^ bytes[i]) * 1099511628211ULL;
    }
    return h;
}

/* The header of a state of this build, FMI version and interface with the given body. */
static void makeHeader(const ModelInstance *S, const void *body, SerialHeader *header)
{
    memset(header, 0, sizeof(*header));
    memcpy(header->magic, S->fmiVersion == 3 ? "FMI3SNP2" : "FMI2SNP2", sizeof(header->magic));
    strncpy(header->token, INSTANTIATION_TOKEN, sizeof(header->token) - 1);
    header->stateSize = (unsigned int)sizeof(InstanceState);
    header->interfaceType = (unsigned int)S->type;
    header->checksum = fnv1a((const unsigned char *)body, sizeof(InstanceState));
}

/* A deserialised state must be one this instance could have reached through its setters. */
static Status checkSnapshot(ModelInstance *S, const InstanceState *x, const char *function)
{
    const int states = Instantiated | InitializationMode | EventMode | ContinuousTimeMode
                       | StepComplete | StepFailed | StepCanceled | Terminated;
    const int st = (int)x->state;
    const char *bad = NULL;
    if ((st & states) == 0 || (st & (st - 1)) != 0) {
        bad = "the model state is not a state of the FMI state machine";
    } else if ((st & (S->type == ModelExchange ? (StepComplete | StepFailed | StepCanceled)
                                               : (EventMode | ContinuousTimeMode))) != 0) {
        bad = "the model state belongs to the other interface";
    } else if (!isFiniteReal(x->time) || !isFiniteReal(x->startTime) ||
               !isFiniteReal(x->anchorTime)) {
        bad = "time, startTime or anchorTime is not finite";
    } else if (x->nSteps < 0 || (x->isDirtyValues != 0 && x->isDirtyValues != 1)) {
        bad = "nSteps < 0 or isDirtyValues not 0/1";
    }
    if (bad) {
        logError(S, "%s: invalid state: %s.", function, bad);
        return Error;
    }
    if (checkModelData(S, &x->modelData, function) > Warning) {
        return Error;
    }
    /* Co-Simulation time is computed, never accumulated: it must be the grid's */
    if (S->type == CoSimulation &&
        x->time != x->anchorTime + (double)x->nSteps * x->modelData.step_size) {
        logError(S, "%s: invalid state: time %.17g s is not anchorTime + nSteps * step_size.",
                 function, x->time);
        return Error;
    }
    return OK;
}

/* The snapshot FMUstate of S, or NULL (logged) if it is none of S's. Only pointers are
 * compared until it is found. */
static struct Snapshot *findSnapshot(ModelInstance *S, const void *FMUstate, const char *function)
{
    struct Snapshot *snap;
    for (snap = S->snapshots; snap && snap != FMUstate; snap = snap->next) {
    }
    if (!snap) {
        logError(S, "%s: the FMU state is not one of this instance (freed, or of another "
                 "instance).", function);
    }
    return snap;
}

/* *FMUstate = a copy of source (a non-NULL *FMUstate, one of S's, is overwritten, as FMI says). */
static Status copyInto(ModelInstance *S, const InstanceState *source, void **FMUstate,
                       const char *function)
{
    struct Snapshot *snap;
    if (*FMUstate) {
        if (!(snap = findSnapshot(S, *FMUstate, function))) {
            return Error;
        }
    } else {
        snap = (struct Snapshot *)calloc(1, sizeof(*snap));
        if (!snap) {
            logError(S, "%s: out of memory.", function);
            return Error;
        }
        snap->next = S->snapshots;
        S->snapshots = snap;
    }
    memcpy(&snap->s, source, sizeof(InstanceState));
    *FMUstate = snap;
    return OK;
}

Status getState(ModelInstance *S, void **FMUstate, const char *function)
{
    if (!FMUstate) {
        logError(S, "%s: FMUstate is NULL.", function);
        return Error;
    }
    return copyInto(S, &S->s, FMUstate, function);
}

Status setState(ModelInstance *S, const void *FMUstate, const char *function)
{
    const struct Snapshot *snap;
    const int me = EventMode | ContinuousTimeMode;
    const int cs = StepComplete | StepInProgress | StepFailed | StepCanceled;
    if (!FMUstate) {
        logError(S, "%s: FMUstate is NULL.", function);
        return Error;
    }
    if (!(snap = findSnapshot(S, FMUstate, function))) {
        return Error;
    }
    /* A snapshot taken in one interface (e.g. a CS step) cannot be set into the other. */
    if (((int)snap->s.state & (S->type == ModelExchange ? cs : me)) != 0) {
        logError(S, "%s: the state was taken from an instance of the other interface (Model "
                 "Exchange / Co-Simulation).", function);
        return Error;
    }
    memcpy(&S->s, &snap->s, sizeof(InstanceState));
    return OK;
}

Status freeState(ModelInstance *S, void **FMUstate, const char *function)
{
    struct Snapshot **link;
    if (!FMUstate || !*FMUstate) {
        return OK;  /* nothing to free */
    }
    for (link = &S->snapshots; *link; link = &(*link)->next) {
        if (*link == *FMUstate) {
            struct Snapshot *snap = *link;
            *link = snap->next;
            free(snap);
            *FMUstate = NULL;
            return OK;
        }
    }
    (void)findSnapshot(S, *FMUstate, function);  /* logs */
    return Error;
}

void freeAllStates(ModelInstance *S)
{
    while (S->snapshots) {
        struct Snapshot *snap = S->snapshots;
        S->snapshots = snap->next;
        free(snap);
    }
}

size_t serializedStateSize(void)
{
    return sizeof(SerialHeader) + sizeof(InstanceState);
}

Status serializeState(ModelInstance *S, const void *FMUstate, unsigned char serialized[],
                      size_t size, const char *function)
{
    SerialHeader header;
    const struct Snapshot *snap;
    if (!FMUstate || !serialized) {
        logError(S, "%s: FMUstate or serializedState is NULL.", function);
        return Error;
    }
    if (!(snap = findSnapshot(S, FMUstate, function))) {
        return Error;
    }
    if (size != serializedStateSize()) {
        logError(S, "%s: size = %u, expected %u (the serialized FMU state size).", function,
                 (unsigned)size, (unsigned)serializedStateSize());
        return Error;
    }
    makeHeader(S, &snap->s, &header);
    memcpy(serialized, &header, sizeof(header));
    memcpy(serialized + sizeof(header), &snap->s, sizeof(InstanceState));
    return OK;
}

Status deserializeState(ModelInstance *S, const unsigned char serialized[], size_t size,
                        void **FMUstate, const char *function)
{
    SerialHeader header, expected;
    InstanceState body;
    if (!serialized || !FMUstate) {
        logError(S, "%s: serializedState or FMUstate is NULL.", function);
        return Error;
    }
    if (size != serializedStateSize()) {
        logError(S, "%s: size = %u, expected %u.", function, (unsigned)size,
                 (unsigned)serializedStateSize());
        return Error;
    }
    memcpy(&header, serialized, sizeof(header));
    memcpy(&body, serialized + sizeof(header), sizeof(body));
    makeHeader(S, &body, &expected);
    /* every header byte is compared, so that no byte of it can change unnoticed */
    if (memcmp(&header, &expected, offsetof(SerialHeader, checksum)) != 0) {
        logError(S, "%s: the bytes are not a serialised state of this FMU, FMI version and "
                 "interface (token %s).", function, INSTANTIATION_TOKEN);
        return Error;
    }
    if (header.checksum != expected.checksum) {
        logError(S, "%s: checksum mismatch: the serialised state is corrupted.", function);
        return Error;
    }
    if (checkSnapshot(S, &body, function) > Warning) {
        return Error;
    }
    return copyInto(S, &body, FMUstate, function);
}
