/*
 * host.h - what the C hosts of fmu/tests_c (run_fmu.c, run_loop.c) share: loading an FMU's
 * binary of this platform (dlopen / LoadLibrary) and its fmi2* functions, the FMI 2.0 logger, a
 * monotonic clock.
 * Header-only (static inline functions: a host uses what it needs); include it after
 * fmi2Functions.h.
 *
 * BINARY_DIR and BINARY_EXT name the binary of the platform the host is built for, as an
 * importer picks it: binaries/win64/<id>.dll on Windows, binaries/aarch64-linux/<id>.so on Linux
 * ARM, else binaries/linux64/<id>.so.
 */
#ifndef HOST_H
#define HOST_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifdef _WIN32
#include <windows.h>
#define BINARY_DIR "binaries/win64/"
#define BINARY_EXT ".dll"
typedef HMODULE Library;
static inline Library openLibrary(const char *path) { return LoadLibraryA(path); }
static inline void *librarySymbol(Library lib, const char *name)
{
    return (void *)GetProcAddress(lib, name);
}
static inline const char *libraryError(void) { return "Windows error (GetLastError)"; }
static inline void closeLibrary(Library lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
#if defined(__aarch64__) && defined(__linux__)
#define BINARY_DIR "binaries/aarch64-linux/"
#else
#define BINARY_DIR "binaries/linux64/"
#endif
#define BINARY_EXT ".so"
typedef void *Library;
static inline Library openLibrary(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static inline void *librarySymbol(Library lib, const char *name) { return dlsym(lib, name); }
static inline const char *libraryError(void)
{
    const char *e = dlerror();
    return e ? e : "unknown error";
}
static inline void closeLibrary(Library lib) { dlclose(lib); }
#endif


/* --- small helpers ------------------------------------------------------------------------ */

static inline void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    fprintf(stderr, "[%s] %s status %d: ", category ? category : "", name ? name : "", status);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static inline double now(void)
{
#ifdef _WIN32
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
}

static inline int compareDoubles(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* The fmi2* functions the hosts call. */
typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *setReal;
    fmi2GetRealTYPE *getReal;
    fmi2DoStepTYPE *doStep;
} Api;

#define LOAD_SYMBOL(field, name) \
    do { \
        *(void **)(&api->field) = librarySymbol(lib, name); \
        if (!api->field) { \
            return name; \
        } \
    } while (0)

/* Fill api from lib: NULL, or the name of the first function the binary does not export. */
static inline const char *loadApi(Library lib, Api *api)
{
    LOAD_SYMBOL(instantiate, "fmi2Instantiate");
    LOAD_SYMBOL(freeInstance, "fmi2FreeInstance");
    LOAD_SYMBOL(setupExperiment, "fmi2SetupExperiment");
    LOAD_SYMBOL(enterInitializationMode, "fmi2EnterInitializationMode");
    LOAD_SYMBOL(exitInitializationMode, "fmi2ExitInitializationMode");
    LOAD_SYMBOL(terminate, "fmi2Terminate");
    LOAD_SYMBOL(setReal, "fmi2SetReal");
    LOAD_SYMBOL(getReal, "fmi2GetReal");
    LOAD_SYMBOL(doStep, "fmi2DoStep");
    return NULL;
}

/* The value of attribute key="..." in modelDescription.xml (the first one), as
 * "guid" or "instantiationToken". */
static inline int readAttribute(const char *dir, const char *key, char *value, size_t n)
{
    char path[4096], pattern[64], *text, *start, *end;
    long size;
    FILE *f;
    snprintf(path, sizeof(path), "%s/modelDescription.xml", dir);
    snprintf(pattern, sizeof(pattern), " %s=\"", key);
    f = fopen(path, "rb");
    if (!f) {
        return 0;
    }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = (char *)calloc((size_t)size + 1, 1);
    if (!text || fread(text, 1, (size_t)size, f) != (size_t)size) {
        fclose(f);
        free(text);
        return 0;
    }
    fclose(f);
    start = strstr(text, pattern);
    end = start ? strchr(start + strlen(pattern), '"') : NULL;
    if (!start || !end || (size_t)(end - start - strlen(pattern)) >= n) {
        free(text);
        return 0;
    }
    start += strlen(pattern);
    memcpy(value, start, (size_t)(end - start));
    value[end - start] = '\0';
    free(text);
    return 1;
}

#endif /* HOST_H */
