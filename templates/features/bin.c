/* Fixed C of every generated feature extractor: the float64 path's two O(n) passes that bin the
 * points into cells (counting sort) and give the scene normal, bit-for-bit grid.py's binning
 * (the float32 path's are f32/bin.c).  Placeholders: see contract.h.
 *
 * Needs: workspace.c (tk_feat_ws), finite.c, cell_of.c and eig3.c (their functions), and from the
 * generated file tk_feat_field_bound (each field's bound, emit/features.py field_bounds).
 */
#include "workspace.c"
int tk_feat_finite_f64(double v);
extern const double tk_feat_field_bound[GEN_STRIDE];
tk_feat_cell_t tk_feat_cell_of(double x, double y);
void tk_feat_scene_normal_f64(const double cov_sum[6], size_t n, double s[3]);
/* ---- copied into the generated file from here on ---- */
/* Two O(n) passes: cell id of each point and counts (with the scene mean), then the counting
 * sort of point indices by cell (with the scene's centred second moments).  Returns the
 * scene normal in s. */
static void tk_feat_bin_f64(const double *pts, size_t n, tk_feat_ws w, tk_features_scan_stats *st, double s[3])
{
    double sum[3] = {0.0, 0.0, 0.0}, mean[3], cov[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    size_t i, n_finite = 0;
    uint32_t c;
    for (c = 0; c <= GEN_CELLS_U; ++c) {
        w.start[c] = 0u;
    }
    for (i = 0; i < n; ++i) {
        const double *p = pts + i * GEN_STRIDE_U;
        int ok = 1, k;
        for (k = 0; k < GEN_STRIDE; ++k) {  /* finite and below the field's bound (docs/features.md 2.4) */
            ok &= tk_feat_finite_f64(p[k]) & (p[k] < tk_feat_field_bound[k]) & (p[k] > -tk_feat_field_bound[k]);
        }
        if (!ok) {
            w.cell[i] = (tk_feat_cell_t)TK_FEATURES_NONFINITE;
            st->n_nonfinite += 1u;
            continue;
        }
        n_finite += 1u;
        sum[0] += (double)p[0];
        sum[1] += (double)p[1];
        sum[2] += (double)p[2];
        w.cell[i] = tk_feat_cell_of((double)p[0], (double)p[1]);
        if (w.cell[i] == (tk_feat_cell_t)TK_FEATURES_OUTSIDE) {
            st->n_outside += 1u;
        } else {
            w.start[w.cell[i] + 1u] += 1u;
        }
    }
    st->n_binned = n - st->n_nonfinite - st->n_outside;
    for (c = 1; c <= GEN_CELLS_U; ++c) {
        w.start[c] += w.start[c - 1u];
    }
    for (i = 0; i < 3; ++i) {
        mean[i] = n_finite > 0 ? sum[i] / (double)n_finite : 0.0;
    }
    /* after the scatter, start[c] is the end of cell c (= the start of cell c + 1) */
    for (i = 0; i < n; ++i) {
        const double *p = pts + i * GEN_STRIDE_U;
        double dx, dy, dz;
        tk_feat_cell_t cell = w.cell[i];
        if (cell == (tk_feat_cell_t)TK_FEATURES_NONFINITE) {
            continue;
        }
        dx = (double)p[0] - mean[0];
        dy = (double)p[1] - mean[1];
        dz = (double)p[2] - mean[2];
        cov[0] += dx * dx;
        cov[1] += dx * dy;
        cov[2] += dx * dz;
        cov[3] += dy * dy;
        cov[4] += dy * dz;
        cov[5] += dz * dz;
        if (cell != (tk_feat_cell_t)TK_FEATURES_OUTSIDE) {
            w.order[w.start[cell]] = (uint32_t)i;
            w.start[cell] += 1u;
        }
    }
    tk_feat_scene_normal_f64(cov, n_finite, s);
}
