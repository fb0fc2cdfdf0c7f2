/* Fixed C of a generated feature extractor emitted with a model, once per precision: the model's
 * own normalisation z = clamp((x - mean) * inv_std, -clip, clip), with its tables in that
 * precision (the float32 ones are the model's NAME_mean_f32 / NAME_inv_std_f32, so a
 * prenormalised float32 model sees what its own f32 path would).  Placeholders: see contract.h.
 *
 * Needs from the generated file: the model's statistics tk_feat_norm_mean_fp / _inv_std_fp /
 * _clip_fp.
 */
#include "contract.h"
extern const fp_real tk_feat_norm_mean_fp[GEN_DIM], tk_feat_norm_inv_std_fp[GEN_DIM], tk_feat_norm_clip_fp;
void tk_features_normalize_fp(fp_real *x, size_t n);
/* ---- copied into the generated file from here on ---- */
void tk_features_normalize_fp(fp_real *x, size_t n)
{
    size_t r, k;
    for (r = 0; r < n; ++r) {
        for (k = 0; k < GEN_DIM_U; ++k) {
            fp_real z = (x[r * GEN_DIM_U + k] - tk_feat_norm_mean_fp[k]) * tk_feat_norm_inv_std_fp[k];
            z = z > tk_feat_norm_clip_fp ? tk_feat_norm_clip_fp : z;
            z = z < -tk_feat_norm_clip_fp ? -tk_feat_norm_clip_fp : z;
            x[r * GEN_DIM_U + k] = z;
        }
    }
}
