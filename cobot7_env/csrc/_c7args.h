/*
 * _c7args.h - the argument handling every binding of cobot7_env._c7 shares (_c7module.c, the
 * dynamics and CLIK; _c7hot.c, the compiled hot paths): float64 buffers checked by count, kind and
 * finiteness, and finite float scalars (see _c7module.c for the conventions and errors).
 * Header-only (static inline), so that both files compile the one copy.
 */
#ifndef C7ARGS_H
#define C7ARGS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <string.h>

enum { ARG_PARAMS = 0, ARG_IN = 1, ARG_OUT = 2 };

typedef struct {
    const char *name;
    Py_ssize_t n;     /* number of float64 values */
    int kind;         /* ARG_PARAMS: no finiteness check; ARG_IN: must be finite; ARG_OUT */
} argspec;

static inline int is_float64_format(const char *fmt)
{
    return fmt == NULL || strcmp(fmt, "d") == 0 || strcmp(fmt, "@d") == 0 ||
           strcmp(fmt, "=d") == 0;
}

static inline void release_all(Py_buffer *views, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        PyBuffer_Release(&views[i]);
    }
}

/* The most float64 values one buffer can hold: acquire compares sizes in bytes as Py_ssize_t. */
#define MAX_VALUES (PY_SSIZE_T_MAX / (Py_ssize_t)sizeof(double))

/* A count argument from Python in lo..hi, hi the largest whose buffers' sizes (`what`) fit in
 * MAX_VALUES: past it, a size computed for acquire wraps (n = 7^-1 mod 2^61 makes n x 7 values
 * 8 bytes), passes its check, and the C writes past the buffer. Else a ValueError naming the
 * function, the argument, its value and the range; -1. */
static inline int check_count(const char *fname, const char *name, long value, long lo,
                              Py_ssize_t hi, const char *what)
{
    if (value < lo || (Py_ssize_t)value > hi) {
        PyErr_Format(PyExc_ValueError, "%s(): %s = %ld: expected %ld <= %s <= %zd (%s)", fname,
                     name, value, lo, name, hi, what);
        return -1;
    }
    return 0;
}

/* Acquire the buffers of args[0..nspec-1]; on failure set an exception, release what was
 * acquired and return -1. */
static inline int acquire(const char *fname, PyObject *const *args, Py_ssize_t nargs,
                   const argspec *spec, int nspec, Py_buffer *views)
{
    int i;
    if (nargs != nspec) {
        PyErr_Format(PyExc_TypeError, "%s() takes exactly %d arguments (%zd given)", fname,
                     nspec, nargs);
        return -1;
    }
    for (i = 0; i < nspec; ++i) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT;
        Py_buffer *v = &views[i];
        const double *x;
        Py_ssize_t k;
        if (spec[i].kind == ARG_OUT) {
            flags |= PyBUF_WRITABLE;
        }
        if (PyObject_GetBuffer(args[i], v, flags) < 0) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError,
                         "%s(): %s must be a %sC-contiguous float64 buffer (e.g. a numpy "
                         "float64 array), got %.100s",
                         fname, spec[i].name, spec[i].kind == ARG_OUT ? "writable " : "",
                         Py_TYPE(args[i])->tp_name);
            release_all(views, i);
            return -1;
        }
        if (!is_float64_format(v->format) || v->itemsize != (Py_ssize_t)sizeof(double)) {
            PyErr_Format(PyExc_TypeError, "%s(): %s must have dtype float64 (format 'd'), "
                         "got format '%s'", fname, spec[i].name, v->format ? v->format : "B");
            release_all(views, i + 1);
            return -1;
        }
        if (v->len != spec[i].n * (Py_ssize_t)sizeof(double)) {
            PyErr_Format(PyExc_ValueError, "%s(): %s must hold %zd float64 values, got %zd",
                         fname, spec[i].name, spec[i].n, v->len / (Py_ssize_t)sizeof(double));
            release_all(views, i + 1);
            return -1;
        }
        if (spec[i].kind == ARG_IN) {
            x = (const double *)v->buf;
            for (k = 0; k < spec[i].n; ++k) {
                if (!isfinite(x[k])) {
                    PyObject *val = PyFloat_FromDouble(x[k]);
                    PyErr_Format(PyExc_ValueError, "%s(): %s[%zd] is not finite (%R)", fname,
                                 spec[i].name, k, val);
                    Py_XDECREF(val);
                    release_all(views, i + 1);
                    return -1;
                }
            }
        }
    }
    return 0;
}

/* *x = float(obj), which must be finite; on failure set TypeError / ValueError, return -1. */
static inline int parse_finite(const char *fname, const char *name, PyObject *obj, double *x)
{
    *x = PyFloat_AsDouble(obj);
    if (*x == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s(): %s must be a float, got %.100s", fname, name,
                     Py_TYPE(obj)->tp_name);
        return -1;
    }
    if (!isfinite(*x)) {
        PyErr_Format(PyExc_ValueError, "%s(): %s is not finite (%R)", fname, name, obj);
        return -1;
    }
    return 0;
}

#define P(i) ((const double *)views[i].buf)
#define W(i) ((double *)views[i].buf)
#define NSPEC(s) ((int)(sizeof(s) / sizeof((s)[0])))

/* The bindings of _c7hot.c, in _c7module.c's method table. */
PyObject *py_clik_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_hermite_eval(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_path_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_features(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_task_reference(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
extern const char clik_run_doc[], hermite_eval_doc[], path_sample_doc[], features_doc[],
    task_reference_doc[];
int add_ref_constants(PyObject *m);
/* The bindings of _c7mode.c, and its constants (added at module init). */
PyObject *py_mode_begin(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_mode_tick(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_mode_end(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_mode_ideal_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *py_mode_ideal_step_many(PyObject *self, PyObject *const *args, Py_ssize_t nargs);
extern const char mode_begin_doc[], mode_tick_doc[], mode_end_doc[], mode_ideal_step_doc[],
    mode_ideal_step_many_doc[];
int add_mode_constants(PyObject *m);

#endif /* C7ARGS_H */
