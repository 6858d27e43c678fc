/*
 * model.c - Cobot7Policy: a trained policy of a Track or Reach env closed around the arm, behind
 * the model contract of fmu/src/model.h (Co-Simulation, no continuous states). What the env does
 * in a step (envs/core.py, envs/arm.py), tick by tick:
 *
 *   - at every action tick k (k a multiple of POLICY_N_TICKS, the env's physics_hz /
 *     action_rate_hz): the observation of the measured q_meas, qd_meas, as the task builds it
 *     (tasks/track.py or tasks/reach.py get_obs over tasks/features.py: c7_task_features, the
 *     Z-Y-X angles of c7geom.h; Track: against the case's reference at k, its rate, the phase;
 *     Reach, POLICY_REACH: the goal, the tool-down orientation, the phase, the tip's velocity),
 *     rounded to float32; the network's action (c7policy_net.c), clipped to [-1, 1] as Arm.set_action does;
 *     the control mode's ControlMode.end() of the previous step and begin(a) (c7_mode_begin);
 *   - at every tick: the mode's torque (c7_mode_tick, the C the env itself runs: torque, residual
 *     or task), saturated at tau_max, from the measured state of that tick.
 *
 * tau is a direct function of the inputs at the current communication point (direct feedthrough,
 * as the controller FMU's). The mode's state (c7mode.h's st: the held action, the task mode's
 * CLIK reference and command) is part of the FMU state (ModelData.st); calculateValues computes
 * the tick's outputs and the state after it (ModelData.next) without changing st, and each
 * solver step of doStep commits that tick (eventUpdate), so repeated calls at one communication
 * point, and FMU-state snapshots, are consistent. The solver step is the env's tick
 * (step_size, fixed); a communication step must be a whole number of ticks.
 *
 * The reference is computed at initialisation (reference.c) by the C the env calls, from the
 * parameters: the case's path (Track), the path given as parameters (TrackRandom, POLICY_RANDOM)
 * or the line to the goal (Reach); a reference that fails is an Error of
 * fmi2ExitInitializationMode naming it.
 *
 * config.h (cobot7_env/export/fmu_policy.py) holds the mode's packed constants (envs/modes.py
 * ControlMode.pack: gains, tau_max, the action's scale, the nominal model, CLIK options), the
 * features' joint constants, the reference's (the task's model, the knot CLIK's options, the cases'
 * paths and start configurations, or Reach's start point) and the sizes.
 */
#include <math.h>
#include <string.h>

#include "c7geom.h"
#include "c7mode.h"
#include "c7policy.h"
#include "c7task.h"
#include "model.h"
#include "reference.h"

#define STATIC_CHECK(name, condition) typedef char static_check_##name[(condition) ? 1 : -1]
STATIC_CHECK(nx, NX == 0);
STATIC_CHECK(n_cfg, N_POLICY_MODE_CFG == C7_MODE_NCFG);
STATIC_CHECK(n_consts, N_POLICY_FEAT_CONSTS == C7_FEAT_NC);
STATIC_CHECK(n_state, N_POLICY_STATE == C7_MODE_NST);
STATIC_CHECK(inputs, vr_qd_meas7 - vr_q_meas1 == 2 * C7_NJ - 1 && vr_tau1 == vr_qd_meas7 + 1);
STATIC_CHECK(outputs, vr_action1 == vr_tau7 + 1 &&
             vr_position_error == vr_action1 + POLICY_ACTION_SIZE);
STATIC_CHECK(observation, vr_observation1 == vr_position_error + 1);
#if POLICY_REACH
STATIC_CHECK(parameters, vr_goal1 == vr_observation1 + POLICY_OBS_SIZE && vr_goal3 == vr_goal1 + 2 &&
             vr_step_size == N_VALUE_REFERENCES - 1);
STATIC_CHECK(reach_obs, POLICY_OBS_SIZE == 3 + 3 + 31);  /* flattened: goals, tasks/reach.py OBS_SIZE */
#elif POLICY_RANDOM
STATIC_CHECK(parameters, vr_path_kind == vr_observation1 + POLICY_OBS_SIZE &&
             vr_q07 == vr_step_size - 1 && vr_step_size == N_VALUE_REFERENCES - 1);
STATIC_CHECK(track_obs, POLICY_OBS_SIZE == 34);  /* tasks/track.py OBS_SIZE */
#else
STATIC_CHECK(parameters, vr_path_case == vr_observation1 + POLICY_OBS_SIZE &&
             vr_step_size == N_VALUE_REFERENCES - 1);
STATIC_CHECK(track_obs, POLICY_OBS_SIZE == 34);  /* tasks/track.py OBS_SIZE */
#endif
STATIC_CHECK(all_doubles, sizeof(ModelData) % sizeof(double) == 0);  /* checkModelData */

#define M(v) (comp->s.modelData.v)
#define IN_RANGE(vr, first, last) ((vr) >= (first) && (vr) <= (last))
#define NJ C7_NJ

static const double MODE_CFG[N_POLICY_MODE_CFG] = POLICY_MODE_CFG;
static const double FEAT_CONSTS[N_POLICY_FEAT_CONSTS] = POLICY_FEAT_CONSTS;
/* The storage of a variable, or NULL (time, unknown value references). */
static double *variable(ModelData *md, ValueReference vr)
{
    if (IN_RANGE(vr, vr_q_meas1, vr_q_meas7)) return &md->q_meas[vr - vr_q_meas1];
    if (IN_RANGE(vr, vr_qd_meas1, vr_qd_meas7)) return &md->qd_meas[vr - vr_qd_meas1];
    if (IN_RANGE(vr, vr_tau1, vr_tau7)) return &md->tau[vr - vr_tau1];
    if (IN_RANGE(vr, vr_action1, vr_action1 + POLICY_ACTION_SIZE - 1))
        return &md->action[vr - vr_action1];
    if (vr == vr_position_error) return &md->position_error;
    if (IN_RANGE(vr, vr_observation1, vr_observation1 + POLICY_OBS_SIZE - 1))
        return &md->observation[vr - vr_observation1];
#if POLICY_REACH
    if (IN_RANGE(vr, vr_goal1, vr_goal3)) return &md->goal[vr - vr_goal1];
#elif POLICY_RANDOM
    if (vr == vr_path_kind) return &md->path_kind;
    if (IN_RANGE(vr, vr_line_start1, vr_line_start3)) return &md->line_start[vr - vr_line_start1];
    if (IN_RANGE(vr, vr_line_end1, vr_line_end3)) return &md->line_end[vr - vr_line_end1];
    if (IN_RANGE(vr, vr_arc_center1, vr_arc_center3)) return &md->arc_center[vr - vr_arc_center1];
    if (vr == vr_arc_radius) return &md->arc_radius;
    if (IN_RANGE(vr, vr_arc_e11, vr_arc_e13)) return &md->arc_e1[vr - vr_arc_e11];
    if (IN_RANGE(vr, vr_arc_u1, vr_arc_u3)) return &md->arc_u[vr - vr_arc_u1];
    if (vr == vr_arc_start_angle) return &md->arc_start_angle;
    if (vr == vr_arc_sweep) return &md->arc_sweep;
    if (vr == vr_yaw_change) return &md->yaw_change;
    if (IN_RANGE(vr, vr_q01, vr_q07)) return &md->q0[vr - vr_q01];
#else
    if (vr == vr_path_case) return &md->path_case;
#endif
    if (vr == vr_step_size) return &md->step_size;
    return NULL;
}

#if POLICY_REACH
static int isParameter(ValueReference vr) { return IN_RANGE(vr, vr_goal1, vr_goal3) || vr == vr_step_size; }
#elif POLICY_RANDOM
static int isParameter(ValueReference vr) { return IN_RANGE(vr, vr_path_kind, vr_step_size); }
#else
static int isParameter(ValueReference vr) { return vr == vr_path_case || vr == vr_step_size; }
#endif
static int isInput(ValueReference vr) { return IN_RANGE(vr, vr_q_meas1, vr_qd_meas7); }

/* The first parameter the policy does not accept, or NULL. */
static const char *invalidParameter(const ModelData *md)
{
#if POLICY_RANDOM
    if (!(md->path_kind == 0.0 || md->path_kind == 1.0))
        return "path_kind (0: a line, 1: an arc)";
#elif !POLICY_REACH
    if (!(md->path_case >= 0.0 && md->path_case <= (double)(POLICY_N_CASES - 1) &&
          md->path_case == floor(md->path_case)))
        return POLICY_CASES_TEXT;
#endif
    if (md->step_size != POLICY_DT)
        return "step_size (the env's physics tick, the only step the policy was trained at)";
    return NULL;
}

/* --- one tick -------------------------------------------------------------------------------- */

/* x rounded to float32 (numpy's astype(np.float32): round to nearest even) and back. Through a
 * volatile: gcc 12's -O3 vectoriser once rounded one element of the observation's 34 to the
 * neighbouring float32 (element 32, a joint margin; -O2 and -fno-tree-vectorize gave numpy's). */
static double toFloat32(double x)
{
    volatile float y = (float)x;
    return (double)y;
}

#if POLICY_REACH
/* The Reach observation at tick k (tasks/reach.py get_obs, flattened as gymnasium's flatten: the
 * keys sorted, achieved_goal, desired_goal, observation), float32 numbers as doubles, and the
 * end-effector position p (3). The reference's orientation is the tool down all along
 * (POLICY_TOOL_DOWN; checked at build time) and its phase ends at POLICY_REACH_T_F. */
static int reachObservation(const double *q, const double *qd, const double *goal, long k,
                            double *obs, double *p)
{
    static const double NO_R[9] = {0.0};  /* R_d feeds only the reward's angle, not the obs */
    static const double TOOL_DOWN[3] = POLICY_TOOL_DOWN;
    double T[16], J[6 * NJ], f[C7_FEAT_N], eta_d[6], eta2[3], phase;
    double *o = obs + 6;  /* "observation" after the two goals */
    int i, j;
    for (i = 0; i < 3; ++i) {
        eta_d[i] = goal[i];
        eta_d[3 + i] = TOOL_DOWN[i];
    }
    if (c7_task_features(MODE_CFG + C7_MODE_PARAMS, FEAT_CONSTS, q, qd, eta_d, NO_R, T, J, f) != 0) {
        return -1;
    }
    c7_rpy_from_rotation(T, 4, eta2);
    for (j = 0; j < NJ; ++j) {
        o[j] = f[C7_FEAT_Q_NORM + j];
        o[7 + j] = f[C7_FEAT_QD_NORM + j];
        o[20 + j] = f[C7_FEAT_MARGIN + j];
    }
    for (i = 0; i < 3; ++i) {
        double v = 0.0;
        p[i] = f[C7_FEAT_P + i];
        obs[i] = p[i];         /* achieved_goal: the true position (no noise here) */
        obs[3 + i] = goal[i];  /* desired_goal */
        o[14 + i] = p[i];
        o[17 + i] = c7_wrap_angle(TOOL_DOWN[i] - eta2[i]);
        for (j = 0; j < NJ; ++j) {  /* v = J[:3] @ qd */
            v += J[NJ * i + j] * qd[j];
        }
        o[28 + i] = v;
    }
    phase = (double)k * POLICY_DT / POLICY_REACH_T_F;
    o[27] = phase > 1.0 ? 1.0 : phase;  /* min(tick dt / t_f, 1.0) */
    for (j = 0; j < POLICY_OBS_SIZE; ++j) {
        obs[j] = toFloat32(obs[j]);  /* .astype(np.float32) */
    }
    return 0;
}

#else
/* The Track observation at tick k (tasks/track.py get_obs), float32 numbers as doubles, and the
 * end-effector position p (3). 0, or -1 where the measured state gives no finite pose. */
static int trackObservation(const double *q, const double *qd, const struct ModelCache *c, long k,
                            double *obs, double *p)
{
    static const double NO_R[9] = {0.0};  /* R_d feeds only the reward's angle, not the obs */
    const long i = k < c->n ? k : c->n;   /* Reference.index */
    const double *eta_d = c->eta + 6 * i;
    double T[16], J[6 * NJ], f[C7_FEAT_N], eta2[3], phase;
    int j;
    if (c7_task_features(MODE_CFG + C7_MODE_PARAMS, FEAT_CONSTS, q, qd, eta_d, NO_R, T, J, f) != 0) {
        return -1;
    }
    c7_rpy_from_rotation(T, 4, eta2);  /* kinematics._rpy_one(R, strict=False) */
    for (j = 0; j < NJ; ++j) {
        obs[j] = f[C7_FEAT_Q_NORM + j];
        obs[7 + j] = f[C7_FEAT_QD_NORM + j];
        obs[26 + j] = f[C7_FEAT_MARGIN + j];
    }
    for (j = 0; j < 3; ++j) {
        obs[14 + j] = f[C7_FEAT_POS_ERROR + j];
        obs[17 + j] = c7_wrap_angle(eta_d[3 + j] - eta2[j]);
        p[j] = f[C7_FEAT_P + j];
    }
    for (j = 0; j < 6; ++j) {  /* reference.eta_dot[i] if tick < reference.n else zeros */
        obs[20 + j] = k < c->n ? c->eta_dot[6 * i + j] : 0.0;
    }
    phase = (double)k * POLICY_DT / c->path.t_f;
    obs[33] = phase > 1.0 ? 1.0 : phase;  /* min(tick dt / t_f, 1.0) */
    for (j = 0; j < POLICY_OBS_SIZE; ++j) {
        obs[j] = toFloat32(obs[j]);  /* .astype(np.float32) */
    }
    return 0;
}

#endif

/* TaskMode.reset(q0): q_r = q0, qd_r = 0, eta_c = pose_vector(fk(q_r)), v_prev = 0. */
static int resetMode(const double *q, double *st)
{
    double T[16];
    int rc, j;
    memset(st, 0, C7_MODE_NST * sizeof(double));
    if ((int)MODE_CFG[C7_MODE_KIND] != C7_MODE_TASK) {
        return C7_OK;
    }
    if ((rc = c7_fk(MODE_CFG + C7_MODE_PARAMS, q, T)) != C7_OK) {
        return rc;
    }
    memcpy(st + C7_MODE_Q_R, q, NJ * sizeof(double));
    for (j = 0; j < 3; ++j) {
        st[C7_MODE_ETA_C + j] = T[4 * j + 3];
    }
    if (c7_rpy_from_rotation(T, 4, st + C7_MODE_ETA_C + 3)) {
        return C7_ERR_SINGULAR_PITCH;  /* pose_vector(strict=True) raises there */
    }
    return C7_OK;
}

/* The outputs at tick k from the committed state and the inputs, and the state after the tick
 * into M(next); M(st) is not changed. */
static Status tickValues(ModelInstance *comp, long k)
{
    const long j = k % POLICY_N_TICKS;
    c7_mode_ref ref = {NULL, NULL, NULL, 0};  /* the task and torque modes read none */
    double *next = M(next), obs[POLICY_OBS_SIZE], a[POLICY_ACTION_SIZE], p[3], e2 = 0.0;
    const double *p_d;  /* where the position error is measured to */
    const struct ModelCache *c;
    int rc = C7_OK, i, bad;
    Status status;
    if ((status = updateReference(comp, (int)MODE_CFG[C7_MODE_KIND] == C7_MODE_RESIDUAL)) > Warning) {
        return status;
    }
    c = comp->cache;
    ref.q = c->q;
    ref.qd = c->qd;
    ref.qdd = c->qdd;
    ref.n = c->n;
#if POLICY_REACH
    bad = reachObservation(M(q_meas), M(qd_meas), M(goal), k, obs, p);
    p_d = M(goal);
#else
    bad = trackObservation(M(q_meas), M(qd_meas), c, k, obs, p);
    p_d = c->eta + 6 * (k < c->n ? k : c->n);
#endif
    memcpy(next, M(st), sizeof(M(st)));
    if (k == 0 && (rc = resetMode(M(q_meas), next)) != C7_OK) {
        logError(comp, "the policy's start at t = %.9g s failed (c7 error %d: the measured start "
                 "pose is at the Z-Y-X singularity or not finite).", comp->s.time, rc);
        return Error;
    }
    if (bad) {
        logError(comp, "the policy's observation at t = %.9g s failed: the measured state gives "
                 "no finite pose.", comp->s.time);
        return Error;
    }
    memcpy(M(observation), obs, sizeof(obs));
    if (j == 0) {
        c7_policy_act(obs, a);
        for (i = 0; i < POLICY_ACTION_SIZE; ++i) {  /* np.clip(a, -1.0, 1.0) of Arm.set_action */
            a[i] = a[i] > -1.0 ? a[i] : -1.0;
            a[i] = a[i] < 1.0 ? a[i] : 1.0;
        }
        c7_mode_end(MODE_CFG, next);
        rc = c7_mode_begin(MODE_CFG, next, a);
    }
    if (rc != C7_OK || (rc = c7_mode_tick(MODE_CFG, next, &ref, k, j, M(q_meas), M(qd_meas), NULL,
                                          M(tau))) != C7_OK) {
        logError(comp, "the policy's torque at t = %.9g s failed (c7 error %d: the measured state "
                 "or the action gives no finite torque).", comp->s.time, rc);
        return Error;
    }
    memcpy(M(action), next + C7_MODE_ACTION, sizeof(M(action)));
    for (i = 0; i < 3; ++i) {
        const double d = p_d[i] - p[i];
        e2 += d * d;
    }
    M(position_error) = sqrt(e2);
    M(next_tick) = (double)k;
    return OK;
}

/* The tick of time t on the step grid from startTime; -1 where t is not on it. */
static long tickOf(ModelInstance *comp, double t)
{
    const double x = (t - comp->s.startTime) / M(step_size);
    const double r = floor(x + 0.5);
    return fabs(x - r) <= 1e-6 && r >= 0.0 ? (long)r : -1;
}

/* --- the model contract -------------------------------------------------------------------- */

#define MODEL_ROLE "policy"
#include "discrete.h"  /* the Float64 access and the contract of no continuous states */

void setStartValues(ModelInstance *comp)
{
    ModelData *md = &comp->s.modelData;
    startValues(md);
    md->next_tick = -1.0;
}

Status calculateValues(ModelInstance *comp)
{
    const long k = tickOf(comp, comp->s.time);
    if (k < 0) {
        logError(comp, "t = %.17g s is not on the policy's tick grid (step_size = %g s from "
                 "startTime): communication steps must be whole numbers of ticks.",
                 comp->s.time, M(step_size));
        return Error;
    }
    return tickValues(comp, k);
}

Status checkParameters(ModelInstance *comp)
{
    const char *bad = invalidParameter(&comp->s.modelData);
    if (bad) {
        logError(comp, "invalid parameters: %s.", bad);
        return Error;
    }
    /* a reference that cannot be computed fails here, not later */
    return updateReference(comp, (int)MODE_CFG[C7_MODE_KIND] == C7_MODE_RESIDUAL);
}

/* After each solver step (time advanced by step_size): commit the tick just done, computed from
 * the inputs held over the step (the outputs the master read, or the same computed now). */
Status eventUpdate(ModelInstance *comp)
{
    const long k = tickOf(comp, comp->s.time) - 1;
    Status status;
    if (k < 0) {
        logError(comp, "%s: t = %.17g s is not on the policy's tick grid (step_size = %g s): "
                 "communication steps must be whole numbers of ticks.", DO_STEP(comp),
                 comp->s.time, M(step_size));
        return Error;
    }
    if (comp->s.isDirtyValues || M(next_tick) != (double)k) {
        if ((status = tickValues(comp, k)) > Warning) {
            return status;
        }
    }
    memcpy(M(st), M(next), sizeof(M(st)));
    M(next_tick) = -1.0;
    comp->s.isDirtyValues = 1;  /* a new tick: the outputs follow the time */
    return OK;
}

Status checkModelData(ModelInstance *comp, const ModelData *md, const char *function)
{
    const double *x = (const double *)md;
    const char *bad = invalidParameter(md);
    size_t i;
    for (i = 0; !bad && i < sizeof(*md) / sizeof(double); ++i) {
        if (!isFiniteReal(x[i])) {
            bad = "a value is not finite";
        }
    }
    if (!bad && !(md->next_tick >= -1.0 && md->next_tick == floor(md->next_tick))) {
        bad = "next_tick (a tick, or -1)";
    }
    if (bad) {
        logError(comp, "%s: the state's model data is invalid: %s.", function, bad);
        return Error;
    }
    return OK;
}

