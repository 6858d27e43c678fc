/*
 * _c7module.c - CPython bindings of the cobot7 dynamics core (c7dyn.c), module cobot7_env._c7.
 *
 * Every function takes the flat parameter vector (Model.c_params(), C7_NPARAMS float64) first,
 * then its inputs, then caller-supplied output buffers, and returns the output object(s).
 * Arguments are any objects exporting a C-contiguous float64 buffer (e.g. numpy arrays of
 * dtype float64); no numpy headers are needed. Only the total number of values is checked
 * here (the Python layer in dynamics.py checks shapes). Errors:
 *   TypeError    an argument is not a C-contiguous float64 buffer, or an output is read-only;
 *   ValueError   wrong number of values, or a non-finite q, qd, qdd, tau or dt;
 *                or a count (ticks, knots, times) whose buffers could not be sized in a Py_ssize_t;
 *   NonFiniteResultError (an OverflowError, _c7.NonFiniteResultError) finite inputs overflowed:
 *                an output of the dynamics or kinematics is not finite, or (rk4_step) an RK4
 *                stage state or acceleration is not finite; the message says which (the Python
 *                layer re-raises it as errors.PhysicsOverflowError naming the input to blame);
 *   RuntimeError the mass matrix is not positive definite (forward dynamics, RK4), or the
 *                CLIK 6x6 system is not (clik_rate, clik_rk4_step);
 *   SingularOrientationError (a ValueError subclass, _c7.SingularOrientationError) the pitch of
 *                the end effector is at +-90 deg, where the Z-Y-X angles are singular (CLIK).
 * The CLIK functions (csrc/c7clik.c) also take the option vector (C7_CLIK_NOPTS float64) that
 * cobot7_env.motion.clik packs from a ClikConfig. The argument handling is _c7args.h's; the
 * bindings of the compiled hot paths (clik_run, path_sample, hermite_eval, features) are in _c7hot.c.
 */
#include "_c7args.h" /* first: it includes Python.h, which must precede the system headers */

#include <math.h>
#include <string.h>

#include "c7clik.h"
#include "c7dyn.h"
#include "c7plant.h"
#include "c7geom.h"
#include "c7task.h"

/* The tolerance's literal in messages (PyErr_Format has no %g), so it is typed only in c7geom.h. */
#define XSTR_(x) #x
#define XSTR(x) XSTR_(x)

/* _c7.SingularOrientationError and _c7.NonFiniteResultError, created at module init
 * (read-only afterwards). */
static PyObject *SingularOrientationError = NULL;
static PyObject *NonFiniteResultError = NULL;

/* Return code of this file only: an output is not finite (checked after the C7 call). */
#define RC_NONFINITE_OUT 1000

static int check_rc(const char *fname, int rc)
{
    if (rc == C7_OK) {
        return 0;
    }
    if (rc == C7_ERR_NOT_PD) {
        PyErr_Format(PyExc_RuntimeError, "%s(): the mass matrix is not positive definite "
                     "(Cholesky failed)", fname);
    } else if (rc == C7_ERR_SINGULAR_PITCH) {
        PyErr_Format(SingularOrientationError, "%s(): the end-effector pitch theta is at +-90 deg "
                     "(|cos theta| < " XSTR(C7_PITCH_SINGULARITY_TOL) "): the Z-Y-X angles are "
                     "singular there and Q(eta_2) of eq. (8) is not invertible (eq. 9)", fname);
    } else if (rc == C7_ERR_SOLVE) {
        PyErr_Format(PyExc_RuntimeError, "%s(): the CLIK matrix J W^-1 J^T (+ lambda^2 I) is not "
                     "positive definite (Cholesky failed)", fname);
    } else if (rc == RC_NONFINITE_OUT) {
        PyErr_Format(NonFiniteResultError, "%s(): the result is not finite", fname);
    } else if (rc == C7_ERR_NONFINITE) {
        PyErr_Format(PyExc_ValueError, "%s(): an RK4 stage configuration is not finite (the CLIK "
                     "rate overflowed)", fname);
    } else {
        PyErr_Format(PyExc_RuntimeError, "%s(): c7dyn error code %d", fname, rc);
    }
    return -1;
}

/* Boilerplate for a function whose last argument is its single output (spec[nspec - 1]);
 * a non-finite output is an error (RC_NONFINITE_OUT). */
#define RETURN_OUT(fname, call)                                  \
    do {                                                         \
        int rc_ = (call);                                        \
        PyObject *out_ = args[nspec - 1];                        \
        if (rc_ == C7_OK && !c7_all_finite(W(nspec - 1), spec[nspec - 1].n)) { \
            rc_ = RC_NONFINITE_OUT;                              \
        }                                                        \
        release_all(views, nspec);                               \
        if (check_rc(fname, rc_) < 0) {                          \
            return NULL;                                         \
        }                                                        \
        Py_INCREF(out_);                                         \
        return out_;                                             \
    } while (0)

static const argspec SPEC_Q[] = {
    {"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN}, {"out", 0, ARG_OUT}};

static PyObject *py_q_out(const char *fname, PyObject *const *args, Py_ssize_t nargs,
                          Py_ssize_t nout, int (*fn)(const double *, const double *, double *))
{
    argspec spec[3];
    Py_buffer views[3];
    const int nspec = 3;
    memcpy(spec, SPEC_Q, sizeof spec);
    spec[2].n = nout;
    if (acquire(fname, args, nargs, spec, nspec, views) < 0) {
        return NULL;
    }
    RETURN_OUT(fname, fn(P(0), P(1), W(2)));
}

PyDoc_STRVAR(frames_doc, "frames(params, q, out) -> out\n\nout (8x4x4): T_k^0(q), k = 0..7, eqs. (1)-(2).");
static PyObject *py_frames(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return py_q_out("frames", args, nargs, 8 * 16, c7_frames);
}

PyDoc_STRVAR(fk_doc, "fk(params, q, out) -> out\n\nout (4x4): pose of frame 7.");
static PyObject *py_fk(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return py_q_out("fk", args, nargs, 16, c7_fk);
}

PyDoc_STRVAR(jacobian_doc, "jacobian(params, q, out) -> out\n\nout (6x7): [J_T; J_R] of the frame-7 origin, eqs. (6)-(7).");
static PyObject *py_jacobian(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return py_q_out("jacobian", args, nargs, 6 * C7_NJ, c7_jacobian);
}

PyDoc_STRVAR(mass_matrix_doc, "mass_matrix(params, q, out) -> out\n\nout (7x7): M(q), eq. (21).");
static PyObject *py_mass_matrix(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return py_q_out("mass_matrix", args, nargs, C7_NJ * C7_NJ, c7_mass_matrix);
}

PyDoc_STRVAR(gravity_doc, "gravity(params, q, out) -> out\n\nout (7): g(q), eq. (22).");
static PyObject *py_gravity(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return py_q_out("gravity", args, nargs, C7_NJ, c7_gravity);
}

PyDoc_STRVAR(coriolis_doc, "coriolis(params, q, qd, out) -> out\n\nout (7x7): C(q, qd), eq. (23).");
static PyObject *py_coriolis(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}, {"out", C7_NJ * C7_NJ, ARG_OUT}};
    const int nspec = NSPEC(spec);
    Py_buffer views[NSPEC(spec)];
    (void)self;
    if (acquire("coriolis", args, nargs, spec, nspec, views) < 0) {
        return NULL;
    }
    RETURN_OUT("coriolis", c7_coriolis(P(0), P(1), P(2), W(3)));
}

PyDoc_STRVAR(rnea_doc, "rnea(params, q, qd, qdd, out) -> out\n\nout (7): tau = M qdd + C qd + g + b*qd (recursive Newton-Euler).");
static PyObject *py_rnea(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}, {"qdd", C7_NJ, ARG_IN},
                                   {"out", C7_NJ, ARG_OUT}};
    const int nspec = NSPEC(spec);
    Py_buffer views[NSPEC(spec)];
    (void)self;
    if (acquire("rnea", args, nargs, spec, nspec, views) < 0) {
        return NULL;
    }
    RETURN_OUT("rnea", c7_rnea(P(0), P(1), P(2), P(3), W(4)));
}

PyDoc_STRVAR(forward_dynamics_doc, "forward_dynamics(params, q, qd, tau, out) -> out\n\nout (7): qdd = M^-1 (tau - C qd - g - b*qd). RuntimeError if M is not positive definite.");
static PyObject *py_forward_dynamics(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}, {"tau", C7_NJ, ARG_IN},
                                   {"out", C7_NJ, ARG_OUT}};
    const int nspec = NSPEC(spec);
    Py_buffer views[NSPEC(spec)];
    (void)self;
    if (acquire("forward_dynamics", args, nargs, spec, nspec, views) < 0) {
        return NULL;
    }
    RETURN_OUT("forward_dynamics", c7_forward_dynamics(P(0), P(1), P(2), P(3), W(4)));
}

/* Raise NonFiniteResultError for C7_ERR_OVERFLOW of c7_rk4_step_checked at *where. */
static PyObject *rk4_overflow(int where)
{
    if (where == C7_RK4_UPDATE) {
        PyErr_SetString(NonFiniteResultError, "rk4_step(): the final update q + dt/6 (qd + 2 v2 + "
                        "2 v3 + v4), qd + dt/6 (k1 + 2 k2 + 2 k3 + k4) is not finite");
    } else if (where > 10) {
        PyErr_Format(NonFiniteResultError, "rk4_step(): the state (q, qd) entering RK4 stage %d "
                     "of 4 is not finite", where - 10);
    } else {
        PyErr_Format(NonFiniteResultError, "rk4_step(): the acceleration k%d of RK4 stage %d of "
                     "4 is not finite", where, where);
    }
    return NULL;
}

PyDoc_STRVAR(rk4_step_doc, "rk4_step(params, q, qd, tau, dt, q_out, qd_out) -> (q_out, qd_out)\n\nOne RK4 step of the forward dynamics with constant tau; outputs may be q and qd.");
static PyObject *py_rk4_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}, {"tau", C7_NJ, ARG_IN}};
    static const argspec ospec[] = {{"q_out", C7_NJ, ARG_OUT}, {"qd_out", C7_NJ, ARG_OUT}};
    Py_buffer views[6];
    double dt;
    int rc, where = 0;
    (void)self;
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "rk4_step() takes exactly 7 arguments (%zd given)", nargs);
        return NULL;
    }
    if (parse_finite("rk4_step", "dt", args[4], &dt) < 0) {
        return NULL;
    }
    if (acquire("rk4_step", args, 4, spec, 4, views) < 0) {
        return NULL;
    }
    if (acquire("rk4_step", args + 5, 2, ospec, 2, views + 4) < 0) {
        release_all(views, 4);
        return NULL;
    }
    rc = c7_rk4_step_checked(P(0), P(1), P(2), P(3), dt, W(4), W(5), &where);
    release_all(views, 6);
    if (rc == C7_ERR_OVERFLOW) {
        return rk4_overflow(where);
    }
    if (check_rc("rk4_step", rc) < 0) {
        return NULL;
    }
    return PyTuple_Pack(2, args[5], args[6]);
}

PyDoc_STRVAR(kinetic_energy_doc, "kinetic_energy(params, q, qd) -> float\n\n1/2 qd^T M(q) qd, J.");
static PyObject *py_kinetic_energy(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}};
    Py_buffer views[3];
    double T = 0.0;
    int rc;
    (void)self;
    if (acquire("kinetic_energy", args, nargs, spec, 3, views) < 0) {
        return NULL;
    }
    rc = c7_kinetic_energy(P(0), P(1), P(2), &T);
    release_all(views, 3);
    if (rc == C7_OK && !isfinite(T)) {
        rc = RC_NONFINITE_OUT;
    }
    if (check_rc("kinetic_energy", rc) < 0) {
        return NULL;
    }
    return PyFloat_FromDouble(T);
}

PyDoc_STRVAR(potential_energy_doc, "potential_energy(params, q) -> float\n\n-sum_i m_i g0 . p_ci, J (zero at the base origin).");
static PyObject *py_potential_energy(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN}};
    Py_buffer views[2];
    double V = 0.0;
    int rc;
    (void)self;
    if (acquire("potential_energy", args, nargs, spec, 2, views) < 0) {
        return NULL;
    }
    rc = c7_potential_energy(P(0), P(1), &V);
    release_all(views, 2);
    if (rc == C7_OK && !isfinite(V)) {
        rc = RC_NONFINITE_OUT;
    }
    if (check_rc("potential_energy", rc) < 0) {
        return NULL;
    }
    return PyFloat_FromDouble(V);
}

/* eta_d / eta_d_dot are references, passed through unchecked (NaN propagates to qdot, as in
 * clik.clik_rate_ref); opts is packed by motion/clik.py. */
PyDoc_STRVAR(clik_rate_doc, "clik_rate(params, opts, q, eta_d, eta_d_dot, qdot_out) -> lam2\n\nqdot_out (7): the CLIK rate of eq. (19) (csrc/c7clik.h); returns the DLS damping lambda^2 used.\nSingularOrientationError (ValueError) at pitch +-90 deg.");
static PyObject *py_clik_rate(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS},
                                   {"opts", C7_CLIK_NOPTS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"eta_d", 6, ARG_PARAMS}, {"eta_d_dot", 6, ARG_PARAMS},
                                   {"qdot_out", C7_NJ, ARG_OUT}};
    const int nspec = NSPEC(spec);
    Py_buffer views[NSPEC(spec)];
    double lam2 = 0.0;
    int rc;
    (void)self;
    if (acquire("clik_rate", args, nargs, spec, nspec, views) < 0) {
        return NULL;
    }
    rc = c7_clik_rate(P(0), P(2), P(3), P(4), P(1), W(5), &lam2);
    release_all(views, nspec);
    if (check_rc("clik_rate", rc) < 0) {
        return NULL;
    }
    return PyFloat_FromDouble(lam2);
}

PyDoc_STRVAR(clik_rk4_step_doc, "clik_rk4_step(params, opts, q, eta_d, eta_d_dot, dt, q_out, qdot_out) -> lam2\n\nOne RK4 step of eq. (19); eta_d, eta_d_dot (3x6) are the reference at t, t + dt/2, t + dt.\nq_out (7): q(t + dt) (may be q); qdot_out (7) and the returned lambda^2: the rate at the start.");
static PyObject *py_clik_rk4_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS},
                                   {"opts", C7_CLIK_NOPTS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"eta_d", 18, ARG_PARAMS}, {"eta_d_dot", 18, ARG_PARAMS}};
    static const argspec ospec[] = {{"q_out", C7_NJ, ARG_OUT}, {"qdot_out", C7_NJ, ARG_OUT}};
    Py_buffer views[7];
    double dt, lam2 = 0.0;
    int rc;
    (void)self;
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "clik_rk4_step() takes exactly 8 arguments (%zd given)",
                     nargs);
        return NULL;
    }
    if (parse_finite("clik_rk4_step", "dt", args[5], &dt) < 0) {
        return NULL;
    }
    if (acquire("clik_rk4_step", args, 5, spec, 5, views) < 0) {
        return NULL;
    }
    if (acquire("clik_rk4_step", args + 6, 2, ospec, 2, views + 5) < 0) {
        release_all(views, 5);
        return NULL;
    }
    rc = c7_clik_rk4_step(P(0), P(2), P(3), P(4), P(1), dt, W(5), W(6), &lam2);
    release_all(views, 7);
    if (check_rc("clik_rk4_step", rc) < 0) {
        return NULL;
    }
    return PyFloat_FromDouble(lam2);
}

/* The shared formulas of c7geom.h and c7_merge_payload, exposed so that tests/model/test_core.py
 * can compare every C copy with its Python home (the extension itself does not need them). */
PyDoc_STRVAR(rpy_from_rotation_doc, "rpy_from_rotation(R, out) -> singular\n\nout (3): eta_2 = [psi, theta, phi] of the rotation R (3x3, row-major) (csrc/c7geom.h);\nreturns True at the singular pitch, where phi = 0 (kinematics.rpy_from_rotation(strict=False)).");
static PyObject *py_rpy_from_rotation(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"R", 9, ARG_IN}, {"out", 3, ARG_OUT}};
    Py_buffer views[2];
    int singular;
    (void)self;
    if (acquire("rpy_from_rotation", args, nargs, spec, 2, views) < 0) {
        return NULL;
    }
    singular = c7_rpy_from_rotation(P(0), 3, W(1));
    release_all(views, 2);
    return PyBool_FromLong(singular);
}

PyDoc_STRVAR(wrap_angle_doc, "wrap_angle(x) -> float\n\nx wrapped to (-pi, pi] (csrc/c7geom.h; kinematics.wrap_angle).");
static PyObject *py_wrap_angle(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double x;
    (void)self;
    if (nargs != 1) {
        PyErr_Format(PyExc_TypeError, "wrap_angle() takes exactly 1 argument (%zd given)", nargs);
        return NULL;
    }
    x = PyFloat_AsDouble(args[0]);  /* non-finite x is allowed: NaN propagates, as in numpy */
    if (x == -1.0 && PyErr_Occurred()) {
        return NULL;
    }
    return PyFloat_FromDouble(c7_wrap_angle(x));
}

PyDoc_STRVAR(merge_payload_doc, "merge_payload(params, payload_mass, payload_offset, out) -> out\n\nout (C7_NPARAMS): params with a point mass payload_mass (kg) at payload_offset (3, m, frame 7)\nmerged into link 7 (c7_merge_payload; Model.body_inertials). out may be params.");
static PyObject *py_merge_payload(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}};
    static const argspec ospec[] = {{"payload_offset", 3, ARG_IN},
                                    {"out", C7_NPARAMS, ARG_OUT}};
    Py_buffer views[3];
    double mass;
    int rc;
    (void)self;
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "merge_payload() takes exactly 4 arguments (%zd given)",
                     nargs);
        return NULL;
    }
    if (parse_finite("merge_payload", "payload_mass", args[1], &mass) < 0) {
        return NULL;
    }
    if (acquire("merge_payload", args, 1, spec, 1, views) < 0) {
        return NULL;
    }
    if (acquire("merge_payload", args + 2, 2, ospec, 2, views + 1) < 0) {
        release_all(views, 1);
        return NULL;
    }
    memmove(W(2), P(0), C7_NPARAMS * sizeof(double));
    rc = c7_merge_payload(W(2), mass, P(1));
    release_all(views, 3);
    if (check_rc("merge_payload", rc) < 0) {
        return NULL;
    }
    Py_INCREF(args[3]);
    return args[3];
}

/* --- plants (c7plant.c) --------------------------------------------------------------- */
static const argspec SPEC_IDEAL[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"bounds", 2 * C7_NJ, ARG_PARAMS},
                                     {"qd_limit", C7_NJ, ARG_PARAMS}, {"tau", C7_NJ, ARG_IN},
                                     {"q", C7_NJ, ARG_OUT}, {"qd", C7_NJ, ARG_OUT}};
PyDoc_STRVAR(ideal_run_doc, "ideal_run(params, bounds, qd_limit, tau, q, qd, dt, n, stops) -> (done, contacts)\n\n"
             "n RK4 ticks (each then the limit stops if stops, then its speeds clipped to qd_limit) on\n"
             "q, qd in place; done < n: tick done overflowed.");
static PyObject *py_ideal_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer views[6];
    double dt;
    long n, done = 0;
    int stops, contacts = 0, rc;
    if (nargs != 9) {
        PyErr_Format(PyExc_TypeError, "ideal_run() takes exactly 9 arguments (%zd given)", nargs);
        return NULL;
    }
    if (parse_finite("ideal_run", "dt", args[6], &dt) < 0 || ((n = PyLong_AsLong(args[7])) == -1 &&
        PyErr_Occurred()) || (stops = PyObject_IsTrue(args[8])) < 0 || acquire("ideal_run", args, 6,
        SPEC_IDEAL, 6, views) < 0) {
        return NULL;
    }
    rc = c7_ideal_run(P(0), P(1), P(2), stops, P(3), dt, n, W(4), W(5), &done, &contacts);
    release_all(views, 6);
    if (rc != C7_OK && rc != C7_ERR_OVERFLOW && check_rc("ideal_run", rc) < 0) {
        return NULL;
    }
    return Py_BuildValue("(li)", done, contacts);
}
PyDoc_STRVAR(damping_torque_doc, "damping_torque(params, q, qd, tau, b, h, out) -> out\n\n"
             "The torque to add to tau so that a semi-implicit Euler step of h (v += h M^-1 (tau - c),\n"
             "c = C(q, qd) qd + g(q) of params without their damping) ends at the exact velocity of\n"
             "M qdd = tau - c - diag(b) qd with M and c frozen over h (c7_damp_flow):\n"
             "out = M (v+ - qd) / h + c - tau.");
static PyObject *py_damping_torque(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"q", C7_NJ, ARG_IN},
                                   {"qd", C7_NJ, ARG_IN}, {"tau", C7_NJ, ARG_IN}, {"b", C7_NJ, ARG_IN}};
    static const argspec out[] = {{"out", C7_NJ, ARG_OUT}};
    static const double zero[C7_NJ] = {0.0};
    Py_buffer views[6];
    double h, M[C7_NJ * C7_NJ], v[C7_NJ], c[C7_NJ] = {0.0}, f[C7_NJ], p0[C7_NPARAMS], b0[C7_NJ];
    const double *pu;
    int rc, i, k;
    (void)self;
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "damping_torque() takes exactly 7 arguments (%zd given)", nargs);
        return NULL;
    }
    if (parse_finite("damping_torque", "h", args[5], &h) < 0) {
        return NULL;
    }
    if (!(h > 0.0)) {
        PyErr_Format(PyExc_ValueError, "damping_torque(): h must be > 0, got %g", h);
        return NULL;
    }
    if (acquire("damping_torque", args, 5, spec, 5, views) < 0) {
        return NULL;
    }
    if (acquire("damping_torque", args + 6, 1, out, 1, views + 5) < 0) {
        release_all(views, 5);
        return NULL;
    }
    pu = c7_split_damping(P(0), p0, b0) ? p0 : P(0);  /* c without the params' own damping */
    rc = c7_mass_matrix(pu, P(1), M);
    if (rc == C7_OK) {
        rc = c7_rnea(pu, P(1), P(2), zero, c);
    }
    for (i = 0; i < C7_NJ; ++i) {
        f[i] = P(3)[i] - c[i];
    }
    memcpy(v, P(2), sizeof v);
    if (rc == C7_OK && (rc = c7_damp_flow(M, P(4), h, f, v)) == C7_OK) {
        for (i = 0; i < C7_NJ; ++i) {
            double t = 0.0;
            for (k = 0; k < C7_NJ; ++k) {
                t += M[C7_NJ * i + k] * (v[k] - P(2)[k]);
            }
            W(5)[i] = t / h + c[i] - P(3)[i];
        }
    }
    release_all(views, 6);
    if (check_rc("damping_torque", rc) < 0) {
        return NULL;
    }
    Py_INCREF(args[6]);
    return args[6];
}
PyDoc_STRVAR(limit_stops_doc, "limit_stops(params, bounds, q, qd) -> (changed, contacts)\n\n"
             "plants/stops.LimitStops.apply on q, qd in place (bounds: q_min, q_max).");
static PyObject *py_limit_stops(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const argspec spec[] = {{"params", C7_NPARAMS, ARG_PARAMS}, {"bounds", 2 * C7_NJ, ARG_PARAMS},
                                   {"q", C7_NJ, ARG_OUT}, {"qd", C7_NJ, ARG_OUT}};
    Py_buffer views[4];
    int changed = 0, contacts = 0, rc;
    if (acquire("limit_stops", args, nargs, spec, 4, views) < 0) {
        return NULL;
    }
    rc = c7_stops_apply(P(0), P(1), W(2), W(3), &changed, &contacts);
    release_all(views, 4);
    if (check_rc("limit_stops", rc) < 0) {
        return NULL;
    }
    return Py_BuildValue("(Oi)", changed ? Py_True : Py_False, contacts);
}

#define METHOD(name) {#name, (PyCFunction)(void (*)(void))py_##name, METH_FASTCALL, name##_doc}

static PyMethodDef c7_methods[] = {
    METHOD(frames),
    METHOD(fk),
    METHOD(jacobian),
    METHOD(mass_matrix),
    METHOD(gravity),
    METHOD(coriolis),
    METHOD(rnea),
    METHOD(forward_dynamics),
    METHOD(rk4_step),
    METHOD(kinetic_energy),
    METHOD(potential_energy),
    METHOD(clik_rate),
    METHOD(clik_rk4_step),
    METHOD(clik_run),
    METHOD(hermite_eval),
    METHOD(path_sample),
    METHOD(features),
    METHOD(task_reference),
    METHOD(rpy_from_rotation),
    METHOD(wrap_angle),
    METHOD(merge_payload),
    METHOD(ideal_run),
    METHOD(damping_torque),
    METHOD(limit_stops),
    METHOD(mode_begin),
    METHOD(mode_tick),
    METHOD(mode_end),
    METHOD(mode_ideal_step),
    METHOD(mode_ideal_step_many),
    {NULL, NULL, 0, NULL}};

PyDoc_STRVAR(module_doc,
             "cobot7 dynamics core (csrc/c7dyn.c). Functions take (params, inputs..., outputs...)\n"
             "with C-contiguous float64 buffers; see cobot7_env.model.dynamics for the checked API.");

static struct PyModuleDef c7_module = {PyModuleDef_HEAD_INIT, "_c7", module_doc, 0, c7_methods,
                                       NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__c7(void)
{
    PyObject *tol, *m = PyModule_Create(&c7_module);
    if (m == NULL) {
        return NULL;
    }
    if (SingularOrientationError == NULL) {
        SingularOrientationError = PyErr_NewExceptionWithDoc(
            "cobot7_env._c7.SingularOrientationError",
            "The end-effector pitch is at +-90 deg, where the Z-Y-X angles are singular "
            "(motion/clik.py re-raises it as cobot7_env.errors.SingularOrientationError).",
            PyExc_ValueError, NULL);
        if (SingularOrientationError == NULL) {
            Py_DECREF(m);
            return NULL;
        }
    }
    Py_INCREF(SingularOrientationError);
    if (PyModule_AddObject(m, "SingularOrientationError", SingularOrientationError) < 0) {
        Py_DECREF(SingularOrientationError);
        Py_DECREF(m);
        return NULL;
    }
    if (NonFiniteResultError == NULL) {
        NonFiniteResultError = PyErr_NewExceptionWithDoc(
            "cobot7_env._c7.NonFiniteResultError",
            "Finite inputs overflowed: a result (or an RK4 stage) is not finite "
            "(cobot7_env.model re-raises it as errors.PhysicsOverflowError).",
            PyExc_OverflowError, NULL);
        if (NonFiniteResultError == NULL) {
            Py_DECREF(m);
            return NULL;
        }
    }
    if (PyModule_AddObjectRef(m, "NonFiniteResultError", NonFiniteResultError) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    tol = PyFloat_FromDouble(C7_PITCH_SINGULARITY_TOL);
    if (tol == NULL || PyModule_AddObjectRef(m, "PITCH_SINGULARITY_TOL", tol) < 0) {
        Py_XDECREF(tol);
        Py_DECREF(m);
        return NULL;
    }
    Py_DECREF(tol);
    if (PyModule_AddIntConstant(m, "NJ", C7_NJ) < 0 ||
        PyModule_AddIntConstant(m, "NPARAMS", C7_NPARAMS) < 0 ||
        PyModule_AddIntConstant(m, "P_D", C7_P_D) < 0 ||
        PyModule_AddIntConstant(m, "P_A", C7_P_A) < 0 ||
        PyModule_AddIntConstant(m, "P_ALPHA", C7_P_ALPHA) < 0 ||
        PyModule_AddIntConstant(m, "P_MASS", C7_P_MASS) < 0 ||
        PyModule_AddIntConstant(m, "P_COM", C7_P_COM) < 0 ||
        PyModule_AddIntConstant(m, "P_INERTIA", C7_P_INERTIA) < 0 ||
        PyModule_AddIntConstant(m, "P_GRAVITY", C7_P_GRAVITY) < 0 ||
        PyModule_AddIntConstant(m, "P_DAMPING", C7_P_DAMPING) < 0 ||
        PyModule_AddIntConstant(m, "P_ARMATURE", C7_P_ARMATURE) < 0 ||
        PyModule_AddIntConstant(m, "P_COULOMB", C7_P_COULOMB) < 0 ||
        PyModule_AddIntConstant(m, "P_VEPS", C7_P_VEPS) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_NOPTS", C7_CLIK_NOPTS) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_K", C7_CLIK_K) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_ALPHA", C7_CLIK_ALPHA) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_C", C7_CLIK_C) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_QMIN", C7_CLIK_QMIN) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_QMAX", C7_CLIK_QMAX) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_NULL", C7_CLIK_NULL) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_DLS_W0", C7_CLIK_DLS_W0) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_DLS_LAM", C7_CLIK_DLS_LAM) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_HAS_W", C7_CLIK_HAS_W) < 0 ||
        PyModule_AddIntConstant(m, "CLIK_WINV", C7_CLIK_WINV) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_Q_NORM", C7_FEAT_Q_NORM) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_QD_NORM", C7_FEAT_QD_NORM) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_MARGIN", C7_FEAT_MARGIN) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_POS_ERROR", C7_FEAT_POS_ERROR) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_P", C7_FEAT_P) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_R_DIFF", C7_FEAT_R_DIFF) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_N", C7_FEAT_N) < 0 ||
        PyModule_AddIntConstant(m, "FEAT_NC", C7_FEAT_NC) < 0 || add_mode_constants(m) < 0 ||
        add_ref_constants(m) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
