/*
 * run_loop.c - the closed loop of Cobot7Loop.ssp (the controller FMU Cobot7Controller around the
 * dynamics FMU Cobot7Dynamics, both FMI 2.0 Co-Simulation) with no Python in the process: both
 * FMUs loaded with dlopen / LoadLibrary, the parameters read from the SSP's .ssv, the loop of
 * cobot7_env/experiments/cosim_fmus.py run_loop.
 *
 * Usage:
 *     run_loop <controller FMU dir> <arm FMU dir> <parameters.ssv>
 *              [--ssd SystemStructure.ssd] [--stop-time T] [--repeats R (5)]
 *
 *   <controller FMU dir>, <arm FMU dir>: the two FMUs of the SSP, unzipped (modelDescription.xml
 *       and binaries/<platform>/<modelIdentifier>.so|.dll in each).
 *   <parameters.ssv>: the SSP's resources/Cobot7Loop.ssv. Each parameter "Controller.<var>" is
 *       set on the controller, "Arm.<var>" on the arm (value references found by name in each
 *       modelDescription.xml), before initialisation mode.
 *   --ssd FILE: the SSP's SystemStructure.ssd: the run lasts from startTime to stopTime of its
 *       DefaultExperiment, and its connections must be the loop's 21 (Arm.q[i] ->
 *       Controller.q_meas[i], Arm.qd[i] -> Controller.qd_meas[i], Controller.tau[i] ->
 *       Arm.tau[i]), which this host wires by name.
 *   --stop-time T: the stop time, s (overrides the SSD's; one of the two is required).
 *   --repeats R: the loop is run R times (fresh instances each time, 1 <= R <= 101); the results
 *       are those of the last run, the timing the median.
 *
 * With the SSP unzipped into ssp/ and its two FMUs unzipped next to them:
 *     run_loop ssp/resources/Cobot7Controller ssp/resources/Cobot7Dynamics \
 *              ssp/resources/Cobot7Loop.ssv --ssd ssp/SystemStructure.ssd
 *
 * The loop (run_loop's, a Simulink-style order with the controller's direct feedthrough and no
 * delay): the communication step h is the controller's period, Controller.step_size (the SSV's
 * value, else the start value in its modelDescription.xml: 1 ms); n = round((stop - start) / h)
 * + 1 samples; at each sample k: get the arm's q, qd -> set the controller's q_meas, qd_meas ->
 * get the controller's tau, position_error, saturated; then, but for the last sample, set the
 * arm's tau, arm doStep(start + k h, h), controller doStep(start + k h, h).
 *
 * Prints "key value" lines: status ok, parameter_set (the SSV's name), parameters (how many were
 * set), start_time, stop_time, step_size, samples (n), steps (n - 1 communication steps),
 * max_position_error (the max over the n samples of the controller's position_error output, m),
 * saturated_ticks ("none" for a controller without a saturated output: a policy FMU of
 * Cobot7PolicyLoop.ssp, `cobot7 fmu ssp --policy RUN`), q1..q7 and qd1..qd7 of the last sample (%.17g), us_per_tick (median over the
 * repeats of the loop's wall time / steps; instantiation and initialisation, where the
 * controller computes its reference, are not timed), realtime_factor, and repeats_identical (yes
 * if every repeat gave bit-identical results).
 *
 * Exit status: 0 ok; 2 the command line, or a file it names, cannot be used (a bad option, a
 * missing or unreadable file, an SSV or SSD or modelDescription.xml this tiny parser does not
 * understand, a parameter or loop variable that names no Real variable of its FMU); 1 an FMU
 * failed (its binary or a function could not be loaded, or an fmi2* call did not return fmi2OK:
 * the failed call is printed, the FMU's own message comes through the logger, both on stderr).
 *
 * The parsers read only what cobot7_env/export (ssp.py, fmu_xml.py) writes: <ssv:Parameter
 * name="X"><ssv:Real value="V"/></ssv:Parameter> elements with the ssv: prefix, double-quoted
 * attributes, the five predefined XML entities; anything else (another type than ssv:Real, a
 * unit, a child element, another prefix, a character reference) is refused with its line number.
 *
 * It loads the binary of its own platform, as an importer does: binaries/win64/<id>.dll when
 * built for Windows, binaries/aarch64-linux/<id>.so on Linux ARM, else binaries/linux64/<id>.so.
 *
 * Build: cc -std=c99 -O2 -Wall -Wextra -Werror -I <fmpy/c-code> run_loop.c -o run_loop -ldl
 *        (Windows: zig cc -target x86_64-windows-gnu ... run_loop.c -o run_loop.exe)
 * Test: tests/export/test_ssp_host.py. Benchmark: benchmarks/bench_loop.py.
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h> /* isfinite (a macro: no libm) */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#include "host.h"

#define NJ 7
#define MAX_REPEATS 101
#define MAX_NAME 256
#define MAX_ATTRS 32
#define EXIT_USAGE 2
#define EXIT_FMU 1

static const char *PROG = "run_loop";

/* --- small helpers ------------------------------------------------------------------------ */

/* The whole file, NUL-terminated, with every XML comment blanked (newlines kept, so that line
 * numbers stay right); NULL (and a message) if it cannot be read. */
static char *readText(const char *path)
{
    FILE *f = fopen(path, "rb");
    char *text, *p, *end;
    long size;
    if (!f) {
        fprintf(stderr, "%s: cannot open %s: %s\n", PROG, path, strerror(errno));
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fprintf(stderr, "%s: cannot read %s\n", PROG, path);
        fclose(f);
        return NULL;
    }
    text = (char *)malloc((size_t)size + 1);
    if (!text || fread(text, 1, (size_t)size, f) != (size_t)size) {
        fprintf(stderr, "%s: cannot read %s\n", PROG, path);
        fclose(f);
        free(text);
        return NULL;
    }
    fclose(f);
    text[size] = '\0';
    if (strlen(text) != (size_t)size) {
        fprintf(stderr, "%s: %s: a NUL byte: not an XML file\n", PROG, path);
        free(text);
        return NULL;
    }
    for (p = strstr(text, "<!--"); p; p = strstr(end, "<!--")) {
        end = strstr(p + 4, "-->");
        if (!end) {
            fprintf(stderr, "%s: %s: an unterminated XML comment\n", PROG, path);
            free(text);
            return NULL;
        }
        end += 3;
        for (; p < end; ++p) {
            if (*p != '\n') {
                *p = ' ';
            }
        }
    }
    return text;
}

static int lineOf(const char *text, const char *p)
{
    int line = 1;
    for (; text < p; ++text) {
        line += *text == '\n';
    }
    return line;
}

static int isSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

static const char *skipSpace(const char *p)
{
    while (isSpace(*p)) {
        ++p;
    }
    return p;
}

/* 1 if p is "<name" followed by a space, '/' or '>'. */
static int isTag(const char *p, const char *name)
{
    size_t n = strlen(name);
    return p[0] == '<' && strncmp(p + 1, name, n) == 0 &&
           (isSpace(p[1 + n]) || p[1 + n] == '/' || p[1 + n] == '>');
}

/* The next start tag <name ...> at or after p, or NULL. */
static const char *findTag(const char *p, const char *name)
{
    for (p = strchr(p, '<'); p; p = strchr(p + 1, '<')) {
        if (isTag(p, name)) {
            return p;
        }
    }
    return NULL;
}

typedef struct {
    const char *name, *value;
    size_t nameLength, valueLength;
} Attr;

typedef struct {
    Attr attrs[MAX_ATTRS];
    int n;
    int selfClosing;
    const char *end; /* just after the closing '>' */
} Tag;

/* Parse the start tag at p (p[0] == '<'): its double-quoted attributes. 0 on a syntax error. */
static int parseTag(const char *p, Tag *tag)
{
    tag->n = 0;
    tag->selfClosing = 0;
    for (++p; *p && !isSpace(*p) && *p != '/' && *p != '>'; ++p) {
    }
    for (;;) {
        const char *name;
        p = skipSpace(p);
        if (*p == '>' || (p[0] == '/' && p[1] == '>')) {
            tag->selfClosing = *p == '/';
            tag->end = p + (tag->selfClosing ? 2 : 1);
            return 1;
        }
        name = p;
        while (*p && !isSpace(*p) && *p != '=' && *p != '>' && *p != '/' && *p != '"') {
            ++p;
        }
        if (p == name || tag->n == MAX_ATTRS) {
            return 0;
        }
        tag->attrs[tag->n].name = name;
        tag->attrs[tag->n].nameLength = (size_t)(p - name);
        p = skipSpace(p);
        if (*p != '=') {
            return 0;
        }
        p = skipSpace(p + 1);
        if (*p != '"') {
            return 0;
        }
        tag->attrs[tag->n].value = ++p;
        while (*p && *p != '"' && *p != '<') {
            ++p;
        }
        if (*p != '"') {
            return 0;
        }
        tag->attrs[tag->n].valueLength = (size_t)(p - tag->attrs[tag->n].value);
        ++tag->n;
        ++p;
    }
}

/* Attribute `name` of the tag, entities decoded, into out (n bytes): 1 found, 0 absent, -1 too
 * long or an entity other than the five predefined ones. */
static int attribute(const Tag *tag, const char *name, char *out, size_t n)
{
    static const char *const entities[5][2] = {
        {"&amp;", "&"}, {"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&apos;", "'"}};
    int i, e;
    for (i = 0; i < tag->n; ++i) {
        const Attr *a = &tag->attrs[i];
        size_t j = 0, k = 0;
        if (a->nameLength != strlen(name) || strncmp(a->name, name, a->nameLength) != 0) {
            continue;
        }
        while (j < a->valueLength) {
            if (k + 1 >= n) {
                return -1;
            }
            if (a->value[j] != '&') {
                out[k++] = a->value[j++];
                continue;
            }
            for (e = 0; e < 5; ++e) {
                size_t m = strlen(entities[e][0]);
                if (j + m <= a->valueLength && strncmp(a->value + j, entities[e][0], m) == 0) {
                    out[k++] = entities[e][1][0];
                    j += m;
                    break;
                }
            }
            if (e == 5) {
                return -1;
            }
        }
        out[k] = '\0';
        return 1;
    }
    return 0;
}

/* A whole xs:double (as strtod reads it, surrounding spaces allowed); 0 if s is not one. */
static int parseDouble(const char *s, double *x)
{
    char *end;
    errno = 0;
    *x = strtod(s, &end);
    return end != s && *skipSpace(end) == '\0' && errno != ERANGE;
}

/* --- the FMUs ----------------------------------------------------------------------------- */

typedef struct {
    char name[MAX_NAME];
    fmi2ValueReference vr;
    int isReal, hasStart;
    double start;
} Variable;

typedef struct {
    const char *component; /* the SSD's name: "Controller" or "Arm" */
    const char *dir;
    char guid[MAX_NAME], identifier[MAX_NAME];
    Variable *vars;
    int nvars;
    Library lib;
    Api api;
    fmi2Component c;
} Fmu;

/* A problem at `at` in `text`, the contents of `file`: "run_loop: FILE:LINE: MESSAGE<hint>" on
 * stderr, then leave through the caller's `done` label (the readers below use these names). */
#define XML_FAIL_HINT(at, hint, ...) \
    do { \
        fprintf(stderr, "%s: %s:%d: ", PROG, file, lineOf(text, at)); \
        fprintf(stderr, __VA_ARGS__); \
        fprintf(stderr, "%s\n", hint); \
        goto done; \
    } while (0)
#define XML_FAIL(at, ...) XML_FAIL_HINT(at, "", __VA_ARGS__)
#define SSV_FAIL(at, ...) \
    XML_FAIL_HINT(at, " (this host reads only <ssv:Parameter name=\"X\"><ssv:Real " \
                  "value=\"V\"/></ssv:Parameter>, as cobot7_env.export.ssp writes it)", \
                  __VA_ARGS__)

/* modelDescription.xml of an unzipped FMU: GUID, Co-Simulation model identifier, and the name,
 * value reference, type and start value of every ScalarVariable. 0 (and a message) on failure. */
static int readModelDescription(Fmu *fmu)
{
    char path[4096], value[MAX_NAME], *text;
    const char *p, *file = path;
    Tag tag;
    int ok = 0, cap = 0;
    snprintf(path, sizeof(path), "%s/modelDescription.xml", fmu->dir);
    if (!(text = readText(path))) {
        return 0;
    }
    if (!(p = findTag(text, "fmiModelDescription")) || !parseTag(p, &tag)) {
        XML_FAIL(p ? p : text, "no <fmiModelDescription> start tag");
    }
    if (attribute(&tag, "fmiVersion", value, sizeof(value)) != 1 || strcmp(value, "2.0") != 0) {
        XML_FAIL(p, "fmiVersion must be \"2.0\" (this host is FMI 2.0)");
    }
    if (attribute(&tag, "guid", fmu->guid, sizeof(fmu->guid)) != 1) {
        XML_FAIL(p, "no guid attribute");
    }
    if (!(p = findTag(text, "CoSimulation")) || !parseTag(p, &tag) ||
        attribute(&tag, "modelIdentifier", fmu->identifier, sizeof(fmu->identifier)) != 1 ||
        !fmu->identifier[0] || strpbrk(fmu->identifier, "/\\")) {
        XML_FAIL(p ? p : text, "no <CoSimulation modelIdentifier=\"...\">: not a Co-Simulation FMU");
    }
    for (p = findTag(text, "ScalarVariable"); p; p = findTag(p + 1, "ScalarVariable")) {
        Variable *v;
        const char *child;
        char *end;
        unsigned long vr;
        if (!parseTag(p, &tag) || tag.selfClosing) {
            XML_FAIL(p, "a <ScalarVariable> start tag this parser does not understand");
        }
        if (fmu->nvars == cap) {
            Variable *more;
            cap = cap ? 2 * cap : 64;
            if (!(more = (Variable *)realloc(fmu->vars, (size_t)cap * sizeof(Variable)))) {
                XML_FAIL(p, "out of memory");
            }
            fmu->vars = more;
        }
        v = &fmu->vars[fmu->nvars];
        memset(v, 0, sizeof(*v));
        if (attribute(&tag, "name", v->name, sizeof(v->name)) != 1 || !v->name[0]) {
            XML_FAIL(p, "a ScalarVariable without a name this parser reads");
        }
        if (attribute(&tag, "valueReference", value, sizeof(value)) != 1) {
            XML_FAIL(p, "ScalarVariable %s: no valueReference", v->name);
        }
        errno = 0;
        vr = strtoul(value, &end, 10);
        if (end == value || *end || errno || value[0] == '-' || vr > 0xFFFFFFFFUL) {
            XML_FAIL(p, "ScalarVariable %s: valueReference \"%s\" is not an unsigned int", v->name,
                    value);
        }
        v->vr = (fmi2ValueReference)vr;
        child = skipSpace(tag.end);
        if (isTag(child, "Real")) {
            v->isReal = 1;
            if (!parseTag(child, &tag)) {
                XML_FAIL(child, "ScalarVariable %s: a <Real> tag this parser does not understand",
                        v->name);
            }
            if (attribute(&tag, "start", value, sizeof(value)) == 1) {
                if (!parseDouble(value, &v->start)) {
                    XML_FAIL(child, "ScalarVariable %s: start \"%s\" is not a number", v->name,
                            value);
                }
                v->hasStart = 1;
            }
        }
        ++fmu->nvars;
    }
    if (fmu->nvars == 0) {
        XML_FAIL(text, "no ScalarVariable");
    }
    ok = 1;
done:
    free(text);
    return ok;
}

static const Variable *findVariable(const Fmu *fmu, const char *name)
{
    int i;
    for (i = 0; i < fmu->nvars; ++i) {
        if (strcmp(fmu->vars[i].name, name) == 0) {
            return &fmu->vars[i];
        }
    }
    return NULL;
}

/* The value reference of the Real variable `name`; 0 (and a message naming `what` needs it)
 * if there is none. */
static int realReference(const Fmu *fmu, const char *name, fmi2ValueReference *vr,
                         const char *what)
{
    const Variable *v = findVariable(fmu, name);
    if (!v || !v->isReal) {
        fprintf(stderr, "%s: %s: %s/modelDescription.xml has no Real variable %s (%s)\n", PROG,
                fmu->component, fmu->dir, name, what);
        return 0;
    }
    *vr = v->vr;
    return 1;
}

/* The value references of name[1..n] ("q" -> q[1], ..., q[n]). */
static int vectorReferences(const Fmu *fmu, const char *name, int n, fmi2ValueReference *vr)
{
    char full[MAX_NAME];
    int i;
    for (i = 0; i < n; ++i) {
        snprintf(full, sizeof(full), "%s[%d]", name, i + 1);
        if (!realReference(fmu, full, &vr[i], "a variable of the loop")) {
            return 0;
        }
    }
    return 1;
}

/* Load the FMU's binary for this platform and its fmi2* functions. */
static int loadBinary(Fmu *fmu)
{
    char path[4096];
    const char *missing;
    snprintf(path, sizeof(path), "%s/" BINARY_DIR "%s" BINARY_EXT, fmu->dir, fmu->identifier);
    if (!(fmu->lib = openLibrary(path))) {
        fprintf(stderr, "%s: %s: loading %s failed: %s\n", PROG, fmu->component, path,
                libraryError());
        return 0;
    }
    if ((missing = loadApi(fmu->lib, &fmu->api)) != NULL) {
        fprintf(stderr, "%s: %s: %s not found in %s: %s\n", PROG, fmu->component, missing, path,
                libraryError());
        return 0;
    }
    return 1;
}

/* --- the parameter file and the system structure ------------------------------------------ */

typedef struct {
    char name[MAX_NAME], text[MAX_NAME];
    double value;
    Fmu *fmu;          /* the component it belongs to */
    const char *local; /* its name in that FMU (after "Controller." / "Arm.") */
    fmi2ValueReference vr;
} Parameter;

typedef struct {
    char name[MAX_NAME];
    Parameter *items;
    int n;
} ParameterSet;

/* The <ssv:Parameter name="X"><ssv:Real value="V"/></ssv:Parameter> elements of the SSV. */
static int readParameters(const char *file, ParameterSet *set)
{
    char *text;
    const char *p, *q = NULL;
    Tag tag;
    int ok = 0, cap = 0, i;
    if (!(text = readText(file))) {
        return 0;
    }
    if (!(p = findTag(text, "ssv:ParameterSet")) || !parseTag(p, &tag)) {
        SSV_FAIL(p ? p : text, "no <ssv:ParameterSet> start tag");
    }
    if (attribute(&tag, "name", set->name, sizeof(set->name)) != 1) {
        strcpy(set->name, "-");
    }
    for (p = findTag(text, "ssv:Parameter"); p; p = findTag(q, "ssv:Parameter")) {
        Parameter *par;
        char value[MAX_NAME];
        if (!parseTag(p, &tag) || tag.selfClosing || tag.n != 1 ||
            attribute(&tag, "name", value, sizeof(value)) != 1 || !value[0]) {
            SSV_FAIL(p, "an <ssv:Parameter> tag with other attributes than one name=\"...\"");
        }
        if (set->n == cap) {
            Parameter *more;
            cap = cap ? 2 * cap : 64;
            if (!(more = (Parameter *)realloc(set->items, (size_t)cap * sizeof(Parameter)))) {
                SSV_FAIL(p, "out of memory");
            }
            set->items = more;
        }
        par = &set->items[set->n];
        memset(par, 0, sizeof(*par));
        strcpy(par->name, value);
        for (i = 0; i < set->n; ++i) {
            if (strcmp(set->items[i].name, par->name) == 0) {
                SSV_FAIL(p, "parameter %s given twice", par->name);
            }
        }
        q = skipSpace(tag.end);
        if (!isTag(q, "ssv:Real")) {
            SSV_FAIL(q, "parameter %s: its value is not an <ssv:Real>", par->name);
        }
        if (!parseTag(q, &tag) || !tag.selfClosing || tag.n != 1 ||
            attribute(&tag, "value", par->text, sizeof(par->text)) != 1) {
            SSV_FAIL(q, "parameter %s: an <ssv:Real> with other attributes than one "
                     "value=\"...\", or with content", par->name);
        }
        if (!parseDouble(par->text, &par->value)) {
            SSV_FAIL(q, "parameter %s: value \"%s\" is not a number", par->name, par->text);
        }
        q = skipSpace(tag.end);
        if (strncmp(q, "</ssv:Parameter>", 16) != 0) {
            SSV_FAIL(q, "parameter %s: more than one <ssv:Real> in it", par->name);
        }
        q += 16;
        ++set->n;
    }
    q = set->n ? q : tag.end;
    if (!strstr(q, "</ssv:ParameterSet>")) {
        SSV_FAIL(q, "no </ssv:ParameterSet> after the parameters: the file is cut short");
    }
    ok = 1;
done:
    free(text);
    return ok;
}

/* The loop this host wires: (start element, start connector, end element, end connector). */
static void loopConnection(int k, char *out, size_t n)
{
    static const char *const wires[3][4] = {{"Arm", "q", "Controller", "q_meas"},
                                            {"Arm", "qd", "Controller", "qd_meas"},
                                            {"Controller", "tau", "Arm", "tau"}};
    const char *const *w = wires[k % 3];
    snprintf(out, n, "%s.%s[%d]->%s.%s[%d]", w[0], w[1], k / 3 + 1, w[2], w[3], k / 3 + 1);
}

/* SystemStructure.ssd: start and stop time of the DefaultExperiment (*hasStop 0 if it has no
 * stopTime), and a check that its connections are exactly the loop's 3 * NJ. */
static int readSystemStructure(const char *file, double *start, double *stop, int *hasStop)
{
    char *text, value[MAX_NAME], seen[3 * NJ];
    char a[MAX_NAME], ca[MAX_NAME], b[MAX_NAME], cb[MAX_NAME], wire[4 * MAX_NAME + 8];
    char expected[MAX_NAME];
    const char *p;
    Tag tag;
    int ok = 0, k, count = 0;
    if (!(text = readText(file))) {
        return 0;
    }
    memset(seen, 0, sizeof(seen));
    if (!findTag(text, "ssd:SystemStructureDescription")) {
        XML_FAIL(text, "no <ssd:SystemStructureDescription> start tag");
    }
    *start = 0.0;
    *hasStop = 0;
    if ((p = findTag(text, "ssd:DefaultExperiment"))) {
        if (!parseTag(p, &tag)) {
            XML_FAIL(p, "an <ssd:DefaultExperiment> tag this parser does not understand");
        }
        if (attribute(&tag, "startTime", value, sizeof(value)) == 1 &&
            !parseDouble(value, start)) {
            XML_FAIL(p, "startTime \"%s\" is not a number", value);
        }
        if (attribute(&tag, "stopTime", value, sizeof(value)) == 1) {
            if (!parseDouble(value, stop)) {
                XML_FAIL(p, "stopTime \"%s\" is not a number", value);
            }
            *hasStop = 1;
        }
    }
    for (p = findTag(text, "ssd:Connection"); p; p = findTag(p + 1, "ssd:Connection")) {
        if (!parseTag(p, &tag) || attribute(&tag, "startElement", a, sizeof(a)) != 1 ||
            attribute(&tag, "startConnector", ca, sizeof(ca)) != 1 ||
            attribute(&tag, "endElement", b, sizeof(b)) != 1 ||
            attribute(&tag, "endConnector", cb, sizeof(cb)) != 1) {
            XML_FAIL(p, "an <ssd:Connection> without startElement, startConnector, endElement "
                     "and endConnector");
        }
        snprintf(wire, sizeof(wire), "%s.%s->%s.%s", a, ca, b, cb);
        for (k = 0; k < 3 * NJ; ++k) {
            loopConnection(k, expected, sizeof(expected));
            if (strcmp(wire, expected) == 0) {
                break;
            }
        }
        if (k == 3 * NJ || seen[k]) {
            XML_FAIL(p, "connection %s is not %s of the loop this host wires (Arm.q[i] -> "
                     "Controller.q_meas[i], Arm.qd[i] -> Controller.qd_meas[i], "
                     "Controller.tau[i] -> Arm.tau[i])", wire, k == 3 * NJ ? "one" : "once");
        }
        seen[k] = 1;
        ++count;
    }
    if (count != 3 * NJ) {
        for (k = 0; seen[k]; ++k) {
        }
        loopConnection(k, expected, sizeof(expected));
        XML_FAIL(text, "%d connections, the loop has %d: %s is missing", count, 3 * NJ,
                 expected);
    }
    ok = 1;
done:
    free(text);
    return ok;
}

/* --- the loop ----------------------------------------------------------------------------- */

typedef struct {
    fmi2ValueReference armQ[2 * NJ], armTau[NJ]; /* q[1..7], qd[1..7]; tau[1..7] */
    fmi2ValueReference ctlIn[2 * NJ];             /* q_meas[1..7], qd_meas[1..7] */
    fmi2ValueReference ctlOut[NJ + 2];            /* tau[1..7], position_error, saturated */
    size_t nOut; /* NJ + 2; NJ + 1 for a controller without saturated (a policy FMU) */
} Wiring;

typedef struct {
    double x[2 * NJ]; /* q, qd of the last sample */
    double maxError;
    long saturated;
    double seconds; /* the loop's wall time */
} Result;

static const char *statusName(fmi2Status s)
{
    static const char *const names[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error",
                                        "fmi2Fatal", "fmi2Pending"};
    return (int)s >= 0 && (int)s < 6 ? names[s] : "an unknown status";
}

#define CALL(fmu, call, ...) \
    do { \
        fmi2Status s_ = (fmu)->api.call; \
        if (s_ != fmi2OK) { \
            fprintf(stderr, "%s: %s: ", PROG, (fmu)->component); \
            fprintf(stderr, __VA_ARGS__); \
            fprintf(stderr, " returned %d (%s)\n", (int)s_, statusName(s_)); \
            goto fail; \
        } \
    } while (0)

static void freeInstances(Fmu *ctl, Fmu *arm)
{
    if (ctl->c) {
        ctl->api.freeInstance(ctl->c);
        ctl->c = NULL;
    }
    if (arm->c) {
        arm->api.freeInstance(arm->c);
        arm->c = NULL;
    }
}

static int instantiate(Fmu *fmu, const fmi2CallbackFunctions *callbacks)
{
    fmu->c = fmu->api.instantiate(fmu->component, fmi2CoSimulation, fmu->guid, "", callbacks,
                                  fmi2False, fmi2False);
    if (!fmu->c) {
        fprintf(stderr, "%s: %s: fmi2Instantiate returned NULL\n", PROG, fmu->component);
        return 0;
    }
    return 1;
}

/* One run: fresh instances, the parameters, initialisation, n samples, terminate, free. */
static int runOnce(Fmu *ctl, Fmu *arm, const ParameterSet *set, const Wiring *w,
                   const fmi2CallbackFunctions *callbacks, double start, double h, long n,
                   Result *r)
{
    double x[2 * NJ], out[NJ + 2], t0;
    long k;
    int i;
    Fmu *both[2];
    both[0] = ctl;
    both[1] = arm;
    r->maxError = 0.0;
    r->saturated = 0;
    if (!instantiate(ctl, callbacks) || !instantiate(arm, callbacks)) {
        goto fail;
    }
    for (i = 0; i < 2; ++i) {
        CALL(both[i], setupExperiment(both[i]->c, fmi2False, 0.0, start, fmi2False, 0.0),
             "fmi2SetupExperiment(startTime = %.17g)", start);
    }
    for (i = 0; i < set->n; ++i) {
        const Parameter *par = &set->items[i];
        CALL(par->fmu, setReal(par->fmu->c, &par->vr, 1, &par->value),
             "fmi2SetReal(%s = %s) (parameter %s)", par->local, par->text, par->name);
    }
    for (i = 0; i < 2; ++i) {
        CALL(both[i], enterInitializationMode(both[i]->c), "fmi2EnterInitializationMode");
        CALL(both[i], exitInitializationMode(both[i]->c), "fmi2ExitInitializationMode");
    }
    t0 = now();
    for (k = 0; k < n; ++k) {
        const double t = start + (double)k * h;
        CALL(arm, getReal(arm->c, w->armQ, 2 * NJ, x), "fmi2GetReal(q, qd) at t = %.17g", t);
        CALL(ctl, setReal(ctl->c, w->ctlIn, 2 * NJ, x), "fmi2SetReal(q_meas, qd_meas) at t = "
             "%.17g", t);
        CALL(ctl, getReal(ctl->c, w->ctlOut, w->nOut, out), "fmi2GetReal(tau, position_error%s) "
             "at t = %.17g", w->nOut == NJ + 2 ? ", saturated" : "", t);
        if (out[NJ] > r->maxError || out[NJ] != out[NJ]) {
            r->maxError = out[NJ];
        }
        r->saturated += w->nOut == NJ + 2 && out[NJ + 1] != 0.0;
        if (k < n - 1) {
            CALL(arm, setReal(arm->c, w->armTau, NJ, out), "fmi2SetReal(tau) at t = %.17g", t);
            CALL(arm, doStep(arm->c, t, h, fmi2True), "fmi2DoStep(%.17g, %.17g)", t, h);
            CALL(ctl, doStep(ctl->c, t, h, fmi2True), "fmi2DoStep(%.17g, %.17g)", t, h);
        }
    }
    r->seconds = now() - t0;
    if (w->nOut == NJ + 1) {
        r->saturated = -1; /* printed as "none" */
    }
    memcpy(r->x, x, sizeof(x));
    for (i = 0; i < 2; ++i) {
        CALL(both[i], terminate(both[i]->c), "fmi2Terminate");
    }
    freeInstances(ctl, arm);
    return 1;
fail:
    freeInstances(ctl, arm);
    return 0;
}

/* --- main --------------------------------------------------------------------------------- */

static int usage(const char *message)
{
    if (message) {
        fprintf(stderr, "%s: %s\n", PROG, message);
    }
    fprintf(stderr,
            "usage: %s <controller FMU dir> <arm FMU dir> <parameters.ssv> "
            "[--ssd SystemStructure.ssd] [--stop-time T] [--repeats R]\n"
            "  (the two FMUs unzipped; the run lasts to --stop-time, else to the SSD's "
            "DefaultExperiment stopTime)\n",
            PROG);
    return EXIT_USAGE;
}

/* Match each parameter to its component and Real variable, and the loop's variables. */
static int resolve(ParameterSet *set, Fmu *ctl, Fmu *arm, Wiring *w, double *h)
{
    const Variable *step;
    int i;
    for (i = 0; i < set->n; ++i) {
        Parameter *par = &set->items[i];
        if (strncmp(par->name, "Controller.", 11) == 0) {
            par->fmu = ctl;
            par->local = par->name + 11;
        } else if (strncmp(par->name, "Arm.", 4) == 0) {
            par->fmu = arm;
            par->local = par->name + 4;
        } else {
            fprintf(stderr, "%s: parameter %s: names no component of the loop (Controller.<name> "
                    "or Arm.<name>)\n", PROG, par->name);
            return 0;
        }
        if (!realReference(par->fmu, par->local, &par->vr, "parameter of the SSV")) {
            return 0;
        }
    }
    if (!vectorReferences(arm, "q", NJ, w->armQ) ||
        !vectorReferences(arm, "qd", NJ, w->armQ + NJ) ||
        !vectorReferences(arm, "tau", NJ, w->armTau) ||
        !vectorReferences(ctl, "q_meas", NJ, w->ctlIn) ||
        !vectorReferences(ctl, "qd_meas", NJ, w->ctlIn + NJ) ||
        !vectorReferences(ctl, "tau", NJ, w->ctlOut) ||
        !realReference(ctl, "position_error", &w->ctlOut[NJ], "an output the loop reads")) {
        return 0;
    }
    /* saturated: the paper's controller's; a policy FMU (Cobot7Policy) has none */
    w->nOut = findVariable(ctl, "saturated") ? NJ + 2 : NJ + 1;
    if (w->nOut == NJ + 2 &&
        !realReference(ctl, "saturated", &w->ctlOut[NJ + 1], "an output the loop reads")) {
        return 0;
    }
    /* The communication step: the controller's period. */
    for (i = 0; i < set->n; ++i) {
        if (set->items[i].fmu == ctl && strcmp(set->items[i].local, "step_size") == 0) {
            *h = set->items[i].value;
            return 1;
        }
    }
    if (!(step = findVariable(ctl, "step_size")) || !step->isReal || !step->hasStart) {
        fprintf(stderr, "%s: Controller (%s) has no Real step_size with a start value: the "
                "communication step is unknown\n", PROG, ctl->dir);
        return 0;
    }
    *h = step->start;
    return 1;
}

int main(int argc, char **argv)
{
    const char *ssd = NULL;
    double start = 0.0, stop = 0.0, stopArg = 0.0, h = 0.0, times[MAX_REPEATS], span, median;
    int hasStop = 0, haveStopArg = 0, repeats = 5, identical = 1, i, r, rc = EXIT_USAGE;
    long n;
    ParameterSet set;
    Fmu ctl, arm;
    Wiring wiring;
    Result result, first;
    fmi2CallbackFunctions callbacks;

    memset(&set, 0, sizeof(set));
    memset(&ctl, 0, sizeof(ctl));
    memset(&arm, 0, sizeof(arm));
    memset(&first, 0, sizeof(first));
    ctl.component = "Controller";
    arm.component = "Arm";
    if (argc < 4) {
        return usage(argc == 1 ? NULL : "three arguments are required");
    }
    for (i = 1; i < 4; ++i) {
        if (argv[i][0] == '-') {
            return usage("the first three arguments are the two FMU directories and the SSV");
        }
    }
    for (i = 4; i < argc; ++i) {
        char *end;
        if (i + 1 >= argc) {
            fprintf(stderr, "%s: %s: a value is missing\n", PROG, argv[i]);
            return usage(NULL);
        }
        if (strcmp(argv[i], "--ssd") == 0) {
            ssd = argv[++i];
        } else if (strcmp(argv[i], "--stop-time") == 0) {
            if (!parseDouble(argv[++i], &stopArg)) {
                fprintf(stderr, "%s: --stop-time %s: not a number\n", PROG, argv[i]);
                return usage(NULL);
            }
            haveStopArg = 1;
        } else if (strcmp(argv[i], "--repeats") == 0) {
            long v = strtol(argv[++i], &end, 10);
            if (end == argv[i] || *end || v < 1 || v > MAX_REPEATS) {
                fprintf(stderr, "%s: --repeats %s: an integer in [1, %d]\n", PROG, argv[i],
                        MAX_REPEATS);
                return usage(NULL);
            }
            repeats = (int)v;
        } else {
            fprintf(stderr, "%s: unknown option %s\n", PROG, argv[i]);
            return usage(NULL);
        }
    }
    ctl.dir = argv[1];
    arm.dir = argv[2];
    if (ssd && !readSystemStructure(ssd, &start, &stop, &hasStop)) {
        goto done;
    }
    if (haveStopArg) {
        stop = stopArg;
        hasStop = 1;
    }
    if (!hasStop) {
        rc = usage(ssd ? "the SSD's DefaultExperiment has no stopTime: give --stop-time"
                       : "give --ssd or --stop-time");
        goto done;
    }
    if (!readParameters(argv[3], &set) || !readModelDescription(&ctl) ||
        !readModelDescription(&arm) || !resolve(&set, &ctl, &arm, &wiring, &h)) {
        goto done;
    }
    span = stop - start;
    if (!(h > 0.0) || !isfinite(h) || !(span >= 0.0) || !isfinite(span) || span / h > 1e9) {
        fprintf(stderr, "%s: start %.17g s, stop %.17g s, step %.17g s: not a run of at most "
                "1e9 steps\n", PROG, start, stop, h);
        goto done;
    }
    n = (long)(span / h + 0.5) + 1; /* round() of run_loop (span >= 0; no ties here) */

    rc = EXIT_FMU;
    if (!loadBinary(&ctl) || !loadBinary(&arm)) {
        goto done;
    }
    memset(&callbacks, 0, sizeof(callbacks));
    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    for (r = 0; r < repeats; ++r) {
        if (!runOnce(&ctl, &arm, &set, &wiring, &callbacks, start, h, n, &result)) {
            goto done;
        }
        times[r] = result.seconds;
        if (r == 0) {
            first = result;
        } else if (memcmp(first.x, result.x, sizeof(result.x)) != 0 ||
                   memcmp(&first.maxError, &result.maxError, sizeof(double)) != 0 ||
                   first.saturated != result.saturated) {
            identical = 0;
        }
    }
    qsort(times, (size_t)repeats, sizeof(double), compareDoubles);
    median = times[repeats / 2];

    printf("status ok\n");
    printf("parameter_set %s\n", set.name);
    printf("parameters %d\n", set.n);
    printf("start_time %.17g\n", start);
    printf("stop_time %.17g\n", stop);
    printf("step_size %.17g\n", h);
    printf("samples %ld\n", n);
    printf("steps %ld\n", n - 1);
    printf("max_position_error %.17g\n", result.maxError);
    if (result.saturated < 0) {
        printf("saturated_ticks none\n");
    } else {
        printf("saturated_ticks %ld\n", result.saturated);
    }
    for (i = 0; i < NJ; ++i) {
        printf("q%d %.17g\n", i + 1, result.x[i]);
    }
    for (i = 0; i < NJ; ++i) {
        printf("qd%d %.17g\n", i + 1, result.x[NJ + i]);
    }
    printf("us_per_tick %.4f\n", n > 1 ? 1e6 * median / (double)(n - 1) : 0.0);
    printf("realtime_factor %.1f\n", median > 0.0 ? (double)(n - 1) * h / median : 0.0);
    printf("repeats %d\n", repeats);
    printf("repeats_identical %s\n", identical ? "yes" : "no");
    rc = 0;
done:
    if (ctl.lib) {
        closeLibrary(ctl.lib);
    }
    if (arm.lib) {
        closeLibrary(arm.lib);
    }
    free(set.items);
    free(ctl.vars);
    free(arm.vars);
    return rc;
}
