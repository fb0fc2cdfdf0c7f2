/* Fixed C of a generated feature extractor emitted with a model: the model's own normalisation
 * z = clamp((x - mean) * inv_std, -clip, clip), in float64.  Placeholders: see contract.h.
 *
 * Needs from the generated file: the model's statistics tk_feat_norm_mean / _inv_std / _clip.
 */
#include "contract.h"
extern const double tk_feat_norm_mean[GEN_DIM], tk_feat_norm_inv_std[GEN_DIM], tk_feat_norm_clip;
/* ---- copied into the generated file from here on ---- */
void tk_features_normalize_f64(double *x, size_t n)
{
    size_t r, k;
    for (r = 0; r < n; ++r) {
        for (k = 0; k < GEN_DIM_U; ++k) {
            double z = (x[r * GEN_DIM_U + k] - tk_feat_norm_mean[k]) * tk_feat_norm_inv_std[k];
            z = z > tk_feat_norm_clip ? tk_feat_norm_clip : z;
            z = z < -tk_feat_norm_clip ? -tk_feat_norm_clip : z;
            x[r * GEN_DIM_U + k] = z;
        }
    }
}

void tk_features_normalize_f32(float *x, size_t n)
{
    size_t r, k;
    for (r = 0; r < n; ++r) {
        for (k = 0; k < GEN_DIM_U; ++k) {
            double z = ((double)x[r * GEN_DIM_U + k] - tk_feat_norm_mean[k]) * tk_feat_norm_inv_std[k];
            z = z > tk_feat_norm_clip ? tk_feat_norm_clip : z;
            z = z < -tk_feat_norm_clip ? -tk_feat_norm_clip : z;
            x[r * GEN_DIM_U + k] = (float)z;
        }
    }
}
