/* Fixed C of every generated feature extractor, once per precision: points -> P(traversable) per
 * cell, the valid cells going through the caller's model in chunks.  Placeholders: see contract.h.
 * (tk_features_classify_scan_fp is tk_features_classify_scan for f32 and ..._f64 for f64.)
 *
 * Needs: workspace.c and sink.c, zero.c, chunk.c and run.c (their functions).
 */
#include "workspace.c"
#include "sink.c"
#ifdef LINT_F64
#define tk_features_model_fp_fn tk_features_model_f64_fn
#define x_fp x_f64
#define logits_fp logits_f64
#define prob_fp prob_f64
#define model_fp model_f64
#else
#define tk_features_model_fp_fn tk_features_model_f32_fn
#define x_fp x_f32
#define logits_fp logits_f32
#define prob_fp prob_f32
#define model_fp model_f32
#endif
void tk_feat_zero(double *features, unsigned char *valid);
void tk_feat_flush_fp(tk_feat_sink *sk);
int tk_feat_run_fp(const fp_real *points, size_t n_points, void *ws, size_t ws_bytes, size_t need,
                   tk_feat_sink *sink, unsigned char *valid, tk_features_scan_stats *stats);
int tk_features_classify_scan_fp(const fp_real *TK_FEATURES_RESTRICT points, size_t n_points,
                                 void *TK_FEATURES_RESTRICT ws, size_t ws_bytes,
                                 tk_features_model_fp_fn model, fp_real *TK_FEATURES_RESTRICT prob,
                                 unsigned char *TK_FEATURES_RESTRICT valid,
                                 tk_features_scan_stats *TK_FEATURES_RESTRICT stats);
/* ---- copied into the generated file from here on ---- */
int tk_features_classify_scan_fp(const fp_real *TK_FEATURES_RESTRICT points, size_t n_points,
                       void *TK_FEATURES_RESTRICT ws, size_t ws_bytes, tk_features_model_fp_fn model,
                       fp_real *TK_FEATURES_RESTRICT prob, unsigned char *TK_FEATURES_RESTRICT valid,
                       tk_features_scan_stats *TK_FEATURES_RESTRICT stats)
{
    const size_t need = TK_FEATURES_CLASSIFY_WORKSPACE_BYTES(n_points);
    tk_feat_sink sink;
    size_t k;
    int rc;
    if (prob != NULL) {
        for (k = 0; k < GEN_CELLS_U; ++k) {
            prob[k] = REAL_ZERO;
        }
    }
    tk_feat_zero(NULL, valid);
    if (prob == NULL || valid == NULL || model == NULL) {
        if (stats != NULL) {
            tk_feat_stats_init(stats, n_points);
        }
        return TK_FEATURES_ERR_NULL;
    }
    tk_feat_sink_init(&sink);
    if (ws != NULL && ws_bytes >= need && n_points <= (size_t)TK_FEATURES_MAX_POINTS) {
        /* one chunk of model input, its logits and cell indices after the extractor's part */
        unsigned char *base = (unsigned char *)ws + TK_FEATURES_WORKSPACE_BYTES(n_points);
        sink.x_fp = (fp_real *)(void *)base;
        sink.logits_fp = (fp_real *)(void *)(base + TK_FEATURES_CHUNK * GEN_DIM_U * 8u);
        sink.cell = (uint32_t *)(void *)(base + TK_FEATURES_CHUNK * GEN_DIM_AND_LOGITS_U * 8u);
    }
    sink.prob_fp = prob;
    sink.model_fp = model;
    rc = tk_feat_run_fp(points, n_points, ws, ws_bytes, need, &sink, valid, stats);
    if (rc < 0) {
        return rc;
    }
    tk_feat_flush_fp(&sink);
    if (stats != NULL) {
        stats->n_out_of_domain = sink.n_out_of_domain;
    }
    if (sink.model_flags != 0) {
        rc |= TK_FEATURES_WARN_MODEL;
    }
    return rc;
}
