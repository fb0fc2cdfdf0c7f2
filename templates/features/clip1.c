/* Fixed C of a generated feature extractor whose columns need it (angle, *_rad_corr): clamp to
 * [-1, 1] before acos, and of a correlation.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
static double tk_feat_clip1(double v)
{
    return v > 1.0 ? 1.0 : (v < -1.0 ? -1.0 : v);
}
