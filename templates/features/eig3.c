/* Fixed C of every generated feature extractor: the symmetric 3x3 eigen-solver (cyclic Jacobi)
 * and the scene normal built on it.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* Symmetric 3x3 eigen-solver: cyclic Jacobi, at most JACOBI_SWEEPS sweeps (3x3 converges in
 * 4-6).  A rotation is skipped when |a_pq| is below 3e-17 * sqrt(|a_pp a_qq|), the size at
 * which it cannot change a diagonal entry; this keeps Jacobi's relative accuracy for small
 * eigenvalues.  a: xx, xy, xz, yy, yz, zz.  Out: w ascending (ties keep axis order),
 * v[k][i] = component k of the eigenvector of w[i]. */
static void tk_feat_eig3(const double a6[6], double w[3], double v[3][3])
{
    double a[3][3];
    int sweep, p, q, r, k, i, j;
    a[0][0] = a6[0]; a[0][1] = a6[1]; a[0][2] = a6[2];
    a[1][0] = a6[1]; a[1][1] = a6[3]; a[1][2] = a6[4];
    a[2][0] = a6[2]; a[2][1] = a6[4]; a[2][2] = a6[5];
    for (k = 0; k < 3; ++k) {
        for (i = 0; i < 3; ++i) {
            v[k][i] = k == i ? 1.0 : 0.0;
        }
    }
    for (sweep = 0; sweep < TK_FEATURES_JACOBI_SWEEPS; ++sweep) {
        int rotated = 0;
        for (p = 0; p < 2; ++p) {
            for (q = p + 1; q < 3; ++q) {
                double apq = a[p][q], app = a[p][p], aqq = a[q][q];
                double theta, t, c, s;
                if (apq * apq <= 1e-33 * fabs(app * aqq)) {
                    a[p][q] = 0.0;
                    a[q][p] = 0.0;
                    continue;
                }
                rotated = 1;
                theta = (aqq - app) / (2.0 * apq);
                if (fabs(theta) > 1e8) {
                    /* late sweeps: t = 1/(2 theta) and c = 1 - t^2/2 are exact to < 1e-16 */
                    t = 0.5 / theta;
                    c = 1.0 - 0.5 * (t * t);
                } else {
                    t = 1.0 / (fabs(theta) + sqrt(theta * theta + 1.0));
                    if (theta < 0.0) {
                        t = -t;
                    }
                    c = 1.0 / sqrt(t * t + 1.0);
                }
                s = t * c;
                a[p][p] = app - t * apq;
                a[q][q] = aqq + t * apq;
                a[p][q] = 0.0;
                a[q][p] = 0.0;
                r = 3 - p - q;
                {
                    double arp = a[r][p], arq = a[r][q];
                    a[r][p] = c * arp - s * arq;
                    a[p][r] = a[r][p];
                    a[r][q] = s * arp + c * arq;
                    a[q][r] = a[r][q];
                }
                for (k = 0; k < 3; ++k) {
                    double vkp = v[k][p], vkq = v[k][q];
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
        }
        if (!rotated) {
            break;
        }
    }
    for (i = 0; i < 3; ++i) {
        w[i] = a[i][i];
    }
    /* insertion sort, ascending and stable */
    for (i = 1; i < 3; ++i) {
        for (j = i; j > 0 && w[j] < w[j - 1]; --j) {
            double tw = w[j];
            w[j] = w[j - 1];
            w[j - 1] = tw;
            for (k = 0; k < 3; ++k) {
                double tv = v[k][j];
                v[k][j] = v[k][j - 1];
                v[k][j - 1] = tv;
            }
        }
    }
}

/* Scene normal from the first and second pass sums (features.scene_normal). */
static void tk_feat_scene_normal(const double cov_sum[6], size_t n, double s[3])
{
    double cov[6], w[3], v[3][3];
    int k;
    if (n == 0) {
        s[0] = 0.0; s[1] = 0.0; s[2] = 1.0;
        return;
    }
    for (k = 0; k < 6; ++k) {
        cov[k] = cov_sum[k] / (double)n;
    }
    tk_feat_eig3(cov, w, v);
    s[0] = v[0][0]; s[1] = v[1][0]; s[2] = v[2][0];
}
