/* Fixed C of every generated feature extractor: the flat cell id of a point in single precision,
 * with no atan2 and one division: the ring from sqrtf, the sector from a pseudo-angle and a
 * table, and an exact decision (float32 head-and-tail arithmetic) for the rare point that lands
 * within the float32 error of a boundary, so the cells are grid.py's.  Placeholders: see
 * contract.h.
 *
 * Needs from the generated file (emit/features.py sector_table, ring_boundaries): for each of the
 * GEN_SECTOR_BINS_U + 1 bins of each quadrant's pseudo-angle, the sector at its start and the
 * pseudo-angle of the one sector boundary inside it (2.0f where none); each sector boundary's
 * direction and each ring boundary's squared radius as float32 head and tail.
 */
#include "../contract.h"
extern const uint16_t tk_feat_sector_base[4u * (GEN_SECTOR_BINS_U + 1u)];
extern const float tk_feat_sector_edge[4u * (GEN_SECTOR_BINS_U + 1u)];
extern const float tk_feat_sector_boundary[4u * GEN_SECTORS_U];
extern const float tk_feat_ring_boundary[2u * (GEN_RINGS_U + 1u)];
/* ---- copied into the generated file from here on ---- */
/* a * b = *hi + *lo exactly (Dekker's product with Veltkamp's split; no FMA needed, |a|, |b| < 2^20) */
static void tk_feat_two_product(float a, float b, float *hi, float *lo)
{
    const float ca = 4097.0f * a, cb = 4097.0f * b;
    const float ah = ca - (ca - a), bh = cb - (cb - b);
    const float al = a - ah, bl = b - bh;
    *hi = a * b;
    *lo = ((ah * bh - *hi) + ah * bl + al * bh) + al * bl;
}

/* x^2 + y^2 >= R_k^2 (ring boundary k; for k = 0, the annulus' open inner edge, >), to ~2^-45 */
static int tk_feat_past_ring(float x, float y, int32_t k)
{
    const float *r = tk_feat_ring_boundary + 2 * k;
    float xh, xl, yh, yl, s, e, d;
    tk_feat_two_product(x, x, &xh, &xl);
    tk_feat_two_product(y, y, &yh, &yl);
    s = xh + yh;
    e = (xh - (s - (s - xh))) + (yh - (s - xh));  /* s + e = xh + yh exactly */
    d = (s - r[0]) + ((xl + yl + e) - r[1]);
    return k == 0 ? d > 0.0f : d >= 0.0f;
}

/* The point is at or past sector boundary k (the angle k * dtheta): cross(b_k, p) >= 0, to ~2^-45 */
static int tk_feat_past_sector(float x, float y, uint32_t k)
{
    const float *b = tk_feat_sector_boundary + 4u * k;
    float p1, e1, p2, e2;
    tk_feat_two_product(b[0], y, &p1, &e1);
    tk_feat_two_product(b[2], x, &p2, &e2);
    return (p1 - p2) + ((e1 - e2) + (b[1] * y - b[3] * x)) >= 0.0f;
}

/* Cell id (sector * rings + ring) of a point with r2 = x^2 + y^2 near the annulus, or OUTSIDE.
 * Quadrants are half-open (Q0: x > 0, y >= 0; Q1: x <= 0, y > 0; Q2: x < 0, y <= 0; Q3: x >= 0,
 * y < 0), so an axis belongs to the quadrant it starts; the pseudo-angle |y| / (|x| + |y|) or
 * |x| / (|x| + |y|) grows from 0 to 1 through each. */
static uint32_t tk_feat_cell_of_f32(float x, float y, float r2)
{
    const float ax = fabsf(x), ay = fabsf(y);
    const float u = (sqrtf(r2) - GEN_R_MIN_F32) * GEN_INV_DR_F32;  /* > -1/2: r2 is near the annulus */
    int32_t ring = (int32_t)u;
    uint32_t quadrant, bin, sector;
    float frac, d;
    if (fabsf((u - (float)ring) - 0.5f) > 0.5f - GEN_RING_TOL_F32) {
        /* within the tolerance of boundary k (below u: ring; above: ring + 1; u < 0 truncates to 0) */
        const int32_t k = u - (float)ring > 0.5f ? ring + 1 : (u < 0.0f ? 0 : ring);
        ring = tk_feat_past_ring(x, y, k) ? k : k - 1;
    }
    if (ring < 0 || ring >= GEN_RINGS_I) {
        return TK_FEATURES_OUTSIDE;
    }
    if (y < 0.0f) {
        quadrant = x < 0.0f ? 2u : 3u;
    } else {
        quadrant = x > 0.0f ? 0u : (y > 0.0f ? 1u : 2u);
    }
    frac = ((quadrant & 1u) != 0u ? ax : ay) / (ax + ay);
    bin = quadrant * (GEN_SECTOR_BINS_U + 1u) + (uint32_t)(frac * (float)GEN_SECTOR_BINS_U + 0.5f);
    sector = tk_feat_sector_base[bin];
    d = frac - tk_feat_sector_edge[bin];
    if (fabsf(d) < GEN_SECTOR_TOL_F32) {
        sector += (uint32_t)tk_feat_past_sector(x, y, sector + 1u);
    } else {
        sector += (uint32_t)(d >= 0.0f);
    }
    return sector * GEN_RINGS_U + (uint32_t)ring;
}
