/* Fixed C of a generated feature extractor whose columns need it (angle, *_rad_corr), once per
 * precision that uses it: clamp to [-1, 1] before acos, and of a correlation.  Placeholders: see
 * contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
static fp_real tk_feat_clip1_fp(fp_real v)
{
    return v > REAL_ONE ? REAL_ONE : (v < -REAL_ONE ? -REAL_ONE : v);
}
