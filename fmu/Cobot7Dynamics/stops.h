/*
 * stops.h - the joint-limit stops of Cobot7Dynamics (parameter limit_stops = 1), after
 * Modelica's rotational stop elements: a rigid, inelastic stop at q_min[i] and q_max[i]. On
 * contact the joint's velocity goes to zero by an impulse of its own stop (the impulse acts on
 * that joint only, so the others' velocities change by M(q)^-1 times it, as in
 * cobot7_env/plants/stops.py); it is then held on the limit while the stop's constraint torque
 * pushes inward, and released when that torque would have to pull. model.c calls these; the
 * events are handled through the standard's event mode (Model Exchange) and inside doStep
 * (Co-Simulation, solver.c).
 */
#ifndef STOPS_H
#define STOPS_H

#include "model.h"

/* Whether the stops are on (limit_stops = 1) and whether a joint rests on one. */
int stopsOn(const ModelData *md);
int anyHeld(const ModelData *md);

/* The dynamics with the held joints' accelerations zero: qdd (7) and the stops' torques lambda
 * (7; 0 on the free joints), from the C core's M(q) and bias tau - (C qd + g + b qd) of p.
 * Returns a c7 error code (C7_OK). */
int constrainedDynamics(const double *p, const ModelData *md, double *qdd, double *lambda);

/* The 2 NJ event indicators (joint i: 2 i lower, 2 i + 1 upper), from md's q and lambda. */
void stopIndicators(const ModelData *md, double *z);

/* At an event: the joints at or past a limit are put on it, stopped by their stops' impulses,
 * and the set of held joints is made consistent (each held one pushed outward, i.e. its stop's
 * torque inward). *changed: whether q or qd changed. Returns a c7 error code. */
int stopsEventUpdate(ModelData *md, int *changed);

/* The first joint whose start angle q0 lies outside [q_min, q_max] (or whose q_min >= q_max),
 * or -1. */
int firstStartOutsideLimits(const ModelData *md);

#endif /* STOPS_H */
