/*
 * _c7mode.c - the bindings of cobot7_env._c7 for the control modes' per-tick work (c7mode.c,
 * envs/modes.py and envs/arm.py): mode_begin, mode_tick, mode_end, mode_ideal_step (an
 * ideal-plant env step in one call) and mode_ideal_step_many (many arms' steps in one call, over
 * c7pool.c's threads: envs/vector.py). Conventions and errors as in _c7module.c; a tick that C does
 * not complete is not an error here: mode_tick returns False and mode_ideal_step the ticks done,
 * and the caller runs that tick the Python way (which raises or ends the step as it always did).
 */
#include "_c7args.h"
#include "c7mode.h"
#include "c7pool.h"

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
/* One ideal-plant env step's arguments, acquired (mode_ideal_step and mode_ideal_step_many). */
typedef struct {
    Py_buffer views[2], rv[3], pv[3], sv[2], nv;
    c7_mode_ref ref;
    long tick, k0, n_ticks, done;
    int stops, contacts;
} ideal_job;

/* Parse and acquire the 12 arguments of mode_ideal_step into job; -1 with an exception and
 * nothing held. */
static int job_acquire(const char *fname, PyObject *const *args, ideal_job *job)
{
    static const argspec plant[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"bounds", 2 * C7_NJ, ARG_PARAMS},
                                    {"qd_limit", C7_NJ, ARG_PARAMS}};
    static const argspec state[] = {{"q", C7_NJ, ARG_OUT}, {"qd", C7_NJ, ARG_OUT}};
    Py_buffer *views = job->views;
    int kind;
    job->done = 0, job->contacts = 0;
    if (acquire(fname, args, 2, SPEC_CFG_ST, 2, views) < 0) {
        return -1;
    }
    if (check_cfg(fname, P(0), &kind, &job->n_ticks) < 0 ||
        parse_tick(fname, "tick", args[3], 2147483647L, &job->tick) < 0 ||
        parse_tick(fname, "k0", args[4], job->n_ticks, &job->k0) < 0 ||
        (job->stops = PyObject_IsTrue(args[9])) < 0) {
        release_all(views, 2);
        return -1;
    }
    if (reference(fname, args[2], kind, job->rv, &job->ref) < 0) {
        release_all(views, 2);
        return -1;
    }
    if (optional(fname, "noise", args[5], C7_NJ * (Py_ssize_t)job->n_ticks, &job->nv) < 0) {
        release_opt(job->rv, 3), release_all(views, 2);
        return -1;
    }
    if (acquire(fname, args + 6, 3, plant, 3, job->pv) < 0) {
        release_opt(&job->nv, 1), release_opt(job->rv, 3), release_all(views, 2);
        return -1;
    }
    if (acquire(fname, args + 10, 2, state, 2, job->sv) < 0) {
        release_all(job->pv, 3), release_opt(&job->nv, 1), release_opt(job->rv, 3), release_all(views, 2);
        return -1;
    }
    return 0;
}

/* The step: plain C on the acquired buffers (no interpreter call; any thread). */
static void job_run(ideal_job *job)
{
    Py_buffer *views = job->views;
    c7_mode_ideal_step(P(0), W(1), &job->ref, job->tick, job->k0, job->n_ticks, (const double *)job->nv.buf,
                       (const double *)job->pv[0].buf, (const double *)job->pv[1].buf,
                       (const double *)job->pv[2].buf, job->stops, (double *)job->sv[0].buf,
                       (double *)job->sv[1].buf, &job->done, &job->contacts);
}

static void job_release(ideal_job *job)
{
    release_all(job->sv, 2), release_all(job->pv, 3), release_opt(&job->nv, 1), release_opt(job->rv, 3);
    release_all(job->views, 2);
}

PyObject *py_mode_ideal_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    ideal_job job;
    (void)self;
    if (nargs != 12) {
        PyErr_Format(PyExc_TypeError, "mode_ideal_step() takes exactly 12 arguments (%zd given)", nargs);
        return NULL;
    }
    if (job_acquire("mode_ideal_step", args, &job) < 0) {
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS /* plain C on the acquired buffers: other threads may run meanwhile */
    job_run(&job);
    Py_END_ALLOW_THREADS
    job_release(&job);
    return Py_BuildValue("(li)", job.done, job.contacts);
}

static void run_item(void *ctx, long i)
{
    job_run((ideal_job *)ctx + i);
}

/* A written buffer (st, q, qd) of one job, for the overlap check. */
typedef struct {
    const char *lo, *hi;
    Py_ssize_t job;
} span;

static int span_cmp(const void *a, const void *b)
{
    const char *x = ((const span *)a)->lo, *y = ((const span *)b)->lo;
    return x < y ? -1 : x > y;
}

/* -1 with an exception if two jobs write overlapping memory (their threads would race). */
static int check_disjoint(const ideal_job *jobs, Py_ssize_t n)
{
    span *spans = PyMem_Malloc((size_t)(3 * n + 1) * sizeof(span));
    Py_ssize_t i, m = 0;
    if (!spans) {
        PyErr_NoMemory();
        return -1;
    }
    for (i = 0; i < n; ++i) {
        const Py_buffer *w[3] = {&jobs[i].views[1], &jobs[i].sv[0], &jobs[i].sv[1]};
        int k;
        for (k = 0; k < 3; ++k, ++m) {
            spans[m].lo = (const char *)w[k]->buf, spans[m].hi = (const char *)w[k]->buf + w[k]->len;
            spans[m].job = i;
        }
    }
    qsort(spans, (size_t)m, sizeof(span), span_cmp);
    for (i = 1; i < m; ++i) {
        if (spans[i].lo < spans[i - 1].hi && spans[i].job != spans[i - 1].job) {
            PyErr_Format(PyExc_ValueError, "mode_ideal_step_many(): jobs %zd and %zd write the same memory "
                         "(st, q or qd); expected each job its own arm's buffers",
                         spans[i - 1].job, spans[i].job);
            PyMem_Free(spans);
            return -1;
        }
    }
    PyMem_Free(spans);
    return 0;
}

const char mode_ideal_step_many_doc[] = "mode_ideal_step_many(jobs, num_threads) -> list[(done, contacts)]\n\n"
    "mode_ideal_step for each job (a tuple of its 12 arguments; the jobs writing disjoint st, q, qd)\n"
    "in one call, the interpreter lock released, over at most num_threads >= 1 threads (c7pool.c:\n"
    "serial where the build has none). The results, in the jobs' order, are mode_ideal_step's.";
PyObject *py_mode_ideal_step_many(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PyObject *seq, *out = NULL;
    ideal_job *jobs;
    Py_ssize_t n, i, held = 0;
    long n_threads;
    (void)self;
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "mode_ideal_step_many() takes exactly 2 arguments (%zd given)", nargs);
        return NULL;
    }
    n_threads = PyLong_AsLong(args[1]);
    if (n_threads == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (n_threads < 1) {
        PyErr_Format(PyExc_ValueError, "mode_ideal_step_many(): num_threads must be an int >= 1, got %ld", n_threads);
        return NULL;
    }
    if (!(seq = PySequence_Fast(args[0], "mode_ideal_step_many(): jobs must be a sequence of argument tuples"))) {
        return NULL;
    }
    n = PySequence_Fast_GET_SIZE(seq);
    if (!(jobs = PyMem_Malloc((size_t)(n + 1) * sizeof(ideal_job)))) {
        Py_DECREF(seq);
        return PyErr_NoMemory();
    }
    for (; held < n; ++held) {
        PyObject *job = PySequence_Fast_GET_ITEM(seq, held);
        if (!PyTuple_Check(job) || PyTuple_GET_SIZE(job) != 12) {
            PyErr_Format(PyExc_TypeError, "mode_ideal_step_many(): jobs[%zd] must be a tuple of "
                         "mode_ideal_step's 12 arguments, got %.100s", held, Py_TYPE(job)->tp_name);
            goto done;
        }
        if (job_acquire("mode_ideal_step_many", &PyTuple_GET_ITEM(job, 0), &jobs[held]) < 0) {
            goto done;
        }
    }
    if (check_disjoint(jobs, n) < 0) {
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    c7_parallel_for((long)n, n_threads > 256 ? 256 : (int)n_threads, run_item, jobs);
    Py_END_ALLOW_THREADS
    if (!(out = PyList_New(n))) {
        goto done;
    }
    for (i = 0; i < n; ++i) {
        PyObject *r = Py_BuildValue("(li)", jobs[i].done, jobs[i].contacts);
        if (!r) {
            Py_CLEAR(out);
            goto done;
        }
        PyList_SET_ITEM(out, i, r);
    }
done:
    for (i = 0; i < held; ++i) {
        job_release(&jobs[i]);
    }
    PyMem_Free(jobs);
    Py_DECREF(seq);
    return out;
}

int add_mode_constants(PyObject *m)
{
    return (PyModule_AddIntConstant(m, "MODE_NCFG", C7_MODE_NCFG) < 0 ||
            PyModule_AddIntConstant(m, "POOL_THREADED", c7_pool_threaded()) < 0 ||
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
