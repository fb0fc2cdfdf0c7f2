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
} tk_feat_sink;

/* One chunk of cells through the model; P(traversable) = softmax(logits)[1]. */
static void tk_feat_flush(tk_feat_sink *sk)
{
    size_t k;
    if (sk->n == 0u) {
        return;
    }
    if (sk->model_f32 != NULL) {
#ifdef TK_FEATURES_CLASSIFY_NORMALIZE
        tk_features_normalize_f32(sk->x_f32, sk->n);
#endif
        sk->model_flags |= sk->model_f32(sk->x_f32, sk->logits_f32, sk->n);
        for (k = 0; k < sk->n; ++k) {
            const float d = sk->logits_f32[2u * k] - sk->logits_f32[2u * k + 1u];
            sk->prob_f32[sk->cell[k]] = 1.0f / (1.0f + expf(d));
        }
    } else {
#ifdef TK_FEATURES_CLASSIFY_NORMALIZE
        tk_features_normalize_f64(sk->x_f64, sk->n);
#endif
        sk->model_flags |= sk->model_f64(sk->x_f64, sk->logits_f64, sk->n);
        for (k = 0; k < sk->n; ++k) {
            const double d = sk->logits_f64[2u * k] - sk->logits_f64[2u * k + 1u];
            sk->prob_f64[sk->cell[k]] = 1.0 / (1.0 + exp(d));
        }
    }
    sk->n = 0u;
}

static void tk_feat_put(tk_feat_sink *sk, uint32_t c, const double f[GEN_DIM])
{
    size_t k;
    if (sk->dense != NULL) {
        for (k = 0; k < GEN_DIM_U; ++k) {
            sk->dense[(size_t)c * GEN_DIM_U + k] = f[k];
        }
        return;
    }
    for (k = 0; k < GEN_DIM_U; ++k) {
        if (sk->model_f32 != NULL) {
            sk->x_f32[sk->n * GEN_DIM_U + k] = (float)f[k];
        } else {
            sk->x_f64[sk->n * GEN_DIM_U + k] = f[k];
        }
    }
    sk->cell[sk->n] = c;
    sk->n += 1u;
    if (sk->n == TK_FEATURES_CHUNK) {
        tk_feat_flush(sk);
    }
}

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
}
