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

/* n ideal-plant ticks: c7_rk4_step_checked with tau held, then (stops != 0) c7_stops_apply,
 * on (q, qd) in place. *done: the ticks completed; on C7_ERR_OVERFLOW tick *done overflowed and
 * (q, qd) are its start state. *contacts: c7_stops_apply's of the last tick (0 without stops). */
int c7_ideal_run(const double *p, const double *bounds, int stops, const double *tau, double dt,
                 long n, double *q, double *qd, long *done, int *contacts);

#ifdef __cplusplus
}
#endif

#endif /* C7PLANT_H */
