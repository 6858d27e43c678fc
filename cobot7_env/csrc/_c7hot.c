/*
 * _c7hot.c - the bindings of cobot7_env._c7 for the hot paths that were Python loops over C calls
 * or many small numpy operations (issue 16 item 5): CLIK's knot loop (c7clik.c, motion/clik.py
 * _integrate_compiled), the timed path at many times (c7ctrl.c c7_path_sample, motion/trajectory.py
 * Trajectory.sample), and the tasks layer's (c7task.c, tasks/base.py, features.py): the quintic
 * Hermite evaluation of the joint reference (hermite) and the per-step numbers of features; and a
 * task's whole joint reference (c7ref.c, tasks/base.py make_reference). Each is
 * the same operations as its Python form (the same bits). Conventions and errors as in _c7module.c.
 */
#include "_c7args.h"
#include "c7clik.h"
#include "c7ctrl.h"
#include "c7ref.h"
#include "c7task.h"

/* No error is raised for a failed step: the caller runs that step alone through clik_rk4_step,
 * which raises exactly the error (and message) the stepwise loop did. */
const char clik_run_doc[] = "clik_run(params, opts, q0, eta_d, eta_d_dot, dt, n, Q, QD, lam2) -> done\n\nn clik_rk4_step steps from q0 (c7_clik_run): eta_d, eta_d_dot (n x 3 x 6) the reference per step;\nQ ((n + 1) x 7) the knots, QD ((n + 1) x 7) and lam2 (n + 1) each step's start rate and damping.\nReturns the steps completed; done < n: step done failed (its start Q[done] set).";
PyObject *py_clik_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"opts", C7_CLIK_NOPTS, ARG_PARAMS},
                      {"q0", C7_NJ, ARG_PARAMS}, {"eta_d", 0, ARG_PARAMS},
                      {"eta_d_dot", 0, ARG_PARAMS}, {"Q", 0, ARG_OUT}, {"QD", 0, ARG_OUT},
                      {"lam2", 0, ARG_OUT}};
    Py_buffer views[8];
    double dt;
    long n, done;
    (void)self;
    if (nargs != 10) {
        PyErr_Format(PyExc_TypeError, "clik_run() takes exactly 10 arguments (%zd given)", nargs);
        return NULL;
    }
    if (parse_finite("clik_run", "dt", args[5], &dt) < 0 ||
        ((n = PyLong_AsLong(args[6])) == -1 && PyErr_Occurred())) {
        return NULL;
    }
    if (n < 0) {
        PyErr_Format(PyExc_ValueError, "clik_run(): n must be >= 0, got %ld", n);
        return NULL;
    }
    if (check_count("clik_run", "n", n, 0, MAX_VALUES / 18 - 1, "n x 18 float64 values in eta_d and "
                    "eta_d_dot, (n + 1) x 7 in Q and QD") < 0) {
        return NULL;
    }
    spec[3].n = spec[4].n = 18 * (Py_ssize_t)n;
    spec[5].n = spec[6].n = C7_NJ * ((Py_ssize_t)n + 1);
    spec[7].n = (Py_ssize_t)n + 1;
    if (acquire("clik_run", args, 5, spec, 5, views) < 0) {
        return NULL;
    }
    if (acquire("clik_run", args + 7, 3, spec + 5, 3, views + 5) < 0) {
        release_all(views, 5);
        return NULL;
    }
    done = c7_clik_run(P(0), P(2), P(3), P(4), P(1), dt, n, W(5), W(6), W(7));
    release_all(views, 8);
    return PyLong_FromLong(done);
}


const char hermite_eval_doc[] = "hermite_eval(pw, coeff, index, h, val, d1, d2, m, dims, intervals) -> val\n\n"
    "tasks/base.hermite's evaluation (c7task.c c7_hermite_eval): pw (m x 6) the powers s^0..s^5 of each time,\n"
    "coeff (intervals x 6 x dims) the quintic coefficients, index (m) each time's interval (an integer\n"
    "as float64), h (m) its length; val, d1, d2 (m x dims) the value and its first two derivatives.";
PyObject *py_hermite_eval(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    argspec spec[] = {{"pw", 0, ARG_PARAMS}, {"coeff", 0, ARG_PARAMS}, {"index", 0, ARG_PARAMS},
                      {"h", 0, ARG_PARAMS}, {"val", 0, ARG_OUT}, {"d1", 0, ARG_OUT},
                      {"d2", 0, ARG_OUT}};
    Py_buffer views[7];
    long m = 0, dims = 0, intervals = 0, i;
    (void)self;
    if (nargs != 10) {
        PyErr_Format(PyExc_TypeError, "hermite_eval() takes exactly 10 arguments (%zd given)", nargs);
        return NULL;
    }
    if (((m = PyLong_AsLong(args[7])) == -1 && PyErr_Occurred()) ||
        ((dims = PyLong_AsLong(args[8])) == -1 && PyErr_Occurred()) ||
        ((intervals = PyLong_AsLong(args[9])) == -1 && PyErr_Occurred())) {
        return NULL;
    }
    if (m < 0 || dims < 1 || intervals < 1) {
        PyErr_Format(PyExc_ValueError, "hermite_eval(): expected m >= 0, dims >= 1 and intervals >= "
                     "1, got %ld, %ld, %ld", m, dims, intervals);
        return NULL;
    }
    /* m x max(6, dims) values in pw, val, d1, d2; intervals x 6 x dims in coeff */
    if (check_count("hermite_eval", "dims", dims, 1, MAX_VALUES / 6, "6 x dims float64 values in "
                    "each interval of coeff") < 0 ||
        check_count("hermite_eval", "intervals", intervals, 1, MAX_VALUES / 6 / dims, "intervals x 6 "
                    "x dims float64 values in coeff") < 0 ||
        check_count("hermite_eval", "m", m, 0, MAX_VALUES / (dims > 6 ? dims : 6), "m x 6 float64 "
                    "values in pw, m x dims in val, d1 and d2") < 0) {
        return NULL;
    }
    spec[0].n = 6 * (Py_ssize_t)m;
    spec[1].n = 6 * (Py_ssize_t)dims * intervals;
    spec[2].n = spec[3].n = m;
    spec[4].n = spec[5].n = spec[6].n = (Py_ssize_t)m * dims;
    if (acquire("hermite_eval", args, 7, spec, 7, views) < 0) {
        return NULL;
    }
    for (i = 0; i < m; ++i) { /* every index an interval's: 0, 1, ..., intervals - 1 */
        const double x = P(2)[i];
        if (!(x >= 0.0 && x < (double)intervals && x == floor(x))) {
            PyObject *val = PyFloat_FromDouble(x);
            PyErr_Format(PyExc_ValueError, "hermite_eval(): index[%ld] = %R is not an interval of "
                         "0..%ld", i, val, intervals - 1);
            Py_XDECREF(val);
            release_all(views, 7);
            return NULL;
        }
    }
    c7_hermite_eval(m, dims, P(0), P(1), P(2), P(3), W(4), W(5), W(6));
    release_all(views, 7);
    Py_INCREF(args[4]);
    return args[4];
}

/* A path c7_path_sample refuses (its build checks, a non-finite t) returns its code, not an
 * error: the caller then takes the numpy path, which raises or accepts as it always has. */
const char path_sample_doc[] = "path_sample(path, t, eta, eta_d, eta_dd, n) -> rc\n\n"
    "Trajectory.sample at the n times t (c7_path_sample): eta, eta_d, eta_dd (n x 6); path: the\n"
    "packed c7_path (Trajectory._c_path). Returns 0, or c7_path_sample's error code (outputs unset).";
PyObject *py_path_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    argspec spec[] = {{"path", C7_PATH_NPACKED, ARG_PARAMS}, {"t", 0, ARG_PARAMS},
                      {"eta", 0, ARG_OUT}, {"eta_d", 0, ARG_OUT}, {"eta_dd", 0, ARG_OUT}};
    Py_buffer views[5];
    c7_path path;
    long n, k;
    int rc = C7_OK;
    (void)self;
    if (nargs != 6) {
        PyErr_Format(PyExc_TypeError, "path_sample() takes exactly 6 arguments (%zd given)", nargs);
        return NULL;
    }
    if ((n = PyLong_AsLong(args[5])) == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (n < 0) {
        PyErr_Format(PyExc_ValueError, "path_sample(): n must be >= 0, got %ld", n);
        return NULL;
    }
    spec[1].n = n;
    spec[2].n = spec[3].n = spec[4].n = 6 * (Py_ssize_t)n;
    if (acquire("path_sample", args, 5, spec, 5, views) < 0) {
        return NULL;
    }
    c7_path_unpack(P(0), &path);
    for (k = 0; k < n && rc == C7_OK; ++k) {
        rc = c7_path_sample(&path, P(1)[k], W(2) + 6 * k, W(3) + 6 * k, W(4) + 6 * k);
    }
    release_all(views, 5);
    return PyLong_FromLong(rc);
}

/* A non-finite pose or Jacobian returns False, not an error: the caller's checked path then
 * raises the C core's NonFiniteResultError, naming fk or jacobian as it always has. */
const char features_doc[] = "features(params, consts, q, qd, eta_d, R_d, T, J, out) -> bool\n\n"
    "tasks/features.features' numbers (c7_task_features): T (4x4) and J (6x7) of q, and out\n"
    "(C7_FEAT_N: q_norm, qd_norm, margin, position error, p, R - R_d); consts: q_mid, q_max - q_min,\n"
    "qd_max, q_min, q_max. False if T or J is not finite (outputs unspecified).";
PyObject *py_features(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS},
                                   {"consts", C7_FEAT_NC, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}, {"eta_d", 6, ARG_PARAMS},
                                   {"R_d", 9, ARG_PARAMS}, {"T", 16, ARG_OUT},
                                   {"J", 6 * C7_NJ, ARG_OUT}, {"out", C7_FEAT_N, ARG_OUT}};
    Py_buffer views[9];
    int rc;
    (void)self;
    if (acquire("features", args, nargs, spec, 9, views) < 0) {
        return NULL;
    }
    rc = c7_task_features(P(0), P(1), P(2), P(3), P(4), P(5), W(6), W(7), W(8));
    release_all(views, 9);
    return PyBool_FromLong(rc == 0);
}

/* A reference c7_task_reference refuses returns its code, not an error: the caller then runs the
 * numpy pipeline, which raises the exception (and message) it always has. */
const char task_reference_doc[] = "task_reference(params, opts, ropts, path, q0, dt, q, qd, qdd, n) -> rc\n\n"
    "make_reference's joint part (c7ref.c c7_task_reference): q, qd, qdd (n x 7) at the ticks k dt of\n"
    "the packed path (Trajectory._c_path) from q0; opts: CLIK's options, ropts: the reference's\n"
    "(REF_NOPTS). Returns 0, or the code of the first failure (outputs unspecified).";
PyObject *py_task_reference(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"opts", C7_CLIK_NOPTS, ARG_PARAMS},
                      {"ropts", C7_REF_NOPTS, ARG_PARAMS}, {"path", C7_PATH_NPACKED, ARG_PARAMS},
                      {"q0", C7_NJ, ARG_IN}, {"q", 0, ARG_OUT}, {"qd", 0, ARG_OUT},
                      {"qdd", 0, ARG_OUT}};
    PyObject *bufs[8];
    Py_buffer views[8];
    c7_path path;
    double dt, step, *work;
    long n, knots;
    int rc;
    (void)self;
    if (nargs != 10) {
        PyErr_Format(PyExc_TypeError, "task_reference() takes exactly 10 arguments (%zd given)", nargs);
        return NULL;
    }
    if (parse_finite("task_reference", "dt", args[5], &dt) < 0) {
        return NULL;
    }
    if ((n = PyLong_AsLong(args[9])) == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (n < 1) {
        PyErr_Format(PyExc_ValueError, "task_reference(): n must be >= 1, got %ld", n);
        return NULL;
    }
    if (check_count("task_reference", "n", n, 1, MAX_VALUES / C7_NJ, "n x 7 float64 values in q, "
                    "qd and qdd") < 0) {
        return NULL;
    }
    spec[5].n = spec[6].n = spec[7].n = (Py_ssize_t)n * C7_NJ;
    memcpy(bufs, args, 5 * sizeof(PyObject *));
    memcpy(bufs + 5, args + 6, 3 * sizeof(PyObject *));
    if (acquire("task_reference", bufs, 8, spec, 8, views) < 0) {
        return NULL;
    }
    c7_path_unpack(P(3), &path);
    rc = c7_ref_knots(&path, P(2), &knots, &step);
    if (rc == C7_OK) {
        if (!(work = (double *)PyMem_Malloc((size_t)c7_ref_work(knots) * sizeof(double)))) {
            release_all(views, 8);
            return PyErr_NoMemory();
        }
        rc = c7_task_reference(P(0), P(1), P(2), &path, P(4), dt, n, work, W(5), W(6), W(7));
        PyMem_Free(work);
    }
    release_all(views, 8);
    return PyLong_FromLong(rc);
}

/* The reference options' offsets and the failure codes it returns, as module constants. */
int add_ref_constants(PyObject *m)
{
    return PyModule_AddIntConstant(m, "REF_NOPTS", C7_REF_NOPTS) < 0 ||
           PyModule_AddIntConstant(m, "REF_KNOT_DT", C7_REF_KNOT_DT) < 0 ||
           PyModule_AddIntConstant(m, "REF_POS_TOL", C7_REF_POS_TOL) < 0 ||
           PyModule_AddIntConstant(m, "REF_ORI_TOL", C7_REF_ORI_TOL) < 0 ||
           PyModule_AddIntConstant(m, "REF_CENTRE", C7_REF_CENTRE) < 0 ||
           PyModule_AddIntConstant(m, "REF_REACH", C7_REF_REACH) < 0 ||
           PyModule_AddIntConstant(m, "REF_PITCH_COS", C7_REF_PITCH_COS) < 0 ||
           PyModule_AddIntConstant(m, "REF_FLOOR_Z", C7_REF_FLOOR_Z) < 0 ||
           PyModule_AddIntConstant(m, "ERR_WORKSPACE", C7_ERR_WORKSPACE) < 0 ||
           PyModule_AddIntConstant(m, "ERR_TRACKING", C7_ERR_TRACKING) < 0 ||
           PyModule_AddIntConstant(m, "ERR_LIMITS", C7_ERR_LIMITS) < 0 ||
           PyModule_AddIntConstant(m, "ERR_SINGULAR_PITCH", C7_ERR_SINGULAR_PITCH) < 0 ||
           PyModule_AddIntConstant(m, "ERR_ARG", C7_ERR_ARG) < 0
               ? -1 : 0;
}
