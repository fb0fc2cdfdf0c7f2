/* Fixed C of every generated feature extractor, once per precision: the public points -> dense
 * per-cell features entry point.  Placeholders: see contract.h.
 *
 * Needs: workspace.c and sink.c, zero.c and run.c (their functions).
 */
#include "workspace.c"
#include "sink.c"
void tk_feat_zero(double *features, unsigned char *valid);
int tk_feat_run_fp(const fp_real *points, size_t n_points, void *ws, size_t ws_bytes, size_t need,
                   tk_feat_sink *sink, unsigned char *valid, tk_features_scan_stats *stats);
int tk_features_fp(const fp_real *TK_FEATURES_RESTRICT points, size_t n_points,
                   void *TK_FEATURES_RESTRICT ws, size_t ws_bytes, double *TK_FEATURES_RESTRICT features,
                   unsigned char *TK_FEATURES_RESTRICT valid, tk_features_scan_stats *TK_FEATURES_RESTRICT stats);
/* ---- copied into the generated file from here on ---- */
int tk_features_fp(const fp_real *TK_FEATURES_RESTRICT points, size_t n_points,
                      void *TK_FEATURES_RESTRICT ws, size_t ws_bytes,
                      double *TK_FEATURES_RESTRICT features, unsigned char *TK_FEATURES_RESTRICT valid,
                      tk_features_scan_stats *TK_FEATURES_RESTRICT stats)
{
    tk_feat_sink sink;
    tk_feat_zero(features, valid);
    if (features == NULL || valid == NULL) {
        if (stats != NULL) {
            tk_feat_stats_init(stats, n_points);
        }
        return TK_FEATURES_ERR_NULL;
    }
    tk_feat_sink_init(&sink);
    sink.dense = features;
    return tk_feat_run_fp(points, n_points, ws, ws_bytes, TK_FEATURES_WORKSPACE_BYTES(n_points), &sink, valid, stats);
}
