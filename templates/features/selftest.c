/* Fixed C of every generated feature extractor built with -DTK_FEATURES_WITH_SELFTEST: bins the
 * embedded cloud, recomputes its valid cells' features in both precisions and compares them with
 * features.py's: float64 within 1e-6 relative, float32 within the single-precision path's stated
 * bound (emit/features.py F32_BOUND, evaluated for these cells at generation time).  Placeholders: see contract.h.
 *
 * Needs: eig3.c and cell_of.c (their functions) and from the generated file the golden tables,
 * the float32 bounds and tk_feat_cell_f32 / _f64.
 */
#include "contract.h"
extern const float tk_feat_st_points[GEN_ST_POINTS * GEN_STRIDE];
extern const uint32_t tk_feat_st_cells[GEN_ST_CELLS], tk_feat_st_counts[GEN_ST_CELLS];
extern const double tk_feat_st_expected[GEN_ST_CELLS][GEN_DIM];
extern const double tk_feat_st_f32_tol[GEN_ST_CELLS][GEN_DIM];
void tk_feat_scene_normal_f64(const double cov_sum[6], size_t n, double s[3]);
tk_feat_cell_t tk_feat_cell_of(double x, double y);
void tk_feat_cell_f32(const float *pts, const uint32_t *idx, uint32_t cnt, uint32_t ring, const float s[3],
                      float f[GEN_DIM]);
void tk_feat_cell_f64(const double *pts, const uint32_t *idx, uint32_t cnt, uint32_t ring, const double s[3],
                      double f[GEN_DIM]);
int tk_features_selftest(double *max_rel_err);
/* ---- copied into the generated file from here on ---- */
int tk_features_selftest(double *max_rel_err)
{
    const float *pts = tk_feat_st_points;
    double sum[3] = {0.0, 0.0, 0.0}, mean[3], cov[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, s[3];
    double f[GEN_DIM], wide[GEN_ST_MAX_COUNT * GEN_STRIDE], worst = 0.0;
    float s32[3], f32[GEN_DIM];
    uint32_t idx[GEN_ST_POINTS], seq[GEN_ST_MAX_COUNT], i, k, j, cnt;
    int fails = 0;
    for (i = 0; i < GEN_ST_POINTS_U; ++i) {
        for (j = 0; j < 3u; ++j) {
            sum[j] += (double)pts[i * GEN_STRIDE_U + j];
        }
    }
    for (j = 0; j < 3u; ++j) {
        mean[j] = sum[j] / GEN_ST_POINTS_F64;
    }
    for (i = 0; i < GEN_ST_POINTS_U; ++i) {
        const double dx = (double)pts[i * GEN_STRIDE_U] - mean[0];
        const double dy = (double)pts[i * GEN_STRIDE_U + 1u] - mean[1];
        const double dz = (double)pts[i * GEN_STRIDE_U + 2u] - mean[2];
        cov[0] += dx * dx;
        cov[1] += dx * dy;
        cov[2] += dx * dz;
        cov[3] += dy * dy;
        cov[4] += dy * dz;
        cov[5] += dz * dz;
    }
    tk_feat_scene_normal_f64(cov, GEN_ST_POINTS_U, s);
    for (j = 0; j < 3u; ++j) {
        s32[j] = (float)s[j];
    }
    for (k = 0; k < GEN_ST_CELLS_U; ++k) {
        const uint32_t ring = tk_feat_st_cells[k] % GEN_RINGS_U;
        cnt = 0u;
        for (i = 0; i < GEN_ST_POINTS_U; ++i) {
            if (tk_feat_cell_of((double)pts[i * GEN_STRIDE_U], (double)pts[i * GEN_STRIDE_U + 1u]) == tk_feat_st_cells[k]) {
                idx[cnt] = i;
                cnt += 1u;
            }
        }
        if (cnt != tk_feat_st_counts[k]) {
            fails += 1;
            continue;
        }
        /* the float64 path reads double points: this cell's, widened, in scan order */
        for (i = 0; i < cnt; ++i) {
            for (j = 0; j < GEN_STRIDE_U; ++j) {
                wide[i * GEN_STRIDE_U + j] = (double)pts[idx[i] * GEN_STRIDE_U + j];
            }
            seq[i] = i;
        }
        tk_feat_cell_f64(wide, seq, cnt, ring, s, f);
        tk_feat_cell_f32(pts, idx, cnt, ring, s32, f32);
        for (j = 0; j < GEN_DIM_U; ++j) {
            const double e = tk_feat_st_expected[k][j], err = fabs(f[j] - e);
            const double rel = err / (fabs(e) > 1e-6 ? fabs(e) : 1e-6);
            worst = rel > worst ? rel : worst;
            if (!(err <= 1e-6 * fabs(e) + 1e-12)) {
                fails += 1;
            }
            if (!(fabs((double)f32[j] - e) <= tk_feat_st_f32_tol[k][j])) {
                fails += 1;
            }
        }
    }
    if (max_rel_err != NULL) {
        *max_rel_err = worst;
    }
    return fails;
}
