/*
 * fuzz_fmu.c - libFuzzer target of one FMU's C sources (fmu/src + fmu/<Model>/model.c + the
 * generated config.h): both wrappers, FMI 2.0 and FMI 3.0, are linked into one binary (the
 * sources differ only by the instantiation token, and the fmi2* and fmi3* names do not clash),
 * so one campaign covers both. build.py compiles it once per FMU.
 *
 * The first byte picks the FMI version (bit 0), the interface (bit 1: Model Exchange, else
 * Co-Simulation) and the mode (bits 2-3):
 *   0  the state deserializer on the raw remaining bytes (fmi2DeSerializeFMUstate /
 *      fmi3DeserializeFMUState): what an importer reads back from a file;
 *   1  a real serialised state of a stepped instance, edited by the input ((offset, double)
 *      pairs into its body) and re-signed, so that the field checks behind the checksum are
 *      reached; a state that is accepted is then set and stepped;
 *   2, 3  a sequence of calls: the setters of every type with arbitrary value references and
 *      doubles, doSteps, mode changes, getters, FMU-state round trips.
 * Steps are capped (MAX_STEP_SUBSTEPS solver steps each, MAX_STEPS per input) so that an input
 * runs in milliseconds; the FMU's own MAX_SUBSTEPS bound is tested in tests/export. The
 * controller (FUZZ_CONTROLLER) plans its whole reference, t_f / step_size CLIK samples, when it
 * leaves initialisation: the harness keeps that at MAX_SAMPLES (t_f starts at SHORT_T_F, and a
 * set or an edited state that would exceed it is skipped), the cost the model file's bounds
 * allow being measured elsewhere.
 */
#include <stddef.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "model.h"
#include "input.h"

#define MAX_OPS 48
#define MAX_STEPS 4
#define MAX_STEP_SUBSTEPS 64.0
#define HEADER_SIZE 88   /* state.c's SerialHeader: magic, token, sizes, checksum */
#define CHECKSUM_AT 80
#define MAX_SAMPLES 40.0
#define SHORT_T_F 0.005
#define NX_ARRAY ((NX) > 0 ? (NX) : 1)

static unsigned takeU16(Input *in)
{
    unsigned lo = takeByte(in);
    return lo | ((unsigned)takeByte(in) << 8);
}

/* The loggers format the message as an importer would: an FMI 2.0 message is a printf format
 * (the FMU doubles every '%'), so formatting it checks that escaping. */
static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                    fmi2String category, fmi2String message, ...)
{
    char text[4096];
    va_list args;
    (void)env; (void)name; (void)status; (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof(text), message, args);
    va_end(args);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                    fmi3String message)
{
    (void)env; (void)status; (void)category;
    (void)strlen(message);
}

/* Whether model data md plans a reference of at most MAX_SAMPLES samples (always, but for the
 * controller). */
static int affordable(const ModelData *md)
{
#ifdef FUZZ_CONTROLLER
    return md->t_f / md->step_size <= MAX_SAMPLES;
#else
    (void)md;
    return 1;
#endif
}

/* affordable() of a serialised state's body (one the deserializer accepted) */
static int affordableBody(const uint8_t *body)
{
    InstanceState x;
    memcpy(&x, body, sizeof(x));
    return affordable(&x.modelData);
}

/* Whether setting vr to x keeps the instance affordable (a white-box peek at the instance). */
static int affordableSet(void *c, unsigned vr, double x)
{
#ifdef FUZZ_CONTROLLER
    ModelData md = ((ModelInstance *)c)->s.modelData;
    if (vr == vr_t_f) {
        md.t_f = x;
    } else if (vr == vr_step_size) {
        md.step_size = x;
    }
    return affordable(&md);
#else
    (void)c; (void)vr; (void)x;
    return 1;
#endif
}

static const fmi2CallbackFunctions callbacks2 = {logger2, calloc, free, NULL, NULL};

typedef struct {
    int v3;
    int me;
    void *c;
} Fmu;

static int hInstantiate(Fmu *f, int loggingOn)
{
    if (f->v3) {
        f->c = f->me ? fmi3InstantiateModelExchange("fuzz", INSTANTIATION_TOKEN, NULL, 0, loggingOn,
                                                    NULL, logger3)
                     : fmi3InstantiateCoSimulation("fuzz", INSTANTIATION_TOKEN, NULL, 0, loggingOn, 0,
                                                   0, NULL, 0, NULL, logger3, NULL);
    } else {
        f->c = fmi2Instantiate("fuzz", f->me ? fmi2ModelExchange : fmi2CoSimulation,
                               INSTANTIATION_TOKEN, NULL, &callbacks2, 0, loggingOn);
    }
#ifdef FUZZ_CONTROLLER
    if (f->c) {
        const double t_f = SHORT_T_F;
        const unsigned vr = vr_t_f;
        (void)(f->v3 ? fmi3SetFloat64(f->c, &vr, 1, &t_f, 1) : fmi2SetReal(f->c, &vr, 1, &t_f));
    }
#endif
    return f->c != NULL;
}

static void freeInstance(Fmu *f)
{
    if (f->v3) {
        fmi3FreeInstance(f->c);
    } else {
        fmi2FreeInstance(f->c);
    }
}

static int initialize(Fmu *f, double start)
{
    int s;
    if (f->v3) {
        s = fmi3EnterInitializationMode(f->c, 0, 0.0, start, 0, 0.0);
        if (s <= fmi3Warning) {
            s = fmi3ExitInitializationMode(f->c);
        }
        if (s <= fmi3Warning && f->me) {
            s = fmi3EnterContinuousTimeMode(f->c);
        }
    } else {
        s = fmi2SetupExperiment(f->c, 0, 0.0, start, 0, 0.0);
        if (s <= fmi2Warning) {
            s = fmi2EnterInitializationMode(f->c);
        }
        if (s <= fmi2Warning) {
            s = fmi2ExitInitializationMode(f->c);
        }
        if (s <= fmi2Warning && f->me) {
            s = fmi2EnterContinuousTimeMode(f->c);
        }
    }
    return s;
}

static double readReal(Fmu *f, unsigned vr)
{
    double x = 0.0;
    if (f->v3) {
        (void)fmi3GetFloat64(f->c, &vr, 1, &x, 1);
    } else {
        (void)fmi2GetReal(f->c, &vr, 1, &x);
    }
    return x;
}

/* One step of h (capped at MAX_STEP_SUBSTEPS solver steps), or in Model Exchange the
 * derivatives and a new continuous state. */
static void hStep(Fmu *f, double h)
{
    double x[NX_ARRAY], dx[NX_ARRAY];
    double t = readReal(f, vr_time);
    const double solver = readReal(f, vr_step_size);
    if (!(h / solver <= MAX_STEP_SUBSTEPS)) {
        h = solver;
    }
    if (f->me) {
        size_t i;
        if (f->v3) {
            if (fmi3GetContinuousStates(f->c, x, NX) > fmi3Warning ||
                fmi3GetContinuousStateDerivatives(f->c, dx, NX) > fmi3Warning) {
                return;
            }
        } else if (fmi2GetContinuousStates(f->c, x, NX) > fmi2Warning ||
                   fmi2GetDerivatives(f->c, dx, NX) > fmi2Warning) {
            return;
        }
        for (i = 0; i < NX; ++i) {
            x[i] += h * dx[i];
        }
        if (f->v3) {
            (void)fmi3SetTime(f->c, t + h);
            (void)fmi3SetContinuousStates(f->c, x, NX);
        } else {
            (void)fmi2SetTime(f->c, t + h);
            (void)fmi2SetContinuousStates(f->c, x, NX);
        }
    } else if (f->v3) {
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        (void)fmi3DoStep(f->c, t, h, 0, &event, &terminate, &early, &last);
    } else {
        (void)fmi2DoStep(f->c, t, h, 0);
    }
}

static void readAll(Fmu *f)
{
    unsigned vr;
    for (vr = 0; vr < (unsigned)N_VALUE_REFERENCES; ++vr) {
        (void)readReal(f, vr);
    }
}

static int deserialize(Fmu *f, const uint8_t *bytes, size_t n, void **state)
{
    if (f->v3) {
        return fmi3DeserializeFMUState(f->c, bytes, n, state);
    }
    return fmi2DeSerializeFMUstate(f->c, (const fmi2Byte *)bytes, n, state);
}

static size_t serialize(Fmu *f, void *state, uint8_t *bytes, size_t max)
{
    size_t n = 0;
    if (f->v3) {
        if (fmi3SerializedFMUStateSize(f->c, state, &n) > fmi3Warning || n > max ||
            fmi3SerializeFMUState(f->c, state, bytes, n) > fmi3Warning) {
            return 0;
        }
    } else if (fmi2SerializedFMUstateSize(f->c, state, &n) > fmi2Warning || n > max ||
               fmi2SerializeFMUstate(f->c, state, (fmi2Byte *)bytes, n) > fmi2Warning) {
        return 0;
    }
    return n;
}

static void hSetState(Fmu *f, void *state)
{
    if (f->v3) {
        (void)fmi3SetFMUState(f->c, state);
    } else {
        (void)fmi2SetFMUstate(f->c, state);
    }
}

static void hFreeState(Fmu *f, void **state)
{
    if (f->v3) {
        (void)fmi3FreeFMUState(f->c, state);
    } else {
        (void)fmi2FreeFMUstate(f->c, state);
    }
}

static uint64_t fnv1a(const uint8_t *bytes, size_t n)
{
    uint64_t h = UINT64_C(14695981039346656037);
    size_t i;
    for (i = 0; i < n; ++i) {
        h = (h ^ bytes[i]) * UINT64_C(1099511628211);
    }
    return h;
}

/* Mode 1: a real state, edited and re-signed. */
static void editedState(Fmu *f, Input *in)
{
    uint8_t bytes[1 << 14];
    void *state = NULL;
    size_t n;
    if (initialize(f, 0.0) > fmi2Warning) {
        return;
    }
    hStep(f, readReal(f, vr_step_size));
    if (f->v3 ? fmi3GetFMUState(f->c, &state) > fmi3Warning
              : fmi2GetFMUstate(f->c, &state) > fmi2Warning) {
        return;
    }
    n = serialize(f, state, bytes, sizeof(bytes));
    if (n > HEADER_SIZE) {
        const size_t body = n - HEADER_SIZE;
        uint64_t checksum;
        while (in->size > 0) {
            /* an 8-byte aligned double (the body is doubles but for a few ints) or one byte */
            const unsigned at = takeU16(in);
            if (at & 1u) {
                bytes[HEADER_SIZE + (at >> 1) % body] = takeByte(in);
            } else {
                const size_t k = ((at >> 1) * 8u) % body;
                const double x = takeDouble(in);
                if (k + sizeof(x) <= body) {
                    memcpy(bytes + HEADER_SIZE + k, &x, sizeof(x));
                }
            }
        }
        checksum = fnv1a(bytes + HEADER_SIZE, body);
        memcpy(bytes + CHECKSUM_AT, &checksum, sizeof(checksum));
        if (deserialize(f, bytes, n, &state) <= fmi2Warning &&
            affordableBody(bytes + HEADER_SIZE)) {
            hSetState(f, state);
            readAll(f);
            hStep(f, readReal(f, vr_step_size));
            readAll(f);
        }
    }
    hFreeState(f, &state);
}

/* Modes 2 and 3: a sequence of calls. */
static void calls(Fmu *f, Input *in)
{
    void *state = NULL;
    int ops = 0, steps = 0;
    while (in->size > 0 && ops++ < MAX_OPS) {
        const uint8_t op = takeByte(in);
        const unsigned vr = takeU16(in) % (N_VALUE_REFERENCES + 4);  /* some unknown too */
        switch (op % 10) {
        case 0: {
            const double x = takeDouble(in);
            if (!affordableSet(f->c, vr, x)) {
                break;
            }
            if (f->v3) {
                (void)fmi3SetFloat64(f->c, &vr, 1, &x, 1);
            } else {
                (void)fmi2SetReal(f->c, &vr, 1, &x);
            }
            break;
        }
        case 1: {
            const int i = (int)takeU16(in);
            const fmi3Boolean b = (fmi3Boolean)(i & 1);
            const fmi3String s = "x";
            const fmi2Boolean b2 = i & 1;
            if (f->v3) {
                (void)fmi3SetInt32(f->c, &vr, 1, &i, 1);
                (void)fmi3SetBoolean(f->c, &vr, 1, &b, 1);
                (void)fmi3SetString(f->c, &vr, 1, &s, 1);
                (void)fmi3SetFloat32(f->c, &vr, 1, (const float *)(const void *)&i, 1);
            } else {
                (void)fmi2SetInteger(f->c, &vr, 1, &i);
                (void)fmi2SetBoolean(f->c, &vr, 1, &b2);
                (void)fmi2SetString(f->c, &vr, 1, &s);
            }
            break;
        }
        case 2:
            (void)initialize(f, takeDouble(in));
            break;
        case 3:
            if (steps++ < MAX_STEPS) {
                hStep(f, takeDouble(in));
            }
            break;
        case 4:
            readAll(f);
            break;
        case 5: {
            uint8_t bytes[1 << 14];
            size_t n;
            if (state == NULL) {
                (void)(f->v3 ? fmi3GetFMUState(f->c, &state) : fmi2GetFMUstate(f->c, &state));
            } else if ((n = serialize(f, state, bytes, sizeof(bytes))) > 0) {
                (void)deserialize(f, bytes, n, &state);
                hSetState(f, state);
            }
            break;
        }
        case 6:
            hFreeState(f, &state);
            break;
        case 7: {
            const unsigned known = takeU16(in) % (N_VALUE_REFERENCES + 4);
            const double seed = takeDouble(in);
            double out = 0.0;
            if (f->v3) {
                (void)fmi3GetDirectionalDerivative(f->c, &vr, 1, &known, 1, &seed, 1, &out, 1);
                (void)fmi3GetAdjointDerivative(f->c, &vr, 1, &known, 1, &seed, 1, &out, 1);
            } else {
                (void)fmi2GetDirectionalDerivative(f->c, &vr, 1, &known, 1, &seed, &out);
            }
            break;
        }
        case 8:
            (void)(f->v3 ? fmi3Reset(f->c) : fmi2Reset(f->c));
            break;
        default:
            (void)(f->v3 ? fmi3Terminate(f->c) : fmi2Terminate(f->c));
            break;
        }
    }
    /* a state left here is freed with its instance (LeakSanitizer checks that) */
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Input in = {data, size};
    const uint8_t head = takeByte(&in);
    Fmu f;
    f.v3 = head & 1;
    f.me = (head >> 1) & 1;
    if (!hInstantiate(&f, (head >> 4) & 1)) {
        return 0;
    }
    switch ((head >> 2) & 3) {
    case 0: {
        void *state = NULL;
        if (deserialize(&f, in.data, in.size, &state) <= fmi2Warning &&
            affordableBody(in.data + HEADER_SIZE)) {
            hSetState(&f, state);
            readAll(&f);
        }
        hFreeState(&f, &state);
        break;
    }
    case 1:
        editedState(&f, &in);
        break;
    default:
        calls(&f, &in);
        break;
    }
    freeInstance(&f);
    return 0;
}
