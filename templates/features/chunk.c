/* Fixed C of every generated feature extractor, once per precision: a valid cell's features into
 * the sink, and a full chunk of model input through the model.  Placeholders: see contract.h.
 *
 * Needs: sink.c; the float32 chunk's e^x is templates/runtime/exp.c's (as tk_feat_exp_f32), so
 * P(traversable) has the same bits on every core.
 */
#include "sink.c"
#ifndef LINT_F64
double tk_feat_widen(float v);
#endif
#ifdef LINT_F64
#define x_fp x_f64
#define logits_fp logits_f64
#define prob_fp prob_f64
#define model_fp model_f64
#define tk_feat_exp_fp exp
#else
#define x_fp x_f32
#define logits_fp logits_f32
#define prob_fp prob_f32
#define model_fp model_f32
#define tk_feat_exp_fp tk_feat_exp_f32
float tk_feat_exp_f32(float x);
#endif
void tk_features_normalize_fp(fp_real *x, size_t n);
int tk_feat_out_of_domain_fp(const fp_real *x);
/* ---- copied into the generated file from here on ---- */
/* One chunk of cells through the model; P(traversable) = softmax(logits)[1] (0 for a cell outside
 * the model's domain under TK_FEATURES_OOD_UNKNOWN). */
static void tk_feat_flush_fp(tk_feat_sink *sk)
{
    size_t k;
    int flags;
    if (sk->n == 0u) {
        return;
    }
#ifdef TK_FEATURES_CLASSIFY_NORMALIZE
    tk_features_normalize_fp(sk->x_fp, sk->n);
#endif
    flags = sk->model_fp(sk->x_fp, sk->logits_fp, sk->n);
    sk->model_flags |= flags;
    for (k = 0; k < sk->n; ++k) {
        const fp_real d = sk->logits_fp[2u * k] - sk->logits_fp[2u * k + 1u];
        sk->prob_fp[sk->cell[k]] = REAL_ONE / (REAL_ONE + tk_feat_exp_fp(d));
    }
    if ((flags & TK_FEATURES_MODEL_OUT_OF_DOMAIN) != 0) {
        /* some cell of the chunk lies outside the model's domain; which: by the model's own test where
         * the extractor was emitted with the model, else by one model call a cell */
        for (k = 0; k < sk->n; ++k) {
#if GEN_HAS_DOMAIN
            if (tk_feat_out_of_domain_fp(sk->x_fp + k * GEN_DIM_U)) {
#else
            fp_real logits[2];
            if ((sk->model_fp(sk->x_fp + k * GEN_DIM_U, logits, 1u) & TK_FEATURES_MODEL_OUT_OF_DOMAIN) != 0) {
#endif
                sk->n_out_of_domain += 1u;
#if TK_FEATURES_OOD_UNKNOWN
                sk->prob_fp[sk->cell[k]] = REAL_ZERO;
#endif
            }
        }
    }
    sk->n = 0u;
}

static void tk_feat_put_fp(tk_feat_sink *sk, uint32_t c, const fp_real f[GEN_DIM])
{
    size_t k;
    if (sk->dense != NULL) {
        for (k = 0; k < GEN_DIM_U; ++k) {
            sk->dense[(size_t)c * GEN_DIM_U + k] = fp_widen(f[k]);
        }
        return;
    }
    for (k = 0; k < GEN_DIM_U; ++k) {
        sk->x_fp[sk->n * GEN_DIM_U + k] = f[k];
    }
    sk->cell[sk->n] = c;
    sk->n += 1u;
    if (sk->n == TK_FEATURES_CHUNK) {
        tk_feat_flush_fp(sk);
    }
}
