/* Fixed C of every generated feature extractor whose single-precision path needs it: the cube root.
 * It calls no libm function but sqrtf, so the float32 path gives the same bits on every core (no
 * libm's last-bit differences, no soft-float helper on a Cortex-M4F).  Placeholders: see contract.h.
 *
 * Needs: f32/log.c and the e^x of templates/runtime/exp.c (as tk_feat_exp_f32).
 */
#include "../contract.h"
float tk_feat_exp_f32(float x);
float tk_feat_log_f32(float v);
/* ---- copied into the generated file from here on ---- */
/* cbrt v for v >= 0 (0 below 1e-38), within 3e-7 relative: v = 2^(3q + r) m with m in [1, 2) and
 * r in {0, 1, 2}, cbrt v = 2^q e^(ln(2^r m) / 3), so the e^x and ln work on [0, 2.1) only. */
static float tk_feat_cbrt_f32(float v)
{
    union { float f; uint32_t u; } b, s;
    int32_t e, q;
    if (!(v > 1e-38f)) {
        return 0.0f;
    }
    b.f = v;
    e = (int32_t)(b.u >> 23) - 127;
    q = (e >= 0 ? e : e - 2) / 3;  /* floor(e / 3) */
    b.u = (b.u & 0x007fffffu) | ((uint32_t)(e - 3 * q + 127) << 23);
    s.u = (uint32_t)(q + 127) << 23;
    return tk_feat_exp_f32(tk_feat_log_f32(b.f) * 0.333333343f) * s.f;
}
