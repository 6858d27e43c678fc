/*
 * _c7mode.c - the bindings of cobot7_env._c7 for the control modes' per-tick work (c7mode.c,
 * envs/modes.py and envs/arm.py): mode_begin, mode_tick, mode_end, and mode_ideal_step (an
 * ideal-plant env step in one call). Conventions and errors as in _c7module.c; a tick that C does
 * not complete is not an error here: mode_tick returns False and mode_ideal_step the ticks done,
 * and the caller runs that tick the Python way (which raises or ends the step as it always did).
 */
#include "_c7args.h"
#include "c7mode.h"

static const argspec SPEC_CFG_ST[] = {{"cfg", C7_MODE_NCFG, ARG_PARAMS}, {"st", C7_MODE_NST, ARG_OUT}};

/* cfg's kind and tick count, checked (the rest is packed by envs/modes.py). */
static int check_cfg(const char *fname, const double *cfg, int *kind, long *n_ticks)
{
    const double kd = cfg[C7_MODE_KIND], nt = cfg[C7_MODE_NTICKS];
    int j;
    if (!(kd == C7_MODE_TORQUE || kd == C7_MODE_RESIDUAL || kd == C7_MODE_TASK)) {
        PyObject *got = PyFloat_FromDouble(kd);
        PyErr_Format(PyExc_ValueError, "%s(): cfg[%d] (the mode) must be 0 (torque), 1 (residual) or 2 "
                     "(task), got %R", fname, C7_MODE_KIND, got);
        Py_XDECREF(got);
        return -1;
    }
    if (!(nt >= 1.0 && nt <= 1e9 && nt == floor(nt)) || !(cfg[C7_MODE_DT] > 0.0 && isfinite(cfg[C7_MODE_DT]))) {
        PyErr_Format(PyExc_ValueError, "%s(): cfg's ticks per step (cfg[%d]) must be a whole number >= 1 "
                     "and its tick (cfg[%d]) finite and > 0", fname, C7_MODE_NTICKS, C7_MODE_DT);
        return -1;
    }
    for (j = 0; j < C7_NJ; ++j) {
        if (!(cfg[C7_MODE_TAU_MAX + j] > 0.0 && isfinite(cfg[C7_MODE_TAU_MAX + j]))) {
            PyErr_Format(PyExc_ValueError, "%s(): cfg's tau_max (cfg[%d:%d]) must be finite and > 0",
                         fname, C7_MODE_TAU_MAX, C7_MODE_TAU_MAX + C7_NJ);
            return -1;
        }
    }
    *kind = (int)kd;
    *n_ticks = (long)nt;
    return 0;
}

/* An optional float64 buffer of n values (None: *v->buf = NULL); -1 with an exception. */
static int optional(const char *fname, const char *name, PyObject *obj, Py_ssize_t n, Py_buffer *v)
{
    argspec spec = {name, n, ARG_IN};
    if (obj == Py_None) {
        v->buf = NULL;
        v->obj = NULL;
        return 0;
    }
    return acquire(fname, &obj, 1, &spec, 1, v);
}

/* ref: None or (q, qd, qdd), three buffers of (n + 1) x 7 float64 each (Reference's rows). */
static int reference(const char *fname, PyObject *obj, int kind, Py_buffer *views, c7_mode_ref *ref)
{
    argspec spec[3] = {{"ref[0] (q)", 0, ARG_PARAMS}, {"ref[1] (qd)", 0, ARG_PARAMS}, {"ref[2] (qdd)", 0, ARG_PARAMS}};
    Py_buffer probe;
    Py_ssize_t len;
    memset(ref, 0, sizeof *ref);
    if (obj == Py_None) {
        if (kind == C7_MODE_RESIDUAL) {
            PyErr_Format(PyExc_ValueError, "%s(): ref must be the joint reference (q, qd, qdd) in the "
                         "residual mode, got None", fname);
            return -1;
        }
        views[0].obj = views[1].obj = views[2].obj = NULL;
        return 0;
    }
    if (!PyTuple_Check(obj) || PyTuple_GET_SIZE(obj) != 3) {
        PyErr_Format(PyExc_TypeError, "%s(): ref must be None or a tuple (q, qd, qdd) of float64 "
                     "buffers, got %.100s", fname, Py_TYPE(obj)->tp_name);
        return -1;
    }
    if (PyObject_GetBuffer(PyTuple_GET_ITEM(obj, 0), &probe, PyBUF_SIMPLE) < 0) {
        PyErr_Clear();
        len = -1;
    } else {
        len = probe.len / (Py_ssize_t)sizeof(double);
        PyBuffer_Release(&probe);
    }
    if (len < C7_NJ || len % C7_NJ) {
        PyErr_Format(PyExc_ValueError, "%s(): ref[0] (q) must hold (n + 1) x 7 float64 values, n >= 0, "
                     "got %zd values", fname, len);
        return -1;
    }
    spec[0].n = spec[1].n = spec[2].n = len;
    if (acquire(fname, &PyTuple_GET_ITEM(obj, 0), 3, spec, 3, views) < 0) {
        return -1;
    }
    ref->q = P(0), ref->qd = P(1), ref->qdd = P(2);
    ref->n = (long)(len / C7_NJ) - 1;
    return 0;
}

static void release_opt(Py_buffer *views, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (views[i].obj) {
            PyBuffer_Release(&views[i]);
        }
    }
}

const char mode_begin_doc[] = "mode_begin(cfg, st, a) -> None\n\nControlMode.begin(a) on the state st (c7_mode_begin): a (6 in task mode, else 7) finite.";
PyObject *py_mode_begin(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    argspec spec[] = {SPEC_CFG_ST[0], SPEC_CFG_ST[1], {"a", C7_NJ, ARG_IN}};
    Py_buffer views[3];
    int kind;
    long n_ticks;
    (void)self;
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "mode_begin() takes exactly 3 arguments (%zd given)", nargs);
        return NULL;
    }
    if (acquire("mode_begin", args, 2, spec, 2, views) < 0) {
        return NULL;
    }
    if (check_cfg("mode_begin", P(0), &kind, &n_ticks) < 0) {
        release_all(views, 2);
        return NULL;
    }
    spec[2].n = kind == C7_MODE_TASK ? 6 : C7_NJ;
    if (acquire("mode_begin", args + 2, 1, spec + 2, 1, views + 2) < 0) {
        release_all(views, 2);
        return NULL;
    }
    c7_mode_begin(P(0), W(1), P(2));
    release_all(views, 3);
    Py_RETURN_NONE;
}

const char mode_end_doc[] = "mode_end(cfg, st) -> None\n\nControlMode.end() on the state st (c7_mode_end).";
PyObject *py_mode_end(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer views[2];
    (void)self;
    if (acquire("mode_end", args, nargs, SPEC_CFG_ST, 2, views) < 0) {
        return NULL;
    }
    c7_mode_end(P(0), W(1));
    release_all(views, 2);
    Py_RETURN_NONE;
}

/* The ticks argument: an int in [0, hi]. */
static int parse_tick(const char *fname, const char *name, PyObject *obj, long hi, long *x)
{
    *x = PyLong_AsLong(obj);
    if (*x == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (*x < 0 || *x > hi) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be in [0, %ld], got %ld", fname, name, hi, *x);
        return -1;
    }
    return 0;
}

const char mode_tick_doc[] = "mode_tick(cfg, st, ref, tick, k, q, qd, noise, u) -> bool\n\n"
    "Tick k of the step (reference tick `tick`) from (q, qd) (c7_mode_tick): the mode's torque + noise[k]\n"
    "(noise: n_ticks x 7, or None), saturated, into u (7); st's saturation and effort accumulate.\n"
    "ref: the joint reference (q, qd, qdd) rows, or None outside the residual mode. False: the tick\n"
    "was not done (a non-finite number, or the controller's or CLIK's error) and st is unchanged.";
PyObject *py_mode_tick(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec io[] = {{"q", C7_NJ, ARG_PARAMS}, {"qd", C7_NJ, ARG_PARAMS}};
    static const argspec out[] = {{"u", C7_NJ, ARG_OUT}};
    Py_buffer views[2], rv[3], qv[2], nv, uv;
    c7_mode_ref ref;
    long tick, k, n_ticks;
    int kind, rc;
    (void)self;
    if (nargs != 9) {
        PyErr_Format(PyExc_TypeError, "mode_tick() takes exactly 9 arguments (%zd given)", nargs);
        return NULL;
    }
    if (acquire("mode_tick", args, 2, SPEC_CFG_ST, 2, views) < 0) {
        return NULL;
    }
    if (check_cfg("mode_tick", P(0), &kind, &n_ticks) < 0 ||
        parse_tick("mode_tick", "tick", args[3], 2147483647L, &tick) < 0 ||
        parse_tick("mode_tick", "k", args[4], n_ticks - 1, &k) < 0) {
        release_all(views, 2);
        return NULL;
    }
    if (reference("mode_tick", args[2], kind, rv, &ref) < 0) {
        release_all(views, 2);
        return NULL;
    }
    if (acquire("mode_tick", args + 5, 2, io, 2, qv) < 0) {
        release_opt(rv, 3), release_all(views, 2);
        return NULL;
    }
    if (optional("mode_tick", "noise", args[7], C7_NJ * (Py_ssize_t)n_ticks, &nv) < 0) {
        release_all(qv, 2), release_opt(rv, 3), release_all(views, 2);
        return NULL;
    }
    if (acquire("mode_tick", args + 8, 1, out, 1, &uv) < 0) {
        release_opt(&nv, 1), release_all(qv, 2), release_opt(rv, 3), release_all(views, 2);
        return NULL;
    }
    rc = c7_mode_tick(P(0), W(1), &ref, tick, k, (const double *)qv[0].buf, (const double *)qv[1].buf,
                      nv.buf ? (const double *)nv.buf + C7_NJ * k : NULL, (double *)uv.buf);
    PyBuffer_Release(&uv), release_opt(&nv, 1), release_all(qv, 2), release_opt(rv, 3), release_all(views, 2);
    return PyBool_FromLong(rc == C7_OK);
}

const char mode_ideal_step_doc[] = "mode_ideal_step(cfg, st, ref, tick, k0, noise, params, bounds, qd_limit, stops, q, qd) -> (done, contacts)\n\n"
    "Ticks k0..n_ticks-1 of an ideal-plant env step from reference tick `tick` (c7_mode_ideal_step): each\n"
    "mode_tick, then ideal_run's tick (params, bounds, qd_limit, stops) on q, qd in place. done < n_ticks:\n"
    "tick done was not done (st, q, qd are its start); contacts: the stops' of the last tick done.";
PyObject *py_mode_ideal_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec plant[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"bounds", 2 * C7_NJ, ARG_PARAMS},
                                    {"qd_limit", C7_NJ, ARG_PARAMS}};
    static const argspec state[] = {{"q", C7_NJ, ARG_OUT}, {"qd", C7_NJ, ARG_OUT}};
    Py_buffer views[2], rv[3], pv[3], sv[2], nv;
    c7_mode_ref ref;
    long tick, k0, n_ticks, done = 0;
    int kind, stops, contacts = 0;
    (void)self;
    if (nargs != 12) {
        PyErr_Format(PyExc_TypeError, "mode_ideal_step() takes exactly 12 arguments (%zd given)", nargs);
        return NULL;
    }
    if (acquire("mode_ideal_step", args, 2, SPEC_CFG_ST, 2, views) < 0) {
        return NULL;
    }
    if (check_cfg("mode_ideal_step", P(0), &kind, &n_ticks) < 0 ||
        parse_tick("mode_ideal_step", "tick", args[3], 2147483647L, &tick) < 0 ||
        parse_tick("mode_ideal_step", "k0", args[4], n_ticks, &k0) < 0 ||
        (stops = PyObject_IsTrue(args[9])) < 0) {
        release_all(views, 2);
        return NULL;
    }
    if (reference("mode_ideal_step", args[2], kind, rv, &ref) < 0) {
        release_all(views, 2);
        return NULL;
    }
    if (optional("mode_ideal_step", "noise", args[5], C7_NJ * (Py_ssize_t)n_ticks, &nv) < 0) {
        release_opt(rv, 3), release_all(views, 2);
        return NULL;
    }
    if (acquire("mode_ideal_step", args + 6, 3, plant, 3, pv) < 0) {
        release_opt(&nv, 1), release_opt(rv, 3), release_all(views, 2);
        return NULL;
    }
    if (acquire("mode_ideal_step", args + 10, 2, state, 2, sv) < 0) {
        release_all(pv, 3), release_opt(&nv, 1), release_opt(rv, 3), release_all(views, 2);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS /* plain C on the acquired buffers: other threads may run meanwhile */
    c7_mode_ideal_step(P(0), W(1), &ref, tick, k0, n_ticks, (const double *)nv.buf,
                       (const double *)pv[0].buf, (const double *)pv[1].buf, (const double *)pv[2].buf,
                       stops, (double *)sv[0].buf, (double *)sv[1].buf, &done, &contacts);
    Py_END_ALLOW_THREADS
    release_all(sv, 2), release_all(pv, 3), release_opt(&nv, 1), release_opt(rv, 3), release_all(views, 2);
    return Py_BuildValue("(li)", done, contacts);
}

int add_mode_constants(PyObject *m)
{
    return (PyModule_AddIntConstant(m, "MODE_NCFG", C7_MODE_NCFG) < 0 ||
            PyModule_AddIntConstant(m, "MODE_TORQUE", C7_MODE_TORQUE) < 0 ||
            PyModule_AddIntConstant(m, "MODE_RESIDUAL", C7_MODE_RESIDUAL) < 0 ||
            PyModule_AddIntConstant(m, "MODE_TASK", C7_MODE_TASK) < 0 ||
            PyModule_AddIntConstant(m, "MODE_NST", C7_MODE_NST) < 0 ||
            PyModule_AddIntConstant(m, "MODE_KIND", C7_MODE_KIND) < 0 ||
            PyModule_AddIntConstant(m, "MODE_DT", C7_MODE_DT) < 0 ||
            PyModule_AddIntConstant(m, "MODE_NTICKS", C7_MODE_NTICKS) < 0 ||
            PyModule_AddIntConstant(m, "MODE_PITCH", C7_MODE_PITCH) < 0 ||
            PyModule_AddIntConstant(m, "MODE_KP", C7_MODE_KP) < 0 ||
            PyModule_AddIntConstant(m, "MODE_KD", C7_MODE_KD) < 0 ||
            PyModule_AddIntConstant(m, "MODE_TAU_MAX", C7_MODE_TAU_MAX) < 0 ||
            PyModule_AddIntConstant(m, "MODE_SCALE", C7_MODE_SCALE) < 0 ||
            PyModule_AddIntConstant(m, "MODE_BOX", C7_MODE_BOX) < 0 ||
            PyModule_AddIntConstant(m, "MODE_PARAMS", C7_MODE_PARAMS) < 0 ||
            PyModule_AddIntConstant(m, "MODE_OPTS", C7_MODE_OPTS) < 0 ||
            PyModule_AddIntConstant(m, "MODE_Q_R", C7_MODE_Q_R) < 0 ||
            PyModule_AddIntConstant(m, "MODE_QD_R", C7_MODE_QD_R) < 0 ||
            PyModule_AddIntConstant(m, "MODE_ETA_C", C7_MODE_ETA_C) < 0 ||
            PyModule_AddIntConstant(m, "MODE_V_PREV", C7_MODE_V_PREV) < 0 ||
            PyModule_AddIntConstant(m, "MODE_V_NEW", C7_MODE_V_NEW) < 0 ||
            PyModule_AddIntConstant(m, "MODE_DV", C7_MODE_DV) < 0 ||
            PyModule_AddIntConstant(m, "MODE_ACTION", C7_MODE_ACTION) < 0 ||
            PyModule_AddIntConstant(m, "MODE_SAT", C7_MODE_SAT) < 0 ||
            PyModule_AddIntConstant(m, "MODE_EFFORT", C7_MODE_EFFORT) < 0) ? -1 : 0;
}
