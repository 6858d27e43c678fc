/* c7task.c: the tasks layer's compiled twins (see c7task.h). */
#include "c7task.h"

#include "c7dyn.h"
#include "c7geom.h"

#define NJ C7_NJ

/* hermite's evaluation: each sum starts at 0 and adds its six products in the order of the powers,
 * as numpy's einsum "mk,mkj->mj" does over an axis j of two or more; the derivative weights are
 * the exact products i * s^(i-1) and i (i - 1) * s^(i-2) of hermite's integer arrays. */
void c7_hermite_eval(long m, long dims, const double *pw, const double *coeff, const double *index,
                     const double *h, double *val, double *d1, double *d2)
{
    long k, j;
    int i;
    for (k = 0; k < m; ++k) {
        const double *s = pw + 6 * k, *c = coeff + (long)index[k] * 6 * dims;
        /* dpw = arange(6) * [0, s^0..s^4], ddpw = arange(6) * arange(-1, 5) * [0, 0, s^0..s^3] */
        const double dw[6] = {0.0 * 0.0, 1.0 * s[0], 2.0 * s[1], 3.0 * s[2], 4.0 * s[3], 5.0 * s[4]};
        const double ddw[6] = {0.0 * 0.0, 0.0 * 0.0, 2.0 * s[0], 6.0 * s[1], 12.0 * s[2], 20.0 * s[3]};
        const double hh = h[k] * h[k];
        for (j = 0; j < dims; ++j) {
            double v = 0.0, a = 0.0, b = 0.0;
            for (i = 0; i < 6; ++i) {
                const double ci = c[i * dims + j];
                v += s[i] * ci;
                a += dw[i] * ci;
                b += ddw[i] * ci;
            }
            val[k * dims + j] = v;
            d1[k * dims + j] = a / h[k];
            d2[k * dims + j] = b / hh;
        }
    }
}

/* features' elementwise numbers, each numpy expression's operations per element. */
int c7_task_features(const double *p, const double *consts, const double *q, const double *qd,
                     const double *eta_d, const double *R_d, double *T7, double *J, double *out)
{
    const double *mid = consts + C7_FEAT_C_MID, *range = consts + C7_FEAT_C_RANGE;
    const double *qd_max = consts + C7_FEAT_C_QD_MAX, *qmin = consts + C7_FEAT_C_MIN;
    const double *qmax = consts + C7_FEAT_C_MAX;
    int i, j;
    if (c7_fk_jacobian(p, q, T7, J) != C7_OK || !c7_all_finite(T7, 16) ||
        !c7_all_finite(J, 6 * NJ)) {
        return -1;
    }
    for (j = 0; j < NJ; ++j) {
        const double below = q[j] - qmin[j], above = qmax[j] - q[j];
        out[C7_FEAT_Q_NORM + j] = 2.0 * (q[j] - mid[j]) / range[j];
        out[C7_FEAT_QD_NORM + j] = qd[j] / qd_max[j];
        out[C7_FEAT_MARGIN + j] = (below < above ? below : above) / range[j];  /* np.minimum */
    }
    for (i = 0; i < 3; ++i) {
        out[C7_FEAT_POS_ERROR + i] = eta_d[i] - T7[4 * i + 3];
        out[C7_FEAT_P + i] = T7[4 * i + 3];
        for (j = 0; j < 3; ++j) {
            out[C7_FEAT_R_DIFF + 3 * i + j] = T7[4 * i + j] - R_d[3 * i + j];
        }
    }
    return 0;
}
