/* Fixed C of every generated feature extractor whose single-precision path needs it: ln v.
 * It calls no libm function but sqrtf, so the float32 path gives the same bits on every core (no
 * libm's last-bit differences, no soft-float helper on a Cortex-M4F).  Placeholders: see contract.h.
 *
 * Coefficients: scripts/f32_math_coefficients.py; error: tests/test_cfeatures_f32.py.
 */
#include "../contract.h"
/* ---- copied into the generated file from here on ---- */
/* ln v for v > 0 (below FLT_MIN: ln FLT_MIN), within 2 ulp: v = 2^e m with m in [sqrt(1/2),
 * sqrt(2)), ln m = 2 atanh(s) = s (2 + z P(z)), s = (m - 1) / (m + 1), z = s^2 (|s| <= 0.1716). */
static float tk_feat_log_f32(float v)
{
    union { float f; uint32_t u; } b, m;
    uint32_t mant, up;
    float e, f, s, z, p;
    b.f = v > 1.17549435e-38f ? v : 1.17549435e-38f;
    mant = b.u & 0x007fffffu;
    up = (uint32_t)(mant >= 0x003504f3u);  /* m >= sqrt(2): use m / 2 and e + 1 */
    m.u = (mant | 0x3f800000u) - (up << 23);
    e = (float)((int32_t)(b.u >> 23) - 127 + (int32_t)up);
    f = m.f - 1.0f;
    s = f / (f + 2.0f);
    z = s * s;
    p = (0.2918387f * z + 0.40003362f) * z + 0.6666658f;
    return (e * 0.693145752f + (2.0f * s + s * (z * p))) + e * 1.42860677e-6f;
}
