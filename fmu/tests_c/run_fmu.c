/*
 * run_fmu.c - load an unzipped Cobot7Dynamics FMU (dlopen / LoadLibrary) and run it as
 * Co-Simulation with no Python in the process:
 *     instantiate -> setup -> enter/exit initialisation -> N doSteps -> terminate -> free.
 *
 * Usage: run_fmu <unzipped FMU dir> [steps (1000)] [repeats (5)] [--leak-check] [--misuse]
 *
 * Inputs are zero torques, step 1 ms. Prints "key value" lines: status, the time and q, qd
 * after the steps (%.17g), and us_per_step (median over the repeats of the wall time of the N
 * doSteps divided by N). With --leak-check it also instantiates and frees 2000 instances and
 * prints the heap in use before and after (glibc mallinfo2), so that a leak shows. With
 * --misuse it only runs the misuse cases of issue 14 that once hung or aborted a host (a tiny
 * step_size, a step that would need unbounded substeps, a double free) and prints
 * "misuse_<case> <fmi2Status>" for each; a hang shows as the caller's timeout.
 *
 * It loads the binary of its own platform, as an importer does: binaries/win64/Cobot7Dynamics.dll
 * when built for Windows, binaries/aarch64-linux/Cobot7Dynamics.so on Linux ARM, else linux64.
 *
 * Build: cc -std=c99 -O2 -I <fmpy/c-code> run_fmu.c -o run_fmu -ldl
 *        (Windows: zig cc -target x86_64-windows-gnu ... run_fmu.c -o run_fmu.exe)
 */
#define _POSIX_C_SOURCE 200809L
#define _GNU_SOURCE

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "fmi2Functions.h"

#include "host.h"

#define BINARY BINARY_DIR "Cobot7Dynamics" BINARY_EXT

#define NJ 7
#define MAX_REPEATS 101

#define CHECK(call) \
    do { \
        fmi2Status s_ = (call); \
        if (s_ != fmi2OK) { \
            fprintf(stderr, "run_fmu: %s returned %d\n", #call, s_); \
            return 1; \
        } \
    } while (0)

/* Value references: q[1..7] = 1..7, qd[1..7] = 8..14, tau[1..7] = 29..35 (config.h). The
 * test checks these against modelDescription.xml before it trusts this program. */
static const fmi2ValueReference VR_Q[NJ] = {1, 2, 3, 4, 5, 6, 7};
static const fmi2ValueReference VR_QD[NJ] = {8, 9, 10, 11, 12, 13, 14};
static const fmi2ValueReference VR_TAU[NJ] = {29, 30, 31, 32, 33, 34, 35};

static int runOnce(const Api *api, const char *guid, const fmi2CallbackFunctions *callbacks,
                   int steps, double *elapsed, double q[NJ], double qd[NJ], double *t)
{
    const double h = 1e-3;
    double tau[NJ] = {0.0};
    double t0;
    int k;
    fmi2Component c = api->instantiate("run_fmu", fmi2CoSimulation, guid, "", callbacks,
                                       fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "run_fmu: fmi2Instantiate failed\n");
        return 1;
    }
    CHECK(api->setupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(api->enterInitializationMode(c));
    CHECK(api->exitInitializationMode(c));
    t0 = now();
    for (k = 0; k < steps; ++k) {
        CHECK(api->setReal(c, VR_TAU, NJ, tau));
        CHECK(api->doStep(c, k * h, h, fmi2True));
    }
    *elapsed = now() - t0;
    *t = steps * h;
    CHECK(api->getReal(c, VR_Q, NJ, q));
    CHECK(api->getReal(c, VR_QD, NJ, qd));
    CHECK(api->terminate(c));
    api->freeInstance(c);
    return 0;
}

/* The result lines "key value" that tests/export/test_fmu.py and bench_fmu.py parse. */
static void printResults(int steps, double t, const double q[NJ], const double qd[NJ],
                         double medianSeconds)
{
    int i;
    printf("status ok\n");
    printf("steps %d\n", steps);
    printf("time %.17g\n", t);
    for (i = 0; i < NJ; ++i) {
        printf("q%d %.17g\n", i + 1, q[i]);
    }
    for (i = 0; i < NJ; ++i) {
        printf("qd%d %.17g\n", i + 1, qd[i]);
    }
    printf("us_per_step %.4f\n", 1e6 * medianSeconds / steps);
    printf("realtime_factor %.1f\n", (steps * 1e-3) / medianSeconds);
}

static const fmi2ValueReference VR_STEP_SIZE = 70;

/* An initialised instance with step_size h (a refused h is printed as misuse_step_size_<h>). */
static fmi2Component initialised(const Api *api, const char *guid,
                                 const fmi2CallbackFunctions *callbacks, double h, double start)
{
    fmi2Component c = api->instantiate("misuse", fmi2CoSimulation, guid, "", callbacks,
                                       fmi2False, fmi2False);
    if (!c) {
        return NULL;
    }
    printf("misuse_set_step_size_%g %d\n", h, api->setReal(c, &VR_STEP_SIZE, 1, &h));
    api->setupExperiment(c, fmi2False, 0.0, start, fmi2False, 0.0);
    api->enterInitializationMode(c);
    api->exitInitializationMode(c);
    return c;
}

static int runMisuse(const Api *api, const char *guid, const fmi2CallbackFunctions *callbacks)
{
    const double tiny[2] = {1e-300, 1e-9};
    fmi2Component c;
    int i;
    for (i = 0; i < 2; ++i) {  /* refused: the instance is terminated, doStep refused */
        c = initialised(api, guid, callbacks, tiny[i], 0.0);
        printf("misuse_dostep_after_step_size_%g %d\n", tiny[i],
               api->doStep(c, 0.0, 1e-3, fmi2True));
        api->freeInstance(c);
    }
    c = initialised(api, guid, callbacks, 1e-6, 0.0);  /* 1e9 substeps: refused at once */
    printf("misuse_long_step %d\n", api->doStep(c, 0.0, 1e3, fmi2True));
    api->freeInstance(c);
    c = initialised(api, guid, callbacks, 1e-3, 1e20);  /* t + h == t: bounded substeps */
    printf("misuse_time_does_not_advance %d\n", api->doStep(c, 1e20, 1.0, fmi2True));
    api->freeInstance(c);
    api->freeInstance(c);  /* double free: logged and ignored */
    printf("misuse_double_free survived\n");
    return 0;
}

/* 2000 instantiate/step/free cycles; prints the heap in use before and after (glibc only). */
static int checkLeaks(const Api *api, const char *guid, const fmi2CallbackFunctions *callbacks)
{
#ifdef __GLIBC__
    struct mallinfo2 before, after;
    int i;
    fmi2Component c = api->instantiate("warmup", fmi2CoSimulation, guid, "", callbacks,
                                       fmi2False, fmi2False);
    api->freeInstance(c);
    before = mallinfo2();
    for (i = 0; i < 2000; ++i) {
        c = api->instantiate("leak", fmi2CoSimulation, guid, "", callbacks, fmi2False,
                             fmi2False);
        if (!c) {
            fprintf(stderr, "run_fmu: fmi2Instantiate failed in the leak check\n");
            return 1;
        }
        CHECK(api->setupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(api->enterInitializationMode(c));
        CHECK(api->exitInitializationMode(c));
        CHECK(api->doStep(c, 0.0, 1e-3, fmi2True));
        api->freeInstance(c);
    }
    after = mallinfo2();
    printf("heap_in_use_before %lu\n", (unsigned long)before.uordblks);
    printf("heap_in_use_after %lu\n", (unsigned long)after.uordblks);
#else
    (void)api;
    (void)guid;
    (void)callbacks;
#endif
    return 0;
}

int main(int argc, char **argv)
{
    char path[4096], guid[128];
    double q[NJ], qd[NJ], t = 0.0, times[MAX_REPEATS];
    int steps = 1000, repeats = 5, leakCheck = 0, misuse = 0, i, r;
    fmi2CallbackFunctions callbacks;
    Library lib;
    const char *missing;
    Api api;

    if (argc < 2) {
        fprintf(stderr, "usage: %s <unzipped FMU dir> [steps] [repeats] [--leak-check]\n",
                argv[0]);
        return 2;
    }
    for (i = 2; i < argc; ++i) {
        if (strcmp(argv[i], "--leak-check") == 0) {
            leakCheck = 1;
        } else if (strcmp(argv[i], "--misuse") == 0) {
            misuse = 1;
        } else if (i == 2) {
            steps = atoi(argv[i]);
        } else if (i == 3) {
            repeats = atoi(argv[i]);
        }
    }
    if (steps < 1 || repeats < 1 || repeats > MAX_REPEATS) {
        fprintf(stderr, "run_fmu: steps >= 1 and 1 <= repeats <= %d\n", MAX_REPEATS);
        return 2;
    }
    if (!readAttribute(argv[1], "guid", guid, sizeof(guid))) {
        fprintf(stderr, "run_fmu: no guid in %s/modelDescription.xml\n", argv[1]);
        return 1;
    }
    snprintf(path, sizeof(path), "%s/" BINARY, argv[1]);
    lib = openLibrary(path);
    if (!lib) {
        fprintf(stderr, "run_fmu: loading %s failed: %s\n", path, libraryError());
        return 1;
    }
    if ((missing = loadApi(lib, &api)) != NULL) {
        fprintf(stderr, "run_fmu: %s not found: %s\n", missing, libraryError());
        return 1;
    }
    memset(&callbacks, 0, sizeof(callbacks));
    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;

    if (misuse) {
        return runMisuse(&api, guid, &callbacks);
    }
    for (r = 0; r < repeats; ++r) {
        if (runOnce(&api, guid, &callbacks, steps, &times[r], q, qd, &t) != 0) {
            return 1;
        }
    }
    qsort(times, (size_t)repeats, sizeof(double), compareDoubles);
    printResults(steps, t, q, qd, times[repeats / 2]);

    if (leakCheck && checkLeaks(&api, guid, &callbacks) != 0) {
        return 1;
    }
    closeLibrary(lib);
    return 0;
}
