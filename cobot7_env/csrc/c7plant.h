/* c7plant: the ideal plant's hot loop (plants/ideal.py) and the rigid, inelastic joint-limit
 * stops of plants/stops.py, in C. See c7plant.c. */
#ifndef C7PLANT_H
#define C7PLANT_H

#ifdef __cplusplus
extern "C" {
#endif

/* Outward velocities below this count as at rest on a stop (rad/s): plants/stops.VELOCITY_TOL. */
#define C7_STOP_VELOCITY_TOL 1e-12

/* plants/stops.LimitStops.apply: put the joints back inside [qmin, qmax] (bounds = qmin[7],
 * qmax[7]) and stop their outward motion by the stops' impulses M(q)^-1 lambda, in place.
 * *changed: whether q or qd changed; *contacts: the joints found at or past a limit.
 * Returns C7_OK or C7_ERR_NOT_PD (mass matrix). */
int c7_stops_apply(const double *p, const double *bounds, double *q, double *qd, int *changed,
                   int *contacts);

/* Model.qd_limit held over a tick of dt from q_start: each joint's speed clipped to
 * [-qd_limit, qd_limit] and its displacement q - q_start to [-qd_limit dt, qd_limit dt], so that
 * no joint outruns the limit inside the tick either (inf: none), in place. Returns whether q
 * changed. */
int c7_hold_speed_limit(const double *qd_limit, double dt, const double *q_start, double *q, double *qd);

/* n ideal-plant ticks: c7_rk4_step_checked with tau held, then (stops != 0) c7_stops_apply, then
 * c7_hold_speed_limit, on (q, qd) in place. *done: the ticks completed; on C7_ERR_OVERFLOW tick *done
 * overflowed and (q, qd) are its start state. *contacts: c7_stops_apply's of the last tick (0
 * without stops). */
int c7_ideal_run(const double *p, const double *bounds, const double *qd_limit, int stops, const double *tau, double dt,
                 long n, double *q, double *qd, long *done, int *contacts);

#ifdef __cplusplus
}
#endif

#endif /* C7PLANT_H */
