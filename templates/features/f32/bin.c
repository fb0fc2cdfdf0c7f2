/* Fixed C of every generated feature extractor: the single-precision binning, the two O(n)
 * passes of bin.c in float32 with the scene's moments summed in blocks.  Placeholders: see
 * contract.h.
 *
 * Needs: workspace.c (tk_feat_ws), f32/cell_of.c and eig3.c (their functions), and from the
 * generated file tk_feat_field_limit (emit/features.py field_limits: each field's bound as the
 * magnitude bits shifted left by one).
 */
#include "../workspace.c"
uint32_t tk_feat_cell_of_f32(float x, float y, float r2);
void tk_feat_scene_normal_f32(const float cov_sum[6], size_t n, float s[3]);
extern const uint32_t tk_feat_field_limit[GEN_STRIDE];
/* ---- copied into the generated file from here on ---- */
/* 1 when every field of point p is finite and below its single-precision bound (|x|, |y|, |z| <
 * 2^20 m, a channel < 2^20 of its full scale): an integer test of each field's magnitude bits,
 * which -ffast-math cannot fold away.  Beyond the bound a point is skipped like a NaN point, so
 * that no sum of squares, no eigenvalue product and no feature can overflow float32. */
static int tk_feat_point_ok_f32(const float *p, int first)
{
    int ok = 1, k;
    for (k = first; k < GEN_STRIDE; ++k) {
        union { float f; uint32_t u; } b;
        b.f = p[k];
        ok &= (b.u << 1) < tk_feat_field_limit[k];
    }
    return ok;
}

/* Two O(n) passes, as bin.c: each point's cell id and the counts, with the scene's first and
 * second moments about its first usable point (sums of GEN_SUM_BLOCK_U usable points at a time, so
 * a long scan keeps float32's relative accuracy and the skipped points change no bit); then the
 * counting sort of the point indices by
 * cell.  A point in (or a float32 error beyond) the annulus has finite, bounded x and y, so only
 * its other fields are tested there.  Returns the scene normal in s. */
static void tk_feat_bin_f32(const float *pts, size_t n, tk_feat_ws w, tk_features_scan_stats *st, float s[3])
{
    float total[9] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f}, cov[6], m[3];
    float x0 = 0.0f, y0 = 0.0f, z0 = 0.0f;
    size_t i, n_finite = 0;
    uint32_t c;
    for (c = 0; c <= GEN_CELLS_U; ++c) {
        w.start[c] = 0u;
    }
    for (i = 0; i < n; ++i) {
        if (tk_feat_point_ok_f32(pts + i * GEN_STRIDE_U, 0)) {
            x0 = pts[i * GEN_STRIDE_U];
            y0 = pts[i * GEN_STRIDE_U + 1u];
            z0 = pts[i * GEN_STRIDE_U + 2u];
            break;
        }
    }
    for (i = 0; i < n;) {
        float sx = 0.0f, sy = 0.0f, sz = 0.0f, sxx = 0.0f, sxy = 0.0f, sxz = 0.0f, syy = 0.0f, syz = 0.0f, szz = 0.0f;
        uint32_t summed = 0u;
        for (; i < n && summed < GEN_SUM_BLOCK_U; ++i) {
            const float *p = pts + i * GEN_STRIDE_U;
            const float x = p[0], y = p[1], z = p[2];
            const float r2 = x * x + y * y;
            float dx, dy, dz;
            if (r2 > GEN_R_LO2_F32 && r2 < GEN_R_HI2_F32 && tk_feat_point_ok_f32(p, 2)
                && (c = tk_feat_cell_of_f32(x, y, r2)) != TK_FEATURES_OUTSIDE) {
                w.cell[i] = (tk_feat_cell_t)c;
                w.start[c + 1u] += 1u;
            } else if (tk_feat_point_ok_f32(p, 0)) {
                w.cell[i] = (tk_feat_cell_t)TK_FEATURES_OUTSIDE;
                st->n_outside += 1u;
            } else {
                w.cell[i] = (tk_feat_cell_t)TK_FEATURES_NONFINITE;
                st->n_nonfinite += 1u;
                continue;
            }
            summed += 1u;
            dx = x - x0;
            dy = y - y0;
            dz = z - z0;
            sx += dx;
            sy += dy;
            sz += dz;
            sxx += dx * dx;
            sxy += dx * dy;
            sxz += dx * dz;
            syy += dy * dy;
            syz += dy * dz;
            szz += dz * dz;
        }
        total[0] += sx; total[1] += sy; total[2] += sz;
        total[3] += sxx; total[4] += sxy; total[5] += sxz; total[6] += syy; total[7] += syz; total[8] += szz;
    }
    n_finite = n - st->n_nonfinite;
    st->n_binned = n_finite - st->n_outside;
    for (c = 1; c <= GEN_CELLS_U; ++c) {
        w.start[c] += w.start[c - 1u];
    }
    /* after the scatter, start[c] is the end of cell c (= the start of cell c + 1) */
    for (i = 0; i < n; ++i) {
        const tk_feat_cell_t cell = w.cell[i];
        if (cell < (tk_feat_cell_t)TK_FEATURES_OUTSIDE) {
            w.order[w.start[cell]] = (uint32_t)i;
            w.start[cell] += 1u;
        }
    }
    /* centred sums from the shifted ones: sum d d^T - n m m^T, m the mean offset */
    for (c = 0; c < 3u; ++c) {
        m[c] = n_finite > 0u ? total[c] / (float)n_finite : 0.0f;
    }
    cov[0] = total[3] - total[0] * m[0];
    cov[1] = total[4] - total[0] * m[1];
    cov[2] = total[5] - total[0] * m[2];
    cov[3] = total[6] - total[1] * m[1];
    cov[4] = total[7] - total[1] * m[2];
    cov[5] = total[8] - total[2] * m[2];
    tk_feat_scene_normal_f32(cov, n_finite, s);
}
