/* Fixed C of every float32 formula that uses exp (Gaussian, exponential and tanh edges): e^x with
 * no branch and no libm call, so that gcc vectorises the block loops it is inlined into and a
 * Cortex-M build links no expf.  Cody-Waite reduction x = k ln2 + r, |r| <= ln2/2 (ln2 split into
 * a 16-bit head, exact times any |k| <= 128, and a tail); e^r by a degree-6 polynomial fitted by
 * scripts/exp_coefficients.py; 2^k written into the exponent field.  Within 1.17 ulp of e^x on
 * [-86.6, 88.7] (tests/test_exp_f32.py), +Inf above (as libm), 0 below (where libm's result is
 * under 2^-125), NaN for NaN.  The clamps are bit selects and k comes from a conversion, not from
 * the 1.5 * 2^23 rounding trick: a float ternary keeps gcc -ftrapping-math from vectorising, and
 * the trick would not survive reassociation; on a core without SIMD (TK_SCALAR_CORE, scalar_core.h)
 * the ternary is what runs, the same bits in fewer instructions.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
static inline float tk_exp_f32(float x)
{
    const union {
        float f;
        uint32_t u;
    } lo = {-88.0f}, hi = {89.0f};
    union {
        float f;
        uint32_t u;
    } v, s;
    uint32_t below;
    uint32_t above;
    int32_t k;
    float n;
    float r;
    float p;
#if TK_SCALAR_CORE
    /* the same clamps as a branch, fewer instructions on an in-order core (NaN stays NaN) */
    v.f = x < -88.0f ? lo.f : (x > 89.0f ? hi.f : x);
    (void)below;
    (void)above;
#else
    v.f = x;
    below = 0u - (uint32_t)(x < -88.0f);
    above = 0u - (uint32_t)(x > 89.0f);
    v.u = (v.u & ~(below | above)) | (lo.u & below) | (hi.u & above);
#endif
    /* k = round(x / ln2): the sum is positive on [-88, 89], so the conversion floors it */
    k = (int32_t)(v.f * 1.44269504f + 128.5f) - 128;
    n = (float)k;
    r = (v.f - n * 0.693145752f) - n * 1.42860677e-6f;
    p = 1.0f + r * (1.0f + r * (0.49999988f + r * (0.16666518f + r * (0.041669533f + r * (0.008368916f
        + r * 0.0013751407f)))));
    /* 2^(k-1) in the exponent bits (0 for k < -125), times 2: k = 128 stays finite up to FLT_MAX */
    s.u = ((uint32_t)(k + 126) << 23) & (0u - (uint32_t)(k >= -125));
    return (p * s.f) * 2.0f;
}
