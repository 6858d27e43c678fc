/*
 * run_ref.c - re-simulate an unzipped FMU of cobot7 (Cobot7Dynamics or Cobot7Controller; FMI 2.0
 * or 3.0, Co-Simulation or Model Exchange) under constant inputs, with no Python in the process,
 * for the cross-check tests of the platforms FMPy cannot load here (win64 under Wine,
 * aarch64-linux under qemu; tests/export/test_crosscheck_platforms.py). The binary is the one of
 * the host's own platform, named by the modelIdentifier of modelDescription.xml.
 *
 * Usage: run_ref <unzipped FMU dir> <2|3> <cs|me> <stop time> <step> <steps per output>
 *                <input vrs> <input values> <output vrs> <outputs per vr>
 *   (vrs and values comma separated; FMI 3.0: a vr may be an array: the values are those of
 *   the vrs in order, and <outputs per vr> is the size of each output array)
 *
 * Prints one line per output point: the time and the outputs (%.17g). Co-Simulation: doStep of
 * <step>. Model Exchange: the host integrates the FMU's derivatives with the classic RK4 at
 * <step> (fixed step, as the cross-check's _ref.opt StepSize; the FMU then has no event
 * indicator that can fire: limit_stops is off by default). A Model Exchange run needs a model of
 * NX continuous states (the dynamics FMU's 14).
 *
 * Build: cc -std=c99 -O2 -I <fmpy/c-code> run_ref.c -o run_ref -ldl
 */
#define _POSIX_C_SOURCE 200809L
#define _GNU_SOURCE

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

#include "host.h"

#define NX 14       /* q[1..7], qd[1..7] */
#define MAX_VALUES 64

#ifdef _WIN32
#define FMI3_DIR "binaries/x86_64-windows/"
#elif defined(__aarch64__) && defined(__linux__)
#define FMI3_DIR "binaries/aarch64-linux/"
#else
#define FMI3_DIR "binaries/x86_64-linux/"
#endif

static Library lib;

static void *symbol(const char *name)
{
    void *f = librarySymbol(lib, name);
    if (!f) {
        fprintf(stderr, "run_ref: the binary does not export %s\n", name);
        exit(1);
    }
    return f;
}

#define FN(type, name) ((type *)symbol(name))
#define CHECK(call) \
    do { \
        int s_ = (int)(call); \
        if (s_ != 0) { \
            fprintf(stderr, "run_ref: %s returned %d\n", #call, s_); \
            return 1; \
        } \
    } while (0)


static int parseList(const char *text, double *out)
{
    int n = 0;
    char *end;
    while (*text && n < MAX_VALUES) {
        out[n++] = strtod(text, &end);
        text = *end == ',' ? end + 1 : end;
        if (end == text && *text) {
            return -1;
        }
    }
    return n;
}

static void printRow(double t, const double *y, int ny)
{
    int i;
    printf("%.17g", t);
    for (i = 0; i < ny; ++i) {
        printf(" %.17g", y[i]);
    }
    printf("\n");
}

typedef struct {
    int version, me, every, nu, nuVr, nyVr, perVr;
    double stop, h, u[MAX_VALUES];
    unsigned int uVr[MAX_VALUES], yVr[MAX_VALUES];
} Run;

/* One RK4 step of x' = f(t, x) through the FMU's derivatives (setTime, setStates, getDerivs). */
typedef int (*Derivatives)(void *c, double t, const double *x, double *dx);

static int rk4(Derivatives f, void *c, double t, double h, double *x)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    int i;
    CHECK(f(c, t, x, k1));
    for (i = 0; i < NX; ++i) y[i] = x[i] + 0.5 * h * k1[i];
    CHECK(f(c, t + 0.5 * h, y, k2));
    for (i = 0; i < NX; ++i) y[i] = x[i] + 0.5 * h * k2[i];
    CHECK(f(c, t + 0.5 * h, y, k3));
    for (i = 0; i < NX; ++i) y[i] = x[i] + h * k3[i];
    CHECK(f(c, t + h, y, k4));
    for (i = 0; i < NX; ++i) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return 0;
}

static int derivatives2(void *c, double t, const double *x, double *dx)
{
    CHECK(FN(fmi2SetTimeTYPE, "fmi2SetTime")(c, t));
    CHECK(FN(fmi2SetContinuousStatesTYPE, "fmi2SetContinuousStates")(c, x, NX));
    CHECK(FN(fmi2GetDerivativesTYPE, "fmi2GetDerivatives")(c, dx, NX));
    return 0;
}

static int derivatives3(void *c, double t, const double *x, double *dx)
{
    CHECK(FN(fmi3SetTimeTYPE, "fmi3SetTime")(c, t));
    CHECK(FN(fmi3SetContinuousStatesTYPE, "fmi3SetContinuousStates")(c, x, NX));
    CHECK(FN(fmi3GetContinuousStateDerivativesTYPE, "fmi3GetContinuousStateDerivatives")(c, dx, NX));
    return 0;
}

static int run2(const Run *r, const char *guid)
{
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    double x[NX], y[MAX_VALUES], t = 0.0;
    int k, steps = (int)(r->stop / r->h + 0.5);
    fmi2Boolean enter = fmi2False, term = fmi2False;
    fmi2EventInfo info;
    fmi2Component c = FN(fmi2InstantiateTYPE, "fmi2Instantiate")(
        "run_ref", r->me ? fmi2ModelExchange : fmi2CoSimulation, guid, "", &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "run_ref: fmi2Instantiate failed\n");
        return 1;
    }
    CHECK(FN(fmi2SetupExperimentTYPE, "fmi2SetupExperiment")(c, fmi2False, 0.0, 0.0, fmi2True, r->stop));
    CHECK(FN(fmi2SetRealTYPE, "fmi2SetReal")(c, r->uVr, (size_t)r->nu, r->u));
    CHECK(FN(fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode")(c));
    CHECK(FN(fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode")(c));
    if (r->me) {
        do {
            CHECK(FN(fmi2NewDiscreteStatesTYPE, "fmi2NewDiscreteStates")(c, &info));
        } while (info.newDiscreteStatesNeeded);
        CHECK(FN(fmi2EnterContinuousTimeModeTYPE, "fmi2EnterContinuousTimeMode")(c));
        CHECK(FN(fmi2GetContinuousStatesTYPE, "fmi2GetContinuousStates")(c, x, NX));
    }
    for (k = 0; k <= steps; ++k) {
        if (k % r->every == 0) {
            if (r->me) {
                CHECK(derivatives2(c, t, x, y)); /* the outputs at (t, x) */
            }
            CHECK(FN(fmi2GetRealTYPE, "fmi2GetReal")(c, r->yVr, (size_t)r->nyVr, y));
            printRow(t, y, r->nyVr);
        }
        if (k == steps) {
            break;
        }
        if (r->me) {
            CHECK(rk4(derivatives2, c, t, r->h, x));
            t = (k + 1) * r->h;
            CHECK(derivatives2(c, t, x, y));
            CHECK(FN(fmi2CompletedIntegratorStepTYPE, "fmi2CompletedIntegratorStep")(c, fmi2True, &enter, &term));
        } else {
            CHECK(FN(fmi2DoStepTYPE, "fmi2DoStep")(c, t, r->h, fmi2True));
            t = (k + 1) * r->h;
        }
    }
    CHECK(FN(fmi2TerminateTYPE, "fmi2Terminate")(c));
    FN(fmi2FreeInstanceTYPE, "fmi2FreeInstance")(c);
    return 0;
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%s] status %d: %s\n", category ? category : "", (int)status, message ? message : "");
}

static int run3(const Run *r, const char *token)
{
    double x[NX], y[MAX_VALUES], t = 0.0;
    int k, steps = (int)(r->stop / r->h + 0.5), ny = r->nyVr * r->perVr;
    fmi3Boolean b[5];
    fmi3Float64 next, last;
    fmi3Instance c = r->me
        ? FN(fmi3InstantiateModelExchangeTYPE, "fmi3InstantiateModelExchange")(
              "run_ref", token, NULL, fmi3False, fmi3False, NULL, logger3)
        : FN(fmi3InstantiateCoSimulationTYPE, "fmi3InstantiateCoSimulation")(
              "run_ref", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL, logger3, NULL);
    if (!c) {
        fprintf(stderr, "run_ref: fmi3Instantiate failed\n");
        return 1;
    }
    /* FMI 3.0: nuVr inputs (arrays or scalars), nu values in all */
    CHECK(FN(fmi3SetFloat64TYPE, "fmi3SetFloat64")(c, r->uVr, (size_t)r->nuVr, r->u, (size_t)r->nu));
    CHECK(FN(fmi3EnterInitializationModeTYPE, "fmi3EnterInitializationMode")(c, fmi3False, 0.0, 0.0, fmi3True, r->stop));
    CHECK(FN(fmi3ExitInitializationModeTYPE, "fmi3ExitInitializationMode")(c));
    if (r->me) {
        do {
            CHECK(FN(fmi3UpdateDiscreteStatesTYPE, "fmi3UpdateDiscreteStates")(c, &b[0], &b[1], &b[2], &b[3], &b[4], &next));
        } while (b[0]);
        CHECK(FN(fmi3EnterContinuousTimeModeTYPE, "fmi3EnterContinuousTimeMode")(c));
        CHECK(FN(fmi3GetContinuousStatesTYPE, "fmi3GetContinuousStates")(c, x, NX));
    }
    for (k = 0; k <= steps; ++k) {
        if (k % r->every == 0) {
            if (r->me) {
                CHECK(derivatives3(c, t, x, y));
            }
            CHECK(FN(fmi3GetFloat64TYPE, "fmi3GetFloat64")(c, r->yVr, (size_t)r->nyVr, y, (size_t)ny));
            printRow(t, y, ny);
        }
        if (k == steps) {
            break;
        }
        if (r->me) {
            CHECK(rk4(derivatives3, c, t, r->h, x));
            t = (k + 1) * r->h;
            CHECK(derivatives3(c, t, x, y));
            CHECK(FN(fmi3CompletedIntegratorStepTYPE, "fmi3CompletedIntegratorStep")(c, fmi3True, &b[0], &b[1]));
        } else {
            CHECK(FN(fmi3DoStepTYPE, "fmi3DoStep")(c, t, r->h, fmi3True, &b[0], &b[1], &b[2], &last));
            t = (k + 1) * r->h;
        }
    }
    CHECK(FN(fmi3TerminateTYPE, "fmi3Terminate")(c));
    FN(fmi3FreeInstanceTYPE, "fmi3FreeInstance")(c);
    return 0;
}

static int parseVrs(const char *text, unsigned int *out)
{
    double v[MAX_VALUES];
    int i, n = parseList(text, v);
    for (i = 0; i < n; ++i) {
        out[i] = (unsigned int)v[i];
    }
    return n;
}

int main(int argc, char **argv)
{
    char path[4096], token[256], identifier[256];
    Run r;
    if (argc != 11) {
        fprintf(stderr, "usage: run_ref DIR 2|3 cs|me STOP STEP EVERY IN_VRS IN_VALUES OUT_VRS PER_VR\n");
        return 2;
    }
    memset(&r, 0, sizeof r);
    r.version = atoi(argv[2]);
    r.me = strcmp(argv[3], "me") == 0;
    r.stop = strtod(argv[4], NULL);
    r.h = strtod(argv[5], NULL);
    r.every = atoi(argv[6]);
    r.nu = parseList(argv[8], r.u);
    r.nyVr = parseVrs(argv[9], r.yVr);
    r.perVr = atoi(argv[10]);
    if ((r.version != 2 && r.version != 3) || r.h <= 0.0 || r.every < 1 || r.nu < 1 || r.nyVr < 1 ||
        r.perVr < 1 || r.nyVr * r.perVr > MAX_VALUES || (r.nuVr = parseVrs(argv[7], r.uVr)) < 1 ||
        (r.version == 2 && r.nuVr != r.nu)) {
        fprintf(stderr, "run_ref: bad arguments\n");
        return 2;
    }
    if (!readAttribute(argv[1], r.version == 2 ? "guid" : "instantiationToken", token, sizeof token)) {
        fprintf(stderr, "run_ref: no GUID in %s/modelDescription.xml\n", argv[1]);
        return 1;
    }
    if (!readAttribute(argv[1], "modelIdentifier", identifier, sizeof identifier)) {
        fprintf(stderr, "run_ref: no modelIdentifier in %s/modelDescription.xml\n", argv[1]);
        return 1;
    }
    snprintf(path, sizeof(path), "%s/%s%s%s", argv[1], r.version == 2 ? BINARY_DIR : FMI3_DIR, identifier,
             BINARY_EXT);
    lib = openLibrary(path);
    if (!lib) {
        fprintf(stderr, "run_ref: cannot load %s: %s\n", path, libraryError());
        return 1;
    }
    return r.version == 2 ? run2(&r, token) : run3(&r, token);
}
