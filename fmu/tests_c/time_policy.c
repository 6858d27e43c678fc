/*
 * time_policy.c - time an unzipped Cobot7Policy FMU (FMI 2.0 Co-Simulation) tick by tick with
 * no Python in the process, on a recorded joint trajectory, for benchmarks/bench_policy.py.
 *
 * Usage: time_policy <unzipped FMU dir> <states file> <ticks> <vr q_meas1> <vr tau1>
 *                    [<name>=<value> ...]
 *
 * The states file holds <ticks> rows of 14 doubles (q[1..7], qd[1..7], native byte order): the
 * arm's state at each tick of a recorded loop (the dynamics FMU is not run here, so the time is
 * the policy FMU's alone). The inputs q_meas[1..7], qd_meas[1..7] are the 14 value references
 * from <vr q_meas1> on, the outputs tau[1..7] the 7 from <vr tau1> on (the bench reads both from
 * modelDescription.xml). Parameters by value reference, set before initialisation:
 * <vr>=<value> (the case, a goal).
 *
 * Per tick, as a master does it: setReal(q_meas, qd_meas), getReal(tau), doStep(1 tick); each
 * tick timed on its own (host.h's monotonic clock). Prints one line "tick <k> <ns>" per tick,
 * then "tau_last" with the last tick's torques (%.17g: the bench checks them against FMPy's).
 *
 * Build: cc -std=c99 -O2 -I <fmpy/c-code> time_policy.c -o time_policy -ldl
 */
#define _POSIX_C_SOURCE 200809L
#define _GNU_SOURCE

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#include "host.h"

#define NJ 7
#define MAX_PARAMS 16

static Library lib;

static void *symbol(const char *name)
{
    void *f = librarySymbol(lib, name);
    if (!f) {
        fprintf(stderr, "time_policy: the binary does not export %s\n", name);
        exit(1);
    }
    return f;
}

#define CHECK(call) \
    do { \
        fmi2Status s_ = (call); \
        if (s_ != fmi2OK) { \
            fprintf(stderr, "time_policy: %s returned %d\n", #call, s_); \
            return 1; \
        } \
    } while (0)

int main(int argc, char **argv)
{
    char path[4096], *guid;
    const char *dir;
    FILE *f;
    double *x, tau[NJ], h, t0, t1;
    long ticks, k;
    fmi2ValueReference vr_in[2 * NJ], vr_tau[NJ], vr_par[MAX_PARAMS];
    fmi2Real par[MAX_PARAMS];
    int i, n_par = 0;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enterInit;
    fmi2ExitInitializationModeTYPE *exitInit;
    fmi2SetRealTYPE *setReal;
    fmi2GetRealTYPE *getReal;
    fmi2DoStepTYPE *doStep;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *freeInstance;

    if (argc < 6 || argc - 6 > MAX_PARAMS) {
        fprintf(stderr, "usage: time_policy <unzipped FMU dir> <states file> <ticks> <vr q_meas1> "
                        "<vr tau1> [<vr>=<value> ...] (at most %d)\n", MAX_PARAMS);
        return 2;
    }
    dir = argv[1];
    ticks = strtol(argv[3], NULL, 10);
    if (ticks < 1) {
        fprintf(stderr, "time_policy: ticks = %s: expected a whole number >= 1\n", argv[3]);
        return 2;
    }
    for (i = 0; i < 2 * NJ; ++i) vr_in[i] = (fmi2ValueReference)(strtoul(argv[4], NULL, 10) + (unsigned long)i);
    for (i = 0; i < NJ; ++i) vr_tau[i] = (fmi2ValueReference)(strtoul(argv[5], NULL, 10) + (unsigned long)i);
    for (i = 6; i < argc; ++i) {
        char *eq = strchr(argv[i], '=');
        if (!eq) {
            fprintf(stderr, "time_policy: parameter %s: expected <vr>=<value>\n", argv[i]);
            return 2;
        }
        vr_par[n_par] = (fmi2ValueReference)strtoul(argv[i], NULL, 10);
        par[n_par++] = strtod(eq + 1, NULL);
    }
    x = malloc(sizeof(double) * 2 * NJ * (size_t)ticks);
    f = fopen(argv[2], "rb");
    if (!x || !f || fread(x, sizeof(double) * 2 * NJ, (size_t)ticks, f) != (size_t)ticks) {
        fprintf(stderr, "time_policy: cannot read %ld states from %s\n", ticks, argv[2]);
        return 1;
    }
    fclose(f);

    /* the GUID and the step size from modelDescription.xml: the first guid="..." and the
     * start of step_size are all this host needs, so a plain search does */
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "time_policy: cannot open %s\n", path);
        return 1;
    }
    {
        static char xml[1 << 22];
        size_t n = fread(xml, 1, sizeof xml - 1, f);
        char *g, *s;
        xml[n] = '\0';
        fclose(f);
        g = strstr(xml, "guid=\"");
        s = strstr(xml, "name=\"step_size\"");
        s = s ? strstr(s, "start=\"") : NULL;
        if (!g || !s) {
            fprintf(stderr, "time_policy: no guid or step_size start in %s\n", path);
            return 1;
        }
        g += 6;
        *strchr(g, '"') = '\0';
        guid = g;
        h = strtod(s + 7, NULL);
    }

    snprintf(path, sizeof path, "%s/" BINARY_DIR "Cobot7Policy" BINARY_EXT, dir);
    lib = openLibrary(path);
    if (!lib) {
        fprintf(stderr, "time_policy: cannot load %s: %s\n", path, libraryError());
        return 1;
    }
    instantiate = (fmi2InstantiateTYPE *)symbol("fmi2Instantiate");
    setup = (fmi2SetupExperimentTYPE *)symbol("fmi2SetupExperiment");
    enterInit = (fmi2EnterInitializationModeTYPE *)symbol("fmi2EnterInitializationMode");
    exitInit = (fmi2ExitInitializationModeTYPE *)symbol("fmi2ExitInitializationMode");
    setReal = (fmi2SetRealTYPE *)symbol("fmi2SetReal");
    getReal = (fmi2GetRealTYPE *)symbol("fmi2GetReal");
    doStep = (fmi2DoStepTYPE *)symbol("fmi2DoStep");
    terminate = (fmi2TerminateTYPE *)symbol("fmi2Terminate");
    freeInstance = (fmi2FreeInstanceTYPE *)symbol("fmi2FreeInstance");

    c = instantiate("time_policy", fmi2CoSimulation, guid, "", &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "time_policy: fmi2Instantiate failed\n");
        return 1;
    }
    CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    if (n_par) CHECK(setReal(c, vr_par, (size_t)n_par, par));
    CHECK(enterInit(c));
    CHECK(exitInit(c));
    for (k = 0; k < ticks; ++k) {
        t0 = now();
        CHECK(setReal(c, vr_in, 2 * NJ, x + 2 * NJ * k));
        CHECK(getReal(c, vr_tau, NJ, tau));
        CHECK(doStep(c, (double)k * h, h, fmi2True));
        t1 = now();
        printf("tick %ld %.0f\n", k, (t1 - t0) * 1e9);
    }
    printf("tau_last");
    for (i = 0; i < NJ; ++i) printf(" %.17g", tau[i]);
    printf("\n");
    CHECK(terminate(c));
    freeInstance(c);
    closeLibrary(lib);
    free(x);
    return 0;
}
