/*
 * c7policy.h - what the policy FMU's model.c reads from its two generated sources (written by
 * cobot7_env/export/fmu_policy.py for one trained run, into sources/ beside config.h):
 *
 *   c7policy_net.c  the run's deterministic actor (cobot7_agents.policy_c.generate): weights as
 *                   constant arrays, evaluated in float64;
 *   c7policy_ref.c  the task's references, one per case, as the env's own pipeline computes them
 *                   (tasks/base.py make_reference: knot CLIK and quintic Hermite to every tick),
 *                   stored as the env's float64 numbers, so the FMU's reference is the env's to
 *                   the bit.
 */
#ifndef C7POLICY_H
#define C7POLICY_H

#ifdef __cplusplus
extern "C" {
#endif

/* The action of one observation: obs holds the observation's float32 numbers as doubles. */
void c7_policy_act(const double *obs, double *action);

/* One case's reference (tasks/base.py Reference), sampled at the ticks k = 0..n. */
typedef struct c7_policy_case {
    long n;                      /* the last tick of the motion (t_f / dt) */
    double t_f;                  /* s */
    const double *q, *qd, *qdd;  /* the CLIK joint reference, (n + 1) x 7 each */
    const double *eta;           /* the desired pose, (n + 1) x 6 */
    const double *eta_dot;       /* its rate, (n + 1) x 6 */
    const double *q0;            /* the start configuration (7), rad */
} c7_policy_case;

/* The cases, by the value of the parameter "case" (0: line, 1: circle). */
extern const c7_policy_case C7_POLICY_CASES[];

#ifdef __cplusplus
}
#endif

#endif /* C7POLICY_H */
