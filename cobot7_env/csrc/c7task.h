/* c7task: the tasks layer's compiled twins (cobot7_env/tasks/base.py, features.py), each the same
 * operations in the same order as its numpy home, so the same bits (tests/tasks/test_base.py,
 * test_features.py compare them):
 * the per-time evaluation of hermite (the quintic Hermite interpolation of the joint reference
 * between its CLIK knots) and the numbers of features that need no numpy-specific function. */
#ifndef C7TASK_H
#define C7TASK_H

#ifdef __cplusplus
extern "C" {
#endif

/* For each time k < m in interval index[k] (an integer stored as a double) of length h[k], with
 * pw[k] = s^0..s^5 (m x 6, s the time's fraction of its interval) and coeff the coefficients of
 * s^0..s^5 per interval (intervals x 6 x dims): val[k] = sum_i pw_i c_i, d1[k] = sum_i i s^(i-1) c_i
 * / h, d2[k] = sum_i i (i - 1) s^(i-2) c_i / h^2 (each m x dims). */
void c7_hermite_eval(long m, long dims, const double *pw, const double *coeff, const double *index,
                     const double *h, double *val, double *d1, double *d2);

/* Offsets into the output of c7_task_features (doubles). */
#define C7_FEAT_Q_NORM     0    /* 2 (q - q_mid) / (q_max - q_min) [7] */
#define C7_FEAT_QD_NORM    7    /* qd / qd_max [7] */
#define C7_FEAT_MARGIN     14   /* min(q - q_min, q_max - q) / (q_max - q_min) [7] */
#define C7_FEAT_POS_ERROR  21   /* p_d - p [3], m */
#define C7_FEAT_P          24   /* p, the frame-7 origin [3], m */
#define C7_FEAT_R_DIFF     27   /* R - R_d [3x3], row-major */
#define C7_FEAT_N          36

/* Offsets into its joint constants (tasks/features.py _Consts), doubles. */
#define C7_FEAT_C_MID      0    /* q_mid [7] */
#define C7_FEAT_C_RANGE    7    /* q_max - q_min [7] */
#define C7_FEAT_C_QD_MAX   14   /* qd_max [7] */
#define C7_FEAT_C_MIN      21   /* q_min [7] */
#define C7_FEAT_C_MAX      28   /* q_max [7] */
#define C7_FEAT_NC         35

/* features' pose and joint numbers at (q, qd) against the reference pose eta_d (6) and rotation
 * R_d (3x3): T7 (4x4) and J (6x7) as c7_fk and c7_jacobian give them, and out (C7_FEAT_N, above).
 * Returns 0, or -1 if T7 or J is not finite (then the caller takes the checked path). */
int c7_task_features(const double *p, const double *consts, const double *q, const double *qd,
                     const double *eta_d, const double *R_d, double *T7, double *J, double *out);

#ifdef __cplusplus
}
#endif

#endif /* C7TASK_H */
