/* Fixed C of a generated feature extractor emitted with a model that states a domain, once per
 * precision: whether a cell's features lie outside it, by the model's own test -- normalise as the
 * model does (normalize.c's tk_feat_z_fp), then the model's NAME_dom_lo/hi bounds (the same
 * literals) -- so that classify_scan finds the cells of a chunk the model flagged
 * NAME_OUT_OF_DOMAIN without one model call a cell.  Placeholders: see contract.h.
 *
 * Needs from the generated file: normalize.c (before it) and the model's bounds tk_feat_dom_lo_fp /
 * _hi_fp.
 */
#include "contract.h"
extern const fp_real tk_feat_dom_lo_fp[GEN_DIM], tk_feat_dom_hi_fp[GEN_DIM];
fp_real tk_feat_z_fp(fp_real x, size_t k);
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
        const fp_real z = tk_feat_z_fp(x[k], k);
#endif
        if (!(z >= tk_feat_dom_lo_fp[k] && z <= tk_feat_dom_hi_fp[k])) {
            return 1;
        }
    }
    return 0;
}
