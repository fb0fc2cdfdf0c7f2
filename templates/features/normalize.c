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
/* Feature k's normalised value: the model's z, as its own normalisation computes it. */
static fp_real tk_feat_z_fp(fp_real x, size_t k)
{
    fp_real z = (x - tk_feat_norm_mean_fp[k]) * tk_feat_norm_inv_std_fp[k];
    z = z > tk_feat_norm_clip_fp ? tk_feat_norm_clip_fp : z;
    return z < -tk_feat_norm_clip_fp ? -tk_feat_norm_clip_fp : z;
}

void tk_features_normalize_fp(fp_real *x, size_t n)
{
    size_t r, k;
    for (r = 0; r < n; ++r) {
        for (k = 0; k < GEN_DIM_U; ++k) {
            x[r * GEN_DIM_U + k] = tk_feat_z_fp(x[r * GEN_DIM_U + k], k);
        }
    }
}
