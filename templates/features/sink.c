/* Fixed C of every generated feature extractor: where a valid cell's feature vector goes (a
 * dense row, or the next row of a chunk of model input that is classified when full).
 * Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* Where a valid cell's feature vector goes: a dense double row per cell, or the next row of a
 * chunk of model input (float or double) that is classified when full (classify_scan). */
typedef struct {
    double *dense;
    float *x_f32;
    float *logits_f32;
    float *prob_f32;
    tk_features_model_f32_fn model_f32;
    double *x_f64;
    double *logits_f64;
    double *prob_f64;
    tk_features_model_f64_fn model_f64;
    uint32_t *cell;
    size_t n;
    int model_flags;
    size_t n_out_of_domain;
} tk_feat_sink;

static void tk_feat_sink_init(tk_feat_sink *sk)
{
    sk->dense = NULL;
    sk->x_f32 = NULL;
    sk->logits_f32 = NULL;
    sk->prob_f32 = NULL;
    sk->model_f32 = NULL;
    sk->x_f64 = NULL;
    sk->logits_f64 = NULL;
    sk->prob_f64 = NULL;
    sk->model_f64 = NULL;
    sk->cell = NULL;
    sk->n = 0u;
    sk->model_flags = 0;
    sk->n_out_of_domain = 0u;
}
