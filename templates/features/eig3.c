/* Fixed C of every generated feature extractor, once per precision: the symmetric 3x3
 * eigen-solver (cyclic Jacobi) and the scene normal built on it.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* 2^e as a normal number, e in [1 - REAL_EXP_BIAS, REAL_EXP_BIAS] (0 below): written into the
 * exponent bits, so no libm (ldexp) and no soft-float helper. */
static fp_real tk_feat_pow2_fp(int e)
{
    union { fp_real f; fp_bits u; } b;
    b.u = e > -REAL_EXP_BIAS ? (fp_bits)(e + REAL_EXP_BIAS) << REAL_EXP_SHIFT : (fp_bits)0u;
    return b.f;
}

/* One Jacobi rotation zeroing a_pq (r the third index), accumulated into v; 0 when a_pq is below
 * REAL_JACOBI_TINY * |a_pp a_qq|, the size at which it cannot change a diagonal entry (so small
 * eigenvalues keep Jacobi's relative accuracy).  Called with constant indices, so that the
 * compiler keeps a and v in registers. */
static inline int tk_feat_rotate_fp(fp_real a[3][3], fp_real v[3][3], int p, int q, int r)
{
    const fp_real apq = a[p][q], app = a[p][p], aqq = a[q][q];
    fp_real theta, t, c, s, arp, arq;
    int k;
    if (apq * apq <= REAL_JACOBI_TINY * fp_fabs(app * aqq)) {
        a[p][q] = REAL_ZERO;
        a[q][p] = REAL_ZERO;
        return 0;
    }
    theta = (aqq - app) / ((fp_real)2 * apq);
    if (fp_fabs(theta) > REAL_THETA_BIG) {
        /* late sweeps: t = 1/(2 theta) and c = 1 - t^2/2 are exact to the last bit */
        t = (fp_real)0.5 / theta;
        c = REAL_ONE - (fp_real)0.5 * (t * t);
    } else {
        t = REAL_ONE / (fp_fabs(theta) + fp_sqrt(theta * theta + REAL_ONE));
        if (theta < REAL_ZERO) {
            t = -t;
        }
        c = REAL_ONE / fp_sqrt(t * t + REAL_ONE);
    }
    s = t * c;
    a[p][p] = app - t * apq;
    a[q][q] = aqq + t * apq;
    a[p][q] = REAL_ZERO;
    a[q][p] = REAL_ZERO;
    arp = a[r][p];
    arq = a[r][q];
    a[r][p] = c * arp - s * arq;
    a[p][r] = a[r][p];
    a[r][q] = s * arp + c * arq;
    a[q][r] = a[r][q];
    for (k = 0; k < 3; ++k) {
        const fp_real vkp = v[k][p], vkq = v[k][q];
        v[k][p] = c * vkp - s * vkq;
        v[k][q] = s * vkp + c * vkq;
    }
    return 1;
}

/* Swap eigenpairs i and i + 1 when w[i + 1] < w[i]: three of them sort ascending, stably. */
static inline void tk_feat_order_fp(fp_real w[3], fp_real v[3][3], int i)
{
    int k;
    if (w[i + 1] < w[i]) {
        const fp_real tw = w[i];
        w[i] = w[i + 1];
        w[i + 1] = tw;
        for (k = 0; k < 3; ++k) {
            const fp_real tv = v[k][i];
            v[k][i] = v[k][i + 1];
            v[k][i + 1] = tv;
        }
    }
}

/* Symmetric 3x3 eigen-solver: cyclic Jacobi, at most JACOBI_SWEEPS sweeps (3x3 converges in
 * 4-6), on the matrix scaled by a power of two to a largest entry in [1, 4): exact, so the
 * rotations are those of the unscaled matrix, and no product over- or underflows (the single
 * precision path's cells may hold entries up to 2^42).  a: xx, xy, xz, yy, yz, zz.  Out: w
 * ascending (ties keep axis order), v[k][i] = component k of the eigenvector of w[i]. */
static void tk_feat_eig3_fp(const fp_real a6[6], fp_real w[3], fp_real v[3][3])
{
    fp_real a[3][3], u[3][3], amax = REAL_ZERO, scale, unscale;
    int sweep, k, i, e;
    union { fp_real f; fp_bits u; } b;
    for (k = 0; k < 6; ++k) {
        const fp_real m = fp_fabs(a6[k]);
        amax = m > amax ? m : amax;
    }
    b.f = amax;
    e = (int)((b.u >> REAL_EXP_SHIFT) & REAL_EXP_FIELD) - REAL_EXP_BIAS;
    e = e < REAL_EXP_BIAS - 1 ? e : REAL_EXP_BIAS - 1;
    scale = tk_feat_pow2_fp(-e);
    unscale = tk_feat_pow2_fp(e);
    a[0][0] = a6[0] * scale; a[0][1] = a6[1] * scale; a[0][2] = a6[2] * scale;
    a[1][1] = a6[3] * scale; a[1][2] = a6[4] * scale; a[2][2] = a6[5] * scale;
    a[1][0] = a[0][1]; a[2][0] = a[0][2]; a[2][1] = a[1][2];
    for (k = 0; k < 3; ++k) {
        for (i = 0; i < 3; ++i) {
            u[k][i] = k == i ? REAL_ONE : REAL_ZERO;
        }
    }
    for (sweep = 0; sweep < TK_FEATURES_JACOBI_SWEEPS; ++sweep) {
        int rotated = tk_feat_rotate_fp(a, u, 0, 1, 2);
        rotated |= tk_feat_rotate_fp(a, u, 0, 2, 1);
        rotated |= tk_feat_rotate_fp(a, u, 1, 2, 0);
        if (!rotated) {
            break;
        }
    }
    w[0] = a[0][0] * unscale;
    w[1] = a[1][1] * unscale;
    w[2] = a[2][2] * unscale;
    tk_feat_order_fp(w, u, 0);
    tk_feat_order_fp(w, u, 1);
    tk_feat_order_fp(w, u, 0);
    for (k = 0; k < 3; ++k) {
        for (i = 0; i < 3; ++i) {
            v[k][i] = u[k][i];
        }
    }
}

/* Scene normal from the scene's second-moment sums about its mean (features.scene_normal). */
static void tk_feat_scene_normal_fp(const fp_real cov_sum[6], size_t n, fp_real s[3])
{
    fp_real cov[6], w[3], v[3][3];
    int k;
    if (n == 0) {
        s[0] = REAL_ZERO; s[1] = REAL_ZERO; s[2] = REAL_ONE;
        return;
    }
    for (k = 0; k < 6; ++k) {
        cov[k] = cov_sum[k] / (fp_real)n;
    }
    tk_feat_eig3_fp(cov, w, v);
    s[0] = v[0][0]; s[1] = v[1][0]; s[2] = v[2][0];
}
