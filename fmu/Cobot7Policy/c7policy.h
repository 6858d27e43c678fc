/*
 * c7policy.h - what the policy FMU's model.c reads from its generated source (written by
 * cobot7_env/export/fmu_policy.py for one trained run, into sources/ beside config.h):
 *
 *   c7policy_net.c  the run's deterministic actor (cobot7_agents.policy_c.generate): weights as
 *                   constant arrays, evaluated in float64.
 *
 * The task's reference is no generated data: model.c computes it at initialisation with the C the
 * env calls (csrc/c7ref.c), from the numbers of config.h.
 */
#ifndef C7POLICY_H
#define C7POLICY_H

#ifdef __cplusplus
extern "C" {
#endif

/* The action of one observation: obs holds the observation's float32 numbers as doubles. */
void c7_policy_act(const double *obs, double *action);

#ifdef __cplusplus
}
#endif

#endif /* C7POLICY_H */
