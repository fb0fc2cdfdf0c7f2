/* Fixed C of every generated feature extractor: the flat cell id of a point, bit-for-bit the
 * binning of grid.PolarGrid.cell_of (a fast polynomial path, recomputed exactly near a boundary).
 * Placeholders: see contract.h.
 *
 * Needs from the generated file: the grid constants and tk_feat_atan_poly (emit/features.py ATAN_POLY).
 */
#include "contract.h"
extern const double tk_feat_r_min, tk_feat_r_max, tk_feat_dr, tk_feat_dtheta, tk_feat_two_pi;
extern const double tk_feat_atan_poly[12];
/* ---- copied into the generated file from here on ---- */
/* Flat cell id (sector * rings + ring) of a finite point, or OUTSIDE.  The result is the one of
 * grid.PolarGrid.cell_of's float64 operations, floor((rho - r_min) / dr) and
 * floor(atan2(y, x) [+ 2 pi] / dtheta): a multiply by 1/dr and a polynomial atan2 give the
 * index, and a value that lands within the fast path's error bound (times 8) of a cell
 * boundary is recomputed with the exact operations, so boundaries fall the same way. */
static tk_feat_cell_t tk_feat_cell_of(double x, double y)
{
    const double rho = sqrt(x * x + y * y);
    double u, frac, ax, ay, t, s2, p, a;
    uint32_t ring, sector;
    if (!(rho > tk_feat_r_min && rho < tk_feat_r_max)) {
        return (tk_feat_cell_t)TK_FEATURES_OUTSIDE;
    }
    u = (rho - tk_feat_r_min) * GEN_INV_DR;
    ring = (uint32_t)u;
    frac = u - (double)ring;
    if (frac < GEN_RING_MARGIN_LO || frac > GEN_RING_MARGIN_HI) {
        ring = (uint32_t)floor((rho - tk_feat_r_min) / tk_feat_dr);
    }
    if (ring > GEN_LAST_RING_U) {
        ring = GEN_LAST_RING_U;
    }
    ax = fabs(x);
    ay = fabs(y);
    t = (ax < ay ? ax : ay) / (ax > ay ? ax : ay);
    s2 = t * t;
    {
        /* Estrin's scheme: the same polynomial with a short dependency chain */
        const double *c = tk_feat_atan_poly;
        const double s4 = s2 * s2, s8 = s4 * s4;
        const double r0 = (c[0] + c[1] * s2) + (c[2] + c[3] * s2) * s4;
        const double r1 = (c[4] + c[5] * s2) + (c[6] + c[7] * s2) * s4;
        const double r2 = (c[8] + c[9] * s2) + (c[10] + c[11] * s2) * s4;
        p = (r0 + r1 * s8) + r2 * (s8 * s8);
    }
    a = t * p;
    if (ay > ax) {
        a = GEN_HALF_PI - a;
    }
    if (x < 0.0) {
        a = GEN_PI - a;
    }
    if (y < 0.0) {
        a = tk_feat_two_pi - a;
    }
    u = a * GEN_INV_DTHETA;
    sector = (uint32_t)u;
    frac = u - (double)sector;
    if (frac < GEN_SECTOR_MARGIN_LO || frac > GEN_SECTOR_MARGIN_HI) {
        double phi = atan2(y, x);
        if (phi < 0.0) {
            phi += tk_feat_two_pi;
        }
        sector = (uint32_t)floor(phi / tk_feat_dtheta);
    }
    if (sector >= GEN_SECTORS_U) {
        sector -= GEN_SECTORS_U;
    }
    return (tk_feat_cell_t)(sector * GEN_RINGS_U + ring);
}
