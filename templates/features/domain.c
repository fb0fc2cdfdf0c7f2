/* Fixed C of a generated feature extractor emitted with a model that states a domain, once per
 * precision: whether a cell's features lie outside it, by the model's own test -- normalise as
 * normalize.c, then the model's NAME_dom_lo/hi bounds (the same literals) -- so that classify_scan
 * finds the cells of a chunk the model flagged NAME_OUT_OF_DOMAIN without one model call a cell.
 * Placeholders: see contract.h.
 *
 * Needs from the generated file: the model's statistics tk_feat_norm_mean_fp / _inv_std_fp / _clip_fp
 * and bounds tk_feat_dom_lo_fp / _hi_fp.
 */
#include "contract.h"
extern const fp_real tk_feat_norm_mean_fp[GEN_DIM], tk_feat_norm_inv_std_fp[GEN_DIM], tk_feat_norm_clip_fp;
extern const fp_real tk_feat_dom_lo_fp[GEN_DIM], tk_feat_dom_hi_fp[GEN_DIM];
/* ---- copied into the generated file from here on ---- */
/* 1 if some feature of the cell x [GEN_DIM] (normalised already under TK_FEATURES_CLASSIFY_NORMALIZE)
 * lies outside the model's domain. */
static int tk_feat_out_of_domain_fp(const fp_real *x)
{
    size_t k;
    for (k = 0; k < GEN_DIM_U; ++k) {
#ifdef TK_FEATURES_CLASSIFY_NORMALIZE
        const fp_real z = x[k];
#else
        fp_real z = (x[k] - tk_feat_norm_mean_fp[k]) * tk_feat_norm_inv_std_fp[k];
        z = z > tk_feat_norm_clip_fp ? tk_feat_norm_clip_fp : z;
        z = z < -tk_feat_norm_clip_fp ? -tk_feat_norm_clip_fp : z;
#endif
        if (!(z >= tk_feat_dom_lo_fp[k] && z <= tk_feat_dom_hi_fp[k])) {
            return 1;
        }
    }
    return 0;
}
