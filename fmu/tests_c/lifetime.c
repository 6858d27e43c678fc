/*
 * lifetime.c - the FMU's lifetime, linked with one FMU's sources (both wrappers, FMI 2.0 and 3.0,
 * as fuzz/fuzz_fmu.c links them): built by tests/export/test_fmu_lifetime.py, once with
 * -fsanitize=address (every call after free must read no freed memory, and FMU states left to
 * the instance must not leak) and once optimised for the figures.
 *
 *   lifetime after-free    every entry point of both versions and interfaces called with a freed
 *                          instance: "<function> <status>" lines, then "freed_messages N"
 *   lifetime stop-time     doSteps up to and past a stopTime the master defined
 *   lifetime cycles N      N instantiate / get-state / serialize / free cycles of each version
 *                          (states left to the instance): RSS (kB) and open fds before and after
 *   lifetime bench N       N doSteps of 1 ms, repeated: the median CPU ns per doStep, and of
 *                          the cheapest call (fmi2GetRealStatus: the entry checks and nothing else)
 */
#define _POSIX_C_SOURCE 200809L  /* clock_gettime */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <dirent.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "config.h"

static int freedMessages = 0;
static int failures = 0;

static void count(const char *message)
{
    if (strstr(message, "the instance was freed") || strstr(message, "already freed")) {
        ++freedMessages;
    }
}

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    char text[2048];
    va_list args;
    (void)env; (void)name; (void)status; (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof(text), message, args);
    va_end(args);
    count(text);
    if (getenv("LIFETIME_VERBOSE")) {
        fprintf(stderr, "%s\n", text);
    }
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message)
{
    (void)env; (void)status; (void)category;
    count(message);
    if (getenv("LIFETIME_VERBOSE")) {
        fprintf(stderr, "%s\n", message);
    }
}

static const fmi2CallbackFunctions callbacks = {logger2, calloc, free, NULL, NULL};

static fmi2Component new2(fmi2Type type)
{
    return fmi2Instantiate("lifetime", type, INSTANTIATION_TOKEN, NULL, &callbacks, fmi2False,
                           fmi2False);
}

static fmi3Instance new3(int me)
{
    return me ? fmi3InstantiateModelExchange("lifetime", INSTANTIATION_TOKEN, NULL, fmi3False,
                                             fmi3False, NULL, logger3)
              : fmi3InstantiateCoSimulation("lifetime", INSTANTIATION_TOKEN, NULL, fmi3False,
                                            fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                                            logger3, NULL);
}

static void report(const char *call, int status, int expected)
{
    printf("%s %d\n", call, status);
    if (status != expected) {
        ++failures;
        fprintf(stderr, "FAIL %s returned %d, expected %d\n", call, status, expected);
    }
}

#define E2(call) report(#call, (int)(call), (int)fmi2Error)
#define E3(call) report(#call, (int)(call), (int)fmi3Error)

/* Every fmi2 function that takes an instance, called with the freed c. */
static void afterFree2(fmi2Component c)
{
    fmi2ValueReference vr = 0;
    fmi2Real r = 0.0, x[NX > 0 ? NX : 1] = {0.0};
    fmi2Integer i = 0;
    fmi2Boolean b = fmi2False, b2 = fmi2False;
    fmi2String s = "";
    fmi2FMUstate state = NULL;
    fmi2Byte bytes[8];
    size_t n = 0;
    fmi2EventInfo info;
    fmi2Status st;
    E2(fmi2SetDebugLogging(c, fmi2True, 0, NULL));
    E2(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    E2(fmi2EnterInitializationMode(c));
    E2(fmi2ExitInitializationMode(c));
    E2(fmi2Terminate(c));
    E2(fmi2Reset(c));
    E2(fmi2GetReal(c, &vr, 1, &r));
    E2(fmi2GetInteger(c, &vr, 1, &i));
    E2(fmi2GetBoolean(c, &vr, 1, &b));
    E2(fmi2GetString(c, &vr, 1, &s));
    E2(fmi2SetReal(c, &vr, 1, &r));
    E2(fmi2SetInteger(c, &vr, 1, &i));
    E2(fmi2SetBoolean(c, &vr, 1, &b));
    E2(fmi2SetString(c, &vr, 1, &s));
    E2(fmi2GetFMUstate(c, &state));
    E2(fmi2SetFMUstate(c, state));
    E2(fmi2FreeFMUstate(c, &state));
    E2(fmi2SerializedFMUstateSize(c, state, &n));
    E2(fmi2SerializeFMUstate(c, state, bytes, sizeof(bytes)));
    E2(fmi2DeSerializeFMUstate(c, bytes, sizeof(bytes), &state));
    E2(fmi2GetDirectionalDerivative(c, &vr, 1, &vr, 1, &r, &r));
    E2(fmi2EnterEventMode(c));
    E2(fmi2NewDiscreteStates(c, &info));
    E2(fmi2EnterContinuousTimeMode(c));
    E2(fmi2CompletedIntegratorStep(c, fmi2True, &b, &b2));
    E2(fmi2SetTime(c, 0.0));
    E2(fmi2SetContinuousStates(c, x, NX));
    E2(fmi2GetDerivatives(c, x, NX));
    E2(fmi2GetEventIndicators(c, x, 0));
    E2(fmi2GetContinuousStates(c, x, NX));
    E2(fmi2GetNominalsOfContinuousStates(c, x, NX));
    E2(fmi2SetRealInputDerivatives(c, &vr, 1, &i, &r));
    E2(fmi2GetRealOutputDerivatives(c, &vr, 1, &i, &r));
    E2(fmi2DoStep(c, 0.0, 1e-3, fmi2True));
    E2(fmi2CancelStep(c));
    E2(fmi2GetStatus(c, fmi2DoStepStatus, &st));
    E2(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &r));
    E2(fmi2GetIntegerStatus(c, fmi2DoStepStatus, &i));
    E2(fmi2GetBooleanStatus(c, fmi2Terminated, &b));
    E2(fmi2GetStringStatus(c, fmi2PendingStatus, &s));
    fmi2FreeInstance(c);  /* a second free: logged, ignored */
}

#define OTHER3(Type, CType) \
    do { \
        CType v_; \
        memset(&v_, 0, sizeof(v_)); \
        E3(fmi3Get##Type(c, &vr, 1, &v_, 1)); \
        E3(fmi3Set##Type(c, &vr, 1, &v_, 1)); \
    } while (0)

/* Every fmi3 function that takes an instance, called with the freed c. */
static void afterFree3(fmi3Instance c)
{
    fmi3ValueReference vr = 0;
    fmi3Float64 r = 0.0, x[NX > 0 ? NX : 1] = {0.0};
    fmi3Boolean b1, b2, b3, b4, b5;
    fmi3FMUState state = NULL;
    fmi3Byte bytes[8];
    fmi3Binary bin = bytes;
    fmi3Clock clock = fmi3False;
    fmi3IntervalQualifier q;
    fmi3UInt64 u1 = 0, u2 = 1;
    fmi3Int32 order = 1;
    fmi3DependencyKind kind;
    size_t n = 0, e1 = 0, e2 = 0;
    E3(fmi3SetDebugLogging(c, fmi3True, 0, NULL));
    E3(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    E3(fmi3ExitInitializationMode(c));
    E3(fmi3EnterEventMode(c));
    E3(fmi3Terminate(c));
    E3(fmi3Reset(c));
    E3(fmi3GetFloat64(c, &vr, 1, &r, 1));
    E3(fmi3SetFloat64(c, &vr, 1, &r, 1));
    OTHER3(Float32, fmi3Float32);
    OTHER3(Int8, fmi3Int8);
    OTHER3(UInt8, fmi3UInt8);
    OTHER3(Int16, fmi3Int16);
    OTHER3(UInt16, fmi3UInt16);
    OTHER3(Int32, fmi3Int32);
    OTHER3(UInt32, fmi3UInt32);
    OTHER3(Int64, fmi3Int64);
    OTHER3(UInt64, fmi3UInt64);
    OTHER3(Boolean, fmi3Boolean);
    OTHER3(String, fmi3String);
    E3(fmi3GetBinary(c, &vr, 1, &n, &bin, 1));
    E3(fmi3SetBinary(c, &vr, 1, &n, &bin, 1));
    E3(fmi3GetClock(c, &vr, 1, &clock));
    E3(fmi3SetClock(c, &vr, 1, &clock));
    E3(fmi3GetNumberOfVariableDependencies(c, vr, &n));
    E3(fmi3GetVariableDependencies(c, vr, &e1, &vr, &e2, &kind, 1));
    E3(fmi3GetFMUState(c, &state));
    E3(fmi3SetFMUState(c, state));
    E3(fmi3FreeFMUState(c, &state));
    E3(fmi3SerializedFMUStateSize(c, state, &n));
    E3(fmi3SerializeFMUState(c, state, bytes, sizeof(bytes)));
    E3(fmi3DeserializeFMUState(c, bytes, sizeof(bytes), &state));
    E3(fmi3GetDirectionalDerivative(c, &vr, 1, &vr, 1, &r, 1, &r, 1));
    E3(fmi3GetAdjointDerivative(c, &vr, 1, &vr, 1, &r, 1, &r, 1));
    E3(fmi3EnterConfigurationMode(c));
    E3(fmi3ExitConfigurationMode(c));
    E3(fmi3GetIntervalDecimal(c, &vr, 1, &r, &q));
    E3(fmi3GetIntervalFraction(c, &vr, 1, &u1, &u2, &q));
    E3(fmi3GetShiftDecimal(c, &vr, 1, &r));
    E3(fmi3GetShiftFraction(c, &vr, 1, &u1, &u2));
    E3(fmi3SetIntervalDecimal(c, &vr, 1, &r));
    E3(fmi3SetIntervalFraction(c, &vr, 1, &u1, &u2));
    E3(fmi3SetShiftDecimal(c, &vr, 1, &r));
    E3(fmi3SetShiftFraction(c, &vr, 1, &u1, &u2));
    E3(fmi3ActivateModelPartition(c, vr, 0.0));
    E3(fmi3EvaluateDiscreteStates(c));
    E3(fmi3UpdateDiscreteStates(c, &b1, &b2, &b3, &b4, &b5, &r));
    E3(fmi3EnterContinuousTimeMode(c));
    E3(fmi3CompletedIntegratorStep(c, fmi3True, &b1, &b2));
    E3(fmi3SetTime(c, 0.0));
    E3(fmi3SetContinuousStates(c, x, NX));
    E3(fmi3GetContinuousStateDerivatives(c, x, NX));
    E3(fmi3GetEventIndicators(c, x, 0));
    E3(fmi3GetContinuousStates(c, x, NX));
    E3(fmi3GetNominalsOfContinuousStates(c, x, NX));
    E3(fmi3GetNumberOfEventIndicators(c, &n));
    E3(fmi3GetNumberOfContinuousStates(c, &n));
    E3(fmi3EnterStepMode(c));
    E3(fmi3GetOutputDerivatives(c, &vr, 1, &order, &r, 1));
    E3(fmi3DoStep(c, 0.0, 1e-3, fmi3True, &b1, &b2, &b3, &r));
    fmi3FreeInstance(c);
}

/* An instance that was used (initialised, stepped, an FMU state left to it), then freed. */
static void afterFree(void)
{
    fmi2FMUstate s2 = NULL;
    fmi3FMUState s3 = NULL;
    fmi3Boolean b1, b2, b3;
    fmi3Float64 last;
    int me;
    for (me = 0; me <= 1; ++me) {
#ifndef MODEL_EXCHANGE
        if (me) {
            break;
        }
#endif
        fmi2Component c = new2(me ? fmi2ModelExchange : fmi2CoSimulation);
        fmi3Instance c3 = new3(me);
        if (!c || !c3) {
            fprintf(stderr, "FAIL instantiate\n");
            ++failures;
            return;
        }
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        fmi3EnterInitializationMode(c3, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        fmi3ExitInitializationMode(c3);
        if (!me) {
            fmi2DoStep(c, 0.0, 1e-3, fmi2True);
            fmi3DoStep(c3, 0.0, 1e-3, fmi3True, &b1, &b2, &b3, &last);
        }
        fmi2GetFMUstate(c, &s2);
        fmi3GetFMUState(c3, &s3);
        s2 = s3 = NULL;  /* left to the instance: freed with it (LeakSanitizer checks) */
        fmi2FreeInstance(c);
        fmi3FreeInstance(c3);
        afterFree2(c);
        afterFree3(c3);
    }
    printf("freed_messages %d\n", freedMessages);
}

/* stopTime 0.01 s: ten 1 ms steps are allowed, the eleventh is an Error. */
static void stopTime(void)
{
    fmi2Component c = new2(fmi2CoSimulation);
    fmi3Instance c3 = new3(0);
    fmi3Boolean b1, b2, b3;
    fmi3Float64 last;
    int k;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 0.01);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    fmi3EnterInitializationMode(c3, fmi3False, 0.0, 0.0, fmi3True, 0.01);
    fmi3ExitInitializationMode(c3);
    for (k = 0; k < 10; ++k) {
        report("fmi2DoStep_before_stop", fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True), fmi2OK);
        report("fmi3DoStep_before_stop",
               fmi3DoStep(c3, k * 1e-3, 1e-3, fmi3True, &b1, &b2, &b3, &last), fmi3OK);
    }
    report("fmi2DoStep_past_stop", fmi2DoStep(c, 0.01, 1e-3, fmi2True), fmi2Error);
    report("fmi3DoStep_past_stop", fmi3DoStep(c3, 0.01, 1e-3, fmi3True, &b1, &b2, &b3, &last),
           fmi3Error);
    /* reset forgets it: the next experiment has none */
    fmi2Reset(c);
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    for (k = 0; k < 11; ++k) {
        report("fmi2DoStep_after_reset", fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True), fmi2OK);
    }
    fmi2FreeInstance(c);
    fmi3FreeInstance(c3);
}

static long rssKiB(void)
{
    char line[256];
    long kb = -1;
    FILE *f = fopen("/proc/self/status", "r");
    while (f && fgets(line, sizeof(line), f)) {
        if (strncmp(line, "VmRSS:", 6) == 0) {
            kb = strtol(line + 6, NULL, 10);
        }
    }
    if (f) {
        fclose(f);
    }
    return kb;
}

static int openFds(void)
{
    int n = 0;
    DIR *d = opendir("/proc/self/fd");
    while (d && readdir(d)) {
        ++n;
    }
    if (d) {
        closedir(d);
    }
    return n;
}

/* n instantiate / init / get-state / serialize / free cycles of each version */
static void cycles(long n)
{
    long k, rss0 = 0;
    int fd0 = 0;
    unsigned char bytes[1 << 14];
    for (k = 0; k <= n; ++k) {
        fmi2Component c = new2(fmi2CoSimulation);
        fmi3Instance c3 = new3(0);
        fmi2FMUstate s2 = NULL;
        fmi3FMUState s3 = NULL;
        size_t size = 0;
        if (k == 1) {  /* after the first cycle: the allocator's and stdio's first use are paid */
            rss0 = rssKiB();
            fd0 = openFds();
        }
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        fmi2GetFMUstate(c, &s2);
        fmi2SerializedFMUstateSize(c, s2, &size);
        if (size <= sizeof(bytes)) {
            fmi2SerializeFMUstate(c, s2, (fmi2Byte *)bytes, size);
            fmi2DeSerializeFMUstate(c, (fmi2Byte *)bytes, size, &s2);
        }
        fmi3EnterInitializationMode(c3, fmi3False, 0.0, 0.0, fmi3False, 0.0);
        fmi3ExitInitializationMode(c3);
        fmi3GetFMUState(c3, &s3);
        fmi2FreeInstance(c);
        fmi3FreeInstance(c3);
    }
    printf("cycles %ld\nrss_kib_before %ld\nrss_kib_after %ld\nfds_before %d\nfds_after %d\n", n,
           rss0, rssKiB(), fd0, openFds());
}

static double seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);  /* CPU time: a loaded machine's waits do not count */
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int compare(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* the median over 15 repeats of n doSteps of 1 ms (FMI 2.0), ns per doStep */
static void bench(long n)
{
    double t[15];
    int r;
    for (r = 0; r < 15; ++r) {
        fmi2Component c = new2(fmi2CoSimulation);
        double t0;
        long k;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        t0 = seconds();
        for (k = 0; k < n; ++k) {
            if (fmi2DoStep(c, (double)k * 1e-3, 1e-3, fmi2True) != fmi2OK) {
                ++failures;
                break;
            }
        }
        t[r] = (seconds() - t0) / (double)n * 1e9;
        fmi2FreeInstance(c);
    }
    qsort(t, 15, sizeof(t[0]), compare);
    printf("dostep_ns_median %.1f\n", t[7]);
    for (r = 0; r < 15; ++r) {
        fmi2Component c = new2(fmi2CoSimulation);
        fmi2Real last = 0.0;
        double t0;
        long k;
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        t0 = seconds();
        for (k = 0; k < 1000 * n; ++k) {
            (void)fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last);
        }
        t[r] = (seconds() - t0) / (double)(1000 * n) * 1e9;
        fmi2FreeInstance(c);
    }
    qsort(t, 15, sizeof(t[0]), compare);
    printf("call_ns_median %.2f\n", t[7]);
}

int main(int argc, char **argv)
{
    const char *mode = argc > 1 ? argv[1] : "";
    const long n = argc > 2 ? strtol(argv[2], NULL, 10) : 1000;
    if (strcmp(mode, "after-free") == 0) {
        afterFree();
    } else if (strcmp(mode, "stop-time") == 0) {
        stopTime();
    } else if (strcmp(mode, "cycles") == 0) {
        cycles(n);
    } else if (strcmp(mode, "bench") == 0) {
        bench(n);
    } else {
        fprintf(stderr, "usage: lifetime after-free | stop-time | cycles N | bench N\n");
        return 2;
    }
    printf("failures %d\n", failures);
    return failures ? 1 : 0;
}
