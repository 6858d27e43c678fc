/*
 * c7mode.h - the per-tick work of the envs' control modes (envs/modes.py) and of the arm's tick
 * loop (envs/arm.py Arm._run_ticks) in plain C: the mode's torque (torque, residual, task), the
 * torque noise, the saturation at tau_max and the effort; for the ideal plant a whole env step
 * (the mode and c7_ideal_run's tick) in one call.
 *
 * Plain C99, libc/libm only, no globals, reentrant; all memory is the caller's: a constant
 * configuration vector cfg (C7_MODE_NCFG doubles, packed by envs/modes.py) and one arm's state
 * vector st (C7_MODE_NST doubles), so that a vector env can step many arms, each with its own st,
 * without Python objects. Each function follows the Python one's sequence of floating-point
 * operations, so the two give the same bits (tests/envs/test_modes_c.py).
 *
 * A tick is all or nothing: on any return other than C7_OK, st is unchanged, and the caller runs
 * that tick the Python way (which raises, or ends the loop, exactly as the Python loop does).
 */
#ifndef C7MODE_H
#define C7MODE_H

#include "c7clik.h"
#include "c7dyn.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Modes (cfg[C7_MODE_KIND]). */
#define C7_MODE_TORQUE   0  /* tau = a * tau_max */
#define C7_MODE_RESIDUAL 1  /* tau = computed torque on the joint reference + a * residual scale */
#define C7_MODE_TASK     2  /* tau = computed torque on the CLIK reference of the commanded pose */

/* Offsets into cfg (doubles). */
#define C7_MODE_KIND    0    /* one of the modes above */
#define C7_MODE_DT      1    /* the tick, s */
#define C7_MODE_NTICKS  2    /* ticks per env step */
#define C7_MODE_PITCH   3    /* task: commanded pitch bound, rad (modes.PITCH_LIMIT_RAD) */
#define C7_MODE_KP      4    /* kp[7] of the shared controller */
#define C7_MODE_KD      11   /* kd[7] */
#define C7_MODE_TAU_MAX 18   /* tau_max[7], N m (> 0) */
#define C7_MODE_SCALE   25   /* the action's scale [7]: tau_max, the residual's or the twist's [6] */
#define C7_MODE_BOX     32   /* task: TASK_BOX low[3], high[3], m */
#define C7_MODE_PARAMS  38   /* the nominal model's parameters [C7_NPARAMS] (c7dyn.h) */
#define C7_MODE_OPTS    (C7_MODE_PARAMS + C7_NPARAMS)  /* task: CLIK options [C7_CLIK_NOPTS] */
#define C7_MODE_NCFG    (C7_MODE_OPTS + C7_CLIK_NOPTS)

/* Offsets into st (doubles): TaskMode's state, the step's action, and the step's accumulators. */
#define C7_MODE_Q_R     0    /* CLIK joint reference q_r[7] */
#define C7_MODE_QD_R    7    /* its rate qd_r[7] */
#define C7_MODE_ETA_C   14   /* commanded pose eta_c[6] */
#define C7_MODE_V_PREV  20   /* the previous step's command [6] */
#define C7_MODE_V_NEW   26   /* this step's command [6] */
#define C7_MODE_DV      32   /* its ramp per tick [6] */
#define C7_MODE_ACTION  38   /* the (clipped) action [7] */
#define C7_MODE_SAT     45   /* 1 once a tick saturated in this step, else 0 */
#define C7_MODE_EFFORT  46   /* the sum of the ticks' mean((u / tau_max)^2) in this step */
#define C7_MODE_NST     47

/* The task's joint reference (tasks/base.py Reference): rows q, qd, qdd (n + 1 x 7 each); after
 * tick n it holds at q[n] at rest. Only the residual mode reads it (NULL members otherwise). */
typedef struct c7_mode_ref {
    const double *q, *qd, *qdd;
    long n;
} c7_mode_ref;

/* ControlMode.begin(a): the action a (6 in task mode, else 7) for the step; task: the command
 * v_new = a * twist scale and its ramp dv = (v_new - v_prev) / n_ticks. Zeroes SAT and EFFORT. */
int c7_mode_begin(const double *cfg, double *st, const double *a);

/* ControlMode.end(): task: v_prev = v_new. */
void c7_mode_end(const double *cfg, double *st);

/* Tick k of the step at reference tick `tick`, from the measured (q, qd): the mode's torque, plus
 * noise (7, or NULL), saturated at tau_max into u (7); SAT |= saturated, EFFORT += mean((u /
 * tau_max)^2) (summed in numpy's order). Non-OK: C7_ERR_INPUT (a non-finite number: the Python
 * loop raises or ends there), or the controller's or CLIK's code; st unchanged. */
int c7_mode_tick(const double *cfg, double *st, const c7_mode_ref *ref, long tick, long k,
                 const double *q, const double *qd, const double *noise, double *u);

/* Ticks k0..n-1 of an ideal-plant step (c7_mode_tick, then one c7_ideal_run tick of plant params
 * pp, bounds, qd_limit, stops) on (q, qd) in place; noise: n x 7 or NULL. *done: the ticks
 * completed; a non-OK return names why tick *done did not (st and (q, qd) are its start).
 * *contacts: the stops' of the last tick done. */
int c7_mode_ideal_step(const double *cfg, double *st, const c7_mode_ref *ref, long tick, long k0,
                       long n, const double *noise, const double *pp, const double *bounds,
                       const double *qd_limit, int stops, double *q, double *qd, long *done,
                       int *contacts);

#ifdef __cplusplus
}
#endif

#endif /* C7MODE_H */
