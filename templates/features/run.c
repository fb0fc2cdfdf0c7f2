/* Fixed C of every generated feature extractor, once per precision (of the points and of all
 * the arithmetic): one scan through the checks, the binning and every valid cell's features into
 * the sink.  Placeholders: see contract.h.
 *
 * Needs: workspace.c, sink.c and chunk.c (their types and functions), the precision's binning
 * (bin.c or f32/bin.c), and from the generated file tk_feat_cell_fp (the feature set's formulas
 * for one cell).
 */
#include "workspace.c"
#include "sink.c"
#ifndef LINT_F64
double tk_feat_widen(float v);
#endif
void tk_feat_bin_fp(const fp_real *pts, size_t n, tk_feat_ws w, tk_features_scan_stats *st, fp_real s[3]);
void tk_feat_cell_fp(const fp_real *pts, const uint32_t *idx, uint32_t cnt, uint32_t ring, const fp_real s[3],
                     fp_real f[GEN_DIM]);
void tk_feat_put_fp(tk_feat_sink *sk, uint32_t c, const fp_real f[GEN_DIM]);
/* ---- copied into the generated file from here on ---- */
static int tk_feat_run_fp(const fp_real *points, size_t n_points, void *ws, size_t ws_bytes,
                              size_t need, tk_feat_sink *sink, unsigned char *valid,
                              tk_features_scan_stats *stats)
{
    tk_features_scan_stats local;
    tk_features_scan_stats *st = stats != NULL ? stats : &local;
    tk_feat_ws w;
    fp_real s[3];
    uint32_t c, begin = 0u;
    int rc = tk_feat_check(points, n_points, ws, ws_bytes, need);
    tk_feat_stats_init(st, n_points);
    if (rc != TK_FEATURES_OK) {
        return rc;
    }
    w = tk_feat_views(ws, n_points);
    tk_feat_bin_fp(points, n_points, w, st, s);
    st->scene_normal[0] = fp_widen(s[0]);
    st->scene_normal[1] = fp_widen(s[1]);
    st->scene_normal[2] = fp_widen(s[2]);
    for (c = 0; c < GEN_CELLS_U; ++c) {
        const uint32_t end = w.start[c], cnt = end - begin;
        if (cnt >= TK_FEATURES_MIN_POINTS) {
            fp_real f[GEN_DIM];
            tk_feat_cell_fp(points, w.order + begin, cnt, c % GEN_RINGS_U, s, f);
            tk_feat_put_fp(sink, c, f);
            valid[c] = 1u;
            st->n_valid_cells += 1u;
        }
        begin = end;
    }
    if (st->n_nonfinite > 0u) {
        rc |= TK_FEATURES_WARN_NONFINITE;
    }
    if (st->n_valid_cells == 0u) {
        rc |= TK_FEATURES_WARN_NO_VALID_CELL;
    }
    return rc;
}
