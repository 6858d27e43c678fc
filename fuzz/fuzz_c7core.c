/*
 * fuzz_c7core.c - libFuzzer target of the C core's entry points (cobot7_env/csrc/c7*.c, the
 * functions _c7module.c exposes to Python) with arbitrary doubles.
 *
 * The first byte picks the function; the second says whether the model parameters p and the
 * CLIK options are edited ((index, double) pairs) from the defaults of the project's model file
 * (c7defaults.h, written by build.py; the reference options of c7ref.h too, with flags 16 and 32 of
 * the path case); every other argument is read from the input as doubles
 * (NaN, inf, subnormals and huge values included), 0.0 once the input is used up. Loop counts
 * (ticks, CLIK knots, IK iterations, reference samples) are capped so that one input runs in
 * milliseconds: the Python layer bounds them before they reach C.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "c7clik.h"
#include "c7ctrl.h"
#include "c7deriv.h"
#include "c7dyn.h"
#include "c7plant.h"
#include "c7ref.h"
#include "c7task.h"
#include "c7defaults.h"
#include "input.h"

#define MAX_TICKS 8
#define MAX_KNOTS 6
#define MAX_SAMPLES 64
#define MAX_IK_ITER 20

static void takeDoubles(Input *in, double *x, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        x[i] = takeDouble(in);
    }
}

/* n (index, double) edits of v[len] */
static void edit(Input *in, double *v, size_t len)
{
    const unsigned n = takeByte(in) % 16u;
    unsigned k;
    for (k = 0; k < n; ++k) {
        const size_t i = takeByte(in) % len;
        v[i] = takeDouble(in);
    }
}

static long count(Input *in, long max)
{
    return (long)(takeByte(in) % (unsigned)(max + 1));
}

static void path(Input *in, c7_path *path)
{
    path->kind = (int)(takeByte(in) % 4u);  /* 1 and 2 are valid; 0 and 3 must be refused */
    takeDoubles(in, path->a, 3);
    takeDoubles(in, path->b, 3);
    takeDoubles(in, path->centre, 3);
    path->radius = takeDouble(in);
    takeDoubles(in, path->e1, 3);
    takeDoubles(in, path->e2, 3);
    path->s0 = takeDouble(in);
    path->s1 = takeDouble(in);
    path->t_f = takeDouble(in);
    takeDoubles(in, path->eta2_start, 3);
    takeDoubles(in, path->eta2_end, 3);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const double p0[C7_NPARAMS] = C7_DEFAULT_P;
    static const double opts0[C7_CLIK_NOPTS] = C7_DEFAULT_OPTS;
    static const double bounds0[14] = C7_DEFAULT_BOUNDS;
    static const double ropts0[C7_REF_NOPTS] = C7_DEFAULT_ROPTS;
    double p[C7_NPARAMS], opts[C7_CLIK_NOPTS], bounds[14];
    double q[7], qd[7], qdd[7], tau[7], a[7], b[7], c[7], k1[7], k2[7];
    double M[49], J[42], T[8 * 16], D1[49], D2[49], D3[49], e6[18], f6[18], x;
    static double Q[(MAX_SAMPLES + 1) * 7], QD[(MAX_SAMPLES + 1) * 7], QDD[MAX_SAMPLES * 7];
    static double lam2[MAX_SAMPLES];
    Input in = {data, size};
    const uint8_t which = takeByte(&in);
    const uint8_t flags = takeByte(&in);
    int i1, i2;
    long n, done;
    c7_path pth;
    c7_kin K;
    c7_at_q at;

    memcpy(p, p0, sizeof(p));
    memcpy(opts, opts0, sizeof(opts));
    memcpy(bounds, bounds0, sizeof(bounds));
    if (flags & 1) {
        edit(&in, p, C7_NPARAMS);
    }
    if (flags & 2) {
        edit(&in, opts, C7_CLIK_NOPTS);
    }
    if (flags & 4) {
        edit(&in, bounds, 14);
    }
    takeDoubles(&in, q, 7);
    takeDoubles(&in, qd, 7);
    switch (which % 21u) {
    case 0: (void)c7_frames(p, q, T); break;
    case 1: (void)c7_fk_jacobian(p, q, T, J); (void)c7_fk(p, q, T); (void)c7_jacobian(p, q, J); break;
    case 2: (void)c7_mass_matrix(p, q, M); (void)c7_gravity(p, q, a); break;
    case 3: (void)c7_coriolis(p, q, qd, M); break;
    case 4: takeDoubles(&in, qdd, 7); (void)c7_rnea(p, q, qd, qdd, tau); break;
    case 5: takeDoubles(&in, tau, 7); (void)c7_forward_dynamics(p, q, qd, tau, qdd); break;
    case 6:
        takeDoubles(&in, tau, 7);
        x = takeDouble(&in);
        (void)c7_rk4_step(p, q, qd, tau, x, a, b);
        (void)c7_rk4_step_checked(p, q, qd, tau, x, a, b, &i1);
        if (c7_prepare(p, q, &at) == C7_OK) {
            (void)c7_rk4_step_at(p, &at, q, qd, tau, x, a, b, &i1);
        }
        break;
    case 7: x = takeDouble(&in); takeDoubles(&in, a, 3); (void)c7_merge_payload(p, x, a); break;
    case 8: (void)c7_kinetic_energy(p, q, qd, &x); (void)c7_potential_energy(p, q, &x); break;
    case 9:
        c7_kinematics(p, q, &K);
        takeDoubles(&in, qdd, 7);
        c7_rnea_pass(p, &K, qd, qdd, tau, NULL);
        break;
    case 10: takeDoubles(&in, qdd, 7); (void)c7_rnea_derivatives(p, q, qd, qdd, tau, D1, D2); break;
    case 11:
        takeDoubles(&in, tau, 7);
        (void)c7_forward_dynamics_derivatives(p, q, qd, tau, qdd, D1, D2, D3);
        break;
    case 12: (void)c7_stops_apply(p, bounds, q, qd, &i1, &i2); break;
    case 13:
        takeDoubles(&in, tau, 7);
        x = takeDouble(&in);
        takeDoubles(&in, qdd, 7);  /* the speed limits: any doubles (inf, NaN, < 0 too) */
        (void)c7_ideal_run(p, bounds, qdd, flags & 8, tau, x, count(&in, MAX_TICKS), q, qd, &done, &i1);
        break;
    case 14:
        takeDoubles(&in, e6, 6);
        takeDoubles(&in, f6, 6);
        (void)c7_clik_rate(p, q, e6, f6, opts, a, &x);
        break;
    case 15:
        takeDoubles(&in, e6, 18);
        takeDoubles(&in, f6, 18);
        (void)c7_clik_rk4_step(p, q, e6, f6, opts, takeDouble(&in), a, b, &x);
        break;
    case 16: {
        static double E[MAX_KNOTS * 18], F[MAX_KNOTS * 18];
        n = count(&in, MAX_KNOTS);
        takeDoubles(&in, E, (size_t)n * 18);
        takeDoubles(&in, F, (size_t)n * 18);
        (void)c7_clik_run(p, q, E, F, opts, takeDouble(&in), n, Q, QD, lam2);
        break;
    }
    case 17:
        path(&in, &pth);
        x = takeDouble(&in);
        (void)c7_path_sample(&pth, x, e6, f6, e6 + 6);
        if (c7_reference_length(&pth, takeDouble(&in), &n) == C7_OK && n <= MAX_SAMPLES) {
            (void)c7_reference(p, opts, &pth, q, pth.t_f / (double)(n - 1), n, Q, QD, QDD);
        }
        if (flags & 16) {  /* the task's joint reference (c7ref.c), the reference options edited */
            static double work[3 * 7 * MAX_SAMPLES];
            double ropts[C7_REF_NOPTS], step;
            long knots;
            memcpy(ropts, ropts0, sizeof(ropts));
            if (flags & 32) {
                edit(&in, ropts, C7_REF_NOPTS);
            }
            n = 1 + count(&in, MAX_SAMPLES - 1);
            x = takeDouble(&in);  /* the tick */
            if (c7_ref_knots(&pth, ropts, &knots, &step) == C7_OK && knots <= MAX_SAMPLES &&
                c7_ref_work(knots) <= 3 * 7 * MAX_SAMPLES) {
                (void)c7_task_reference(p, opts, ropts, &pth, q, x, n, work, Q, QD, QDD);
            }
        }
        break;
    case 18:
        takeDoubles(&in, a, 3);
        takeDoubles(&in, b, 3);
        x = takeDouble(&in);
        (void)c7_solve_ik(p, opts, a, b, qd, x, (int)count(&in, MAX_IK_ITER), takeDouble(&in), c);
        break;
    case 19: {
        /* the binding checks that every index is an interval's; the values are arbitrary */
        double pw[4 * 6], coeff[4 * 6 * 7], index[4], h[4], val[4 * 7], d1[4 * 7], d2[4 * 7];
        const long m = count(&in, 4), dims = 1 + count(&in, 6), intervals = 1 + count(&in, 3);
        long k;
        takeDoubles(&in, pw, (size_t)m * 6);
        takeDoubles(&in, coeff, (size_t)(6 * dims * intervals));
        takeDoubles(&in, h, (size_t)m);
        for (k = 0; k < m; ++k) {
            index[k] = (double)(takeByte(&in) % (unsigned)intervals);
        }
        c7_hermite_eval(m, dims, pw, coeff, index, h, val, d1, d2);
        break;
    }
    default: {
        double consts[C7_FEAT_NC], out[C7_FEAT_N];
        takeDoubles(&in, a, 7);     /* q_d */
        takeDoubles(&in, b, 7);     /* qd_d */
        takeDoubles(&in, c, 7);     /* qdd_d */
        takeDoubles(&in, k1, 7);    /* kp */
        takeDoubles(&in, k2, 7);    /* kd */
        takeDoubles(&in, tau, 7);   /* tau_max */
        (void)c7_computed_torque(p, q, qd, a, b, c, k1, k2, (flags & 8) ? NULL : tau, qdd, &i1);
        takeDoubles(&in, consts, C7_FEAT_NC);
        takeDoubles(&in, e6, 6);
        takeDoubles(&in, M, 9);
        (void)c7_task_features(p, consts, q, qd, e6, M, T, J, out);
        break;
    }
    }
    return 0;
}
