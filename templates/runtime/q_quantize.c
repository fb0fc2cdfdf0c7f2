/* Fixed C of every generated fixed-point model built with -DTK_WITH_FLOAT_HELPERS: raw features ->
 * zq codes. z = (x - mean) * inv_std in float32 (the float32 model's own normalisation, so the two
 * see the same z), clipped to +-clip (TK_INPUT_CLIPPED), scaled by 2^TK_IN_FRAC (exact) and rounded
 * half away from zero (exact: |z * 2^TK_IN_FRAC| < 2^15, so adding 0.5 rounds nothing). A NaN or
 * +-Inf input becomes TK_ZQ_NONFINITE (TK_NONFINITE_INPUT): that cell's margin is 0 and it is never
 * traversable. Returns the flags OR-ed over the batch.  Placeholders: see contract.h.
 *
 * Needs from the generated file: tk_mean_q / tk_inv_std_q [TK_N_IN] (float32), GEN_CLIP (the clip)
 * and GEN_SCALE (2^TK_IN_FRAC) as float32 literals.
 */
#include "contract_q.h"
#define GEN_CLIP 5.0f
#define GEN_SCALE 4096.0f
extern const float tk_mean_q[TK_N_IN];
extern const float tk_inv_std_q[TK_N_IN];
/* ---- copied into the generated file from here on ---- */
int tk_quantize_f32(const float *TK_RESTRICT x, int16_t *TK_RESTRICT zq, size_t n)
{
    int flags = 0;
    size_t c;
    size_t i;
    for (c = 0; c < n; ++c) {
        for (i = 0; i < TK_N_IN; ++i) {
            union {
                float value;
                uint32_t bits;
            } u;
            float z;
            float q;
            u.value = x[c * TK_N_IN + i];
            if ((u.bits & 0x7f800000u) == 0x7f800000u) {
                zq[c * TK_N_IN + i] = TK_ZQ_NONFINITE;
                flags |= TK_NONFINITE_INPUT;
                continue;
            }
            z = (u.value - tk_mean_q[i]) * tk_inv_std_q[i];
            if (z > GEN_CLIP) {
                z = GEN_CLIP;
                flags |= TK_INPUT_CLIPPED;
            } else if (z < -GEN_CLIP) {
                z = -GEN_CLIP;
                flags |= TK_INPUT_CLIPPED;
            }
            q = z * GEN_SCALE;
            zq[c * TK_N_IN + i] = (int16_t)(q >= 0.0f ? (int32_t)(q + 0.5f) : -(int32_t)(0.5f - q));
        }
    }
    return flags;
}
