/* Fixed C of every generated feature extractor whose single-precision path needs it: a float widened to double.
 * It calls no libm function but sqrtf, so the float32 path gives the same bits on every core (no
 * libm's last-bit differences, no soft-float helper on a Cortex-M4F).  Placeholders: see contract.h.
 */
#include "../contract.h"
/* ---- copied into the generated file from here on ---- */
/* A float as the double of the same value, by its bits (what (double)v gives; a Cortex-M4F
 * would call the soft-float __aeabi_f2d for the cast).  NaN and Inf keep their class. */
static double tk_feat_widen(float v)
{
    union { float f; uint32_t u; } b;
    union { double f; uint64_t u; } d;
    uint64_t sign, mant;
    uint32_t exp;
    b.f = v;
    sign = (uint64_t)(b.u >> 31) << 63;
    exp = (b.u >> 23) & 0xffu;
    mant = (uint64_t)(b.u & 0x007fffffu);
    if (exp == 0xffu) {
        d.u = sign | 0x7ff0000000000000u | (mant << 29);
    } else if (exp != 0u) {
        d.u = sign | ((uint64_t)(exp + 896u) << 52) | (mant << 29);
    } else if (mant == 0u) {
        d.u = sign;
    } else {
        /* subnormal: normalise the mantissa */
        uint32_t e = 897u;
        while ((mant & 0x00800000u) == 0u) {
            mant <<= 1;
            e -= 1u;
        }
        d.u = sign | ((uint64_t)e << 52) | ((mant & 0x007fffffu) << 29);
    }
    return d.f;
}
