/*
 * c7dyn.h - rigid-body kinematics and dynamics of the cobot7 7-DOF arm.
 *
 * Plain C99, libc/libm only, no globals, reentrant: every function reads the flat parameter
 * vector p and its inputs and writes caller-allocated outputs. All matrices are row-major
 * double arrays. Every function returns C7_OK (0) on success and a nonzero C7_ERR_* code on
 * error; outputs are unspecified after an error.
 *
 * Conventions (paper eqs. 1-2, 6-7, 20-23; docs/model.md#robot, #equations):
 *   - standard DH, theta_i = q_i, frame 0 = base (z up), frame 7 = end effector E;
 *   - link i (1..7) is rigidly attached to DH frame i and is moved by joint i, whose axis is
 *     z_{i-1} through the origin O_{i-1};
 *   - centres of mass and inertias are given in DH frame i, inertias about the centre of mass;
 *   - the equation of motion is
 *         (M(q) + diag(a)) qdd + C(q, qd) qd + g(q) + b .* qd + tau_c .* tanh(qd / v_eps) = tau,
 *     with b the viscous joint damping (p[C7_P_DAMPING..]), a the drives' armature and tau_c
 *     their Coulomb friction (zero without drives). M is eq. (21) (c7_mass_matrix returns
 *     M + diag(a)), g is eq. (22) and C is the Christoffel matrix of eq. (23) (a is constant:
 *     no Coriolis term). The friction terms are NOT part of C or g; they appear only in c7_rnea
 *     (inverse dynamics: the joint torque needed), and hence in c7_forward_dynamics and
 *     c7_rk4_step.
 *
 * The parameter layout is the one Model.c_params() (cobot7_env/model/params.py) produces.
 */
#ifndef C7DYN_H
#define C7DYN_H

#ifdef __cplusplus
extern "C" {
#endif

#define C7_NJ 7                 /* number of joints / links */

/* Offsets into the flat parameter vector p (doubles). */
#define C7_P_D        0         /* d[7], m */
#define C7_P_A        7         /* a[7], m */
#define C7_P_ALPHA    14        /* alpha[7], rad */
#define C7_P_MASS     21        /* mass[7], kg (payload merged into link 7) */
#define C7_P_COM      28        /* com[7][3], m, in DH frame i */
#define C7_P_INERTIA  49        /* inertia[7][3][3], kg m^2, about the COM, DH frame i axes */
#define C7_P_GRAVITY  112       /* gravity[3], m/s^2, base frame */
#define C7_P_DAMPING  115       /* damping[7], N m s/rad (viscous, tau_f = -b qd; joint + gear) */
#define C7_P_ARMATURE 122       /* armature[7], kg m^2: reflected rotor inertia, added to M's diagonal */
#define C7_P_COULOMB  129       /* coulomb[7], N m: gear Coulomb friction tau_c tanh(qd / v_eps) */
#define C7_P_VEPS     136       /* v_eps, rad/s (> 0): the Coulomb law's smoothing speed */
#define C7_NPARAMS    137       /* total length of p */

/* Return codes. */
#define C7_OK          0
#define C7_ERR_NULL    1        /* a required pointer is NULL */
#define C7_ERR_NOT_PD  2        /* the mass matrix is not positive definite (Cholesky failed) */
#define C7_ERR_OVERFLOW 3       /* finite inputs overflowed: a state or result is not finite
                                 * (c7_rk4_step_checked only; *where says where) */

/* *where of C7_ERR_OVERFLOW in c7_rk4_step_checked: RK4 stage s = 1..4 of the step. */
#define C7_RK4_ACCEL(s) (s)          /* the acceleration k_s = fd(state of stage s) */
#define C7_RK4_STATE(s) (10 + (s))   /* the state (q, qd) entering stage s (s = 2..4) */
#define C7_RK4_UPDATE   5            /* the update q + dt/6 (...), qd + dt/6 (k1 + ... + k4) */

/* The kinematics of one configuration, in the base frame, as every dynamics function computes
 * it: the frames f = 0..7 and each link l = 0..6's centre of mass and inertia. */
typedef struct {
    double R[8][9];   /* rotation of frame f, row-major */
    double o[8][3];   /* origin of frame f */
    double z[8][3];   /* z axis of frame f (third column of R) */
    double pc[7][3];  /* centre of mass of link l */
    double Ic[7][9];  /* inertia of link l about its centre of mass, world axes */
} c7_kin;

/* What an RK4 step's first stage computes of its q alone: the kinematics and M(q). A caller that
 * needs M at that q anyway (the ideal plant's limit stops, before the next tick) keeps it. */
typedef struct {
    c7_kin K;
    double M[C7_NJ * C7_NJ];  /* M(q), eq. (21): c7_mass_matrix's */
} c7_at_q;

/* The intermediates of one Newton-Euler pass, per link l (what c7deriv.c's tangents need). */
typedef struct {
    double wz[7][3];  /* w_{l-1} x z_l */
    double w[7][3];   /* angular velocity of link l */
    double wd[7][3];  /* angular acceleration of link l */
    double F[7][3];   /* m_l times the acceleration of its centre of mass */
    double N[7][3];   /* Euler moment Ic wd + w x Ic w */
    double Iw[7][3];  /* Ic w */
    double fc[7][3];  /* force from the links > l */
    double nl[7][3];  /* moment at o_l transmitted through joint l */
} c7_rnea_trace;

/* *K = the kinematics of q (as every dynamics function here computes them). */
void c7_kinematics(const double *p, const double *q, c7_kin *K);

/* tau (7) of c7_rnea on the kinematics K (gravity and damping included), the same bits; tr (may
 * be NULL) receives the pass's intermediates. No checks: K must be c7_kinematics'. */
void c7_rnea_pass(const double *p, const c7_kin *K, const double *qd, const double *qdd,
                  double *tau, c7_rnea_trace *tr);

/* T: 8x4x4, T[k] = T_k^0(q) for k = 0..7 (T_0 = I), eqs. (1)-(2). */
int c7_frames(const double *p, const double *q, double *T);

/* T7: 4x4, pose of frame 7 (the end effector). */
int c7_fk(const double *p, const double *q, double *T7);

/* J: 6x7 geometric Jacobian of the frame-7 origin, rows [J_T; J_R], eqs. (6)-(7). */
int c7_jacobian(const double *p, const double *q, double *J);

/* c7_fk and c7_jacobian from one evaluation of the frames (the same bits as the two calls). */
int c7_fk_jacobian(const double *p, const double *q, double *T7, double *J);

/* M: 7x7 joint-space mass matrix, eq. (21) (computed by the composite-rigid-body algorithm),
 * with the armature p[C7_P_ARMATURE..] on its diagonal. */
int c7_mass_matrix(const double *p, const double *q, double *M);

/* g: 7 gravity torques, eq. (22): g = -sum_i m_i J_Ti^T g0. */
int c7_gravity(const double *p, const double *q, double *g);

/* C: 7x7 Christoffel Coriolis matrix of eq. (23) (Mdot - 2C skew-symmetric), computed exactly
 * by the Christoffel-consistent factorisation of Echeandia & Wensing (2021). No damping. */
int c7_coriolis(const double *p, const double *q, const double *qd, double *C);

/* tau: 7, recursive Newton-Euler inverse dynamics including the armature and the friction:
 * tau = (M + diag(a)) qdd + C qd + g + b .* qd + tau_c .* tanh(qd / v_eps). */
int c7_rnea(const double *p, const double *q, const double *qd, const double *qdd, double *tau);

/* qdd: 7, forward dynamics qdd = M^{-1} (tau - C qd - g - b .* qd) by Cholesky.
 * Returns C7_ERR_NOT_PD when M is not positive definite. */
int c7_forward_dynamics(const double *p, const double *q, const double *qd, const double *tau,
                        double *qdd);

/* One classical RK4 step of length dt of the forward dynamics with constant tau.
 * q_out / qd_out may alias q / qd. */
int c7_rk4_step(const double *p, const double *q, const double *qd, const double *tau, double dt,
                double *q_out, double *qd_out);

/* c7_rk4_step (bit-identical results) that also checks every stage: if a stage state, an
 * acceleration or the update is not finite it returns C7_ERR_OVERFLOW, sets *where (C7_RK4_*)
 * and leaves q_out / qd_out unchanged. where == NULL: no checks (exactly c7_rk4_step). */
int c7_rk4_step_checked(const double *p, const double *q, const double *qd, const double *tau,
                        double dt, double *q_out, double *qd_out, int *where);

/* *at = the kinematics and M of q (at->M is c7_mass_matrix's, bit for bit). */
int c7_prepare(const double *p, const double *q, c7_at_q *at);

/* c7_rk4_step_checked with the first stage's kinematics and M taken from at (c7_prepare of this
 * q; at == NULL: computed), so the same bits with one evaluation less. */
int c7_rk4_step_at(const double *p, const c7_at_q *at, const double *q, const double *qd,
                   const double *tau, double dt, double *q_out, double *qd_out, int *where);

/* qd <- expm(-M^-1 B h) qd, B = diag(b) (b >= 0, N m s/rad), M = at->M: the exact solution over h
 * of the viscous damping M qdd = -B qd with M frozen at q. With M = L L^T and S = L^-1 B L^-T
 * (symmetric, >= 0) = V diag(w) V^T: qd <- L^-T V exp(-w h) V^T L^T qd, so the kinetic energy
 * 1/2 qd^T M qd never grows and no velocity mode changes sign, whatever b h / M (an explicit
 * -b qd held over a tick diverges beyond b h / I = 2). Returns C7_OK or C7_ERR_NOT_PD. */
int c7_damp_exact(const double *M, const double *b, double h, double *qd);

/* c7_damp_exact with a force f (7, N m; NULL: none) held over h: the exact solution of
 * M qdd = f - B qd with M frozen, qd <- expm(-A h) qd + A^-1 (I - expm(-A h)) M^-1 f, A = M^-1 B
 * (h M^-1 f where b = 0). f = NULL gives c7_damp_exact's bits. Returns C7_OK or C7_ERR_NOT_PD. */
int c7_damp_flow(const double *M, const double *b, double h, const double *f, double *qd);

/* Whether p holds a damping b > 0 on some joint; if so, p0 = p with it zeroed and b its copy
 * (the Coulomb friction stays in p0: smooth and bounded, the RK4 stages integrate it). */
int c7_split_damping(const double *p, double *p0, double *b);

/* Merge a payload point mass (kg, >= 0) at offset (3, m, in DH frame 7) into link 7 of p, in
 * place, by the parallel-axis theorem: mass, centre of mass and inertia about the new centre of
 * mass (Model.body_inertials() in Python; tests/model/test_core.py compares). A mass <= 0 leaves
 * p as it is. The only C copy: the FMU applies its payload parameters with it. */
int c7_merge_payload(double *p, double mass, const double *offset);

/* Kinetic energy 1/2 qd^T M qd (J) and potential energy V = -sum_i m_i g0 . p_ci (J, zero at
 * the base origin), so that T + V is conserved in free, undamped motion. */
int c7_kinetic_energy(const double *p, const double *q, const double *qd, double *T);
int c7_potential_energy(const double *p, const double *q, double *V);

#ifdef __cplusplus
}
#endif

#endif /* C7DYN_H */
