/*
 * api.h - the call discipline of both FMI wrappers (fmi2Functions.c, fmi3Functions.c), after
 * the Reference-FMUs' BEGIN_FUNCTION / CALL / END_FUNCTION.
 *
 * Every API function takes its instance as `c`, opens with BEGIN_FUNCTION(<its name>) (refused
 * with Error, the instance unchanged, when the instance is NULL, is not a live instance of
 * instance.c's registry (freed: then nothing of it is read) or the call is not allowed in its
 * state: MASK_<name>) and closes with END_FUNCTION(). CALL runs a model call: an Error
 * terminates the instance, a Fatal ends it. FAIL logs and terminates. The includer defines
 * API_STATUS, its FMI status type (fmi2Status, fmi3Status: the same values as Status).
 */
#ifndef API_H
#define API_H

#include "model.h"

#ifndef API_STATUS
#error "define API_STATUS (the FMI status type) before including api.h"
#endif

#define BEGIN_FUNCTION(F) BEGIN_FUNCTION_NAMED(F, #F)

/* BEGIN_FUNCTION of a helper shared by several API functions: NAME, the API function's name,
 * goes into the message of a call after free. */
#define BEGIN_FUNCTION_NAMED(F, NAME) \
    Status status = OK; \
    ModelInstance *S = (ModelInstance *)c; \
    if (!S || !isLiveInstance(S, NAME)) { \
        return (API_STATUS)Error; \
    } \
    if (!allowedState(S, MASK_##F, #F)) { \
        return (API_STATUS)Error; \
    }

#define END_FUNCTION() \
    goto TERMINATE; \
TERMINATE: \
    return (API_STATUS)status;

#define CALL(f) \
    do { \
        const Status s_ = (f); \
        if (s_ > status) { \
            status = s_; \
        } \
        if (status == Discard) { \
            goto TERMINATE; \
        } else if (status == Error) { \
            S->s.state = Terminated; \
            goto TERMINATE; \
        } else if (status == Fatal) { \
            S->s.state = StartAndEnd; \
            goto TERMINATE; \
        } \
    } while (0)

#define FAIL(...) \
    do { \
        logError(S, __VA_ARGS__); \
        status = Error; \
        S->s.state = Terminated; \
        goto TERMINATE; \
    } while (0)

#endif /* API_H */
