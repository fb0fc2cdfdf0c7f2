/* Fixed C of a generated feature extractor with the angle column: the float64 path's angle of the
 * normal to the vertical, acos(nz) as features.py computes it.  Placeholders: see contract.h.
 *
 * Needs: clip1.c (its float64 function).
 */
#include "contract.h"
double tk_feat_clip1_f64(double v);
/* ---- copied into the generated file from here on ---- */
static double tk_feat_angle_f64(double nx, double ny, double nz)
{
    (void)nx;
    (void)ny;
    return acos(tk_feat_clip1_f64(nz));
}
