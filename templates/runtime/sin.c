/* Fixed C of every float32 formula whose sine or cosine argument is proven to lie in [-1024, 1024]
 * (emit/plan.py bounds it over the edge's fitted range; the printer uses libm's sinf elsewhere):
 * sin x and cos x (tk_sin_f32(x, 0u) and tk_sin_f32(x, 1u)) with no branch and no libm call, so that gcc vectorises the block loops they are
 * inlined into and a Cortex-M build links no sinf.  Cody-Waite reduction x = k pi/2 + r with
 * k = round(x 2/pi), |k| <= 652: pi/2 split into two 14-bit parts (k times each is exact) and a
 * float32 tail, the reduced argument carried as a sum h + l; then sin r and cos r by minimax
 * polynomials of degree 7 and 8 on |r| <= pi/4 (1 + 2^-10) (scripts/sin_coefficients.py fits
 * them and the split, R = 1024), cos with its leading 1 - r^2/2 compensated; the quadrant picks
 * and signs the result by bit selects.  Within 0.97 ulp of sin x and of cos x on every float of
 * [-1024, 1024] (pytest -m slow tests/test_sin_f32.py), sin x = x below 2^-12 (keeping -0's sign);
 * NaN for NaN, +-Inf and |x| > 1024, so that an argument outside the proven range shows as NaN
 * rather than as a silently wrong value.  The range test compares bits (NaN and Inf included), and
 * k comes from a conversion: see exp.c on float ternaries under gcc -ftrapping-math.
 * Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* sin(x + q pi/2): sin x for q = 0, cos x for q = 1 (the generated formulas pass a constant) */
static inline float tk_sin_f32(float x, uint32_t q)
{
    union {
        float f;
        uint32_t u;
    } v, s, c, y;
    uint32_t outside;
    uint32_t tiny;
    uint32_t quadrant;
    uint32_t odd;
    int32_t k;
    float n;
    float a;
    float b;
    float h;
    float l;
    float t;
    float h2;
    float hz;
    float w;
    v.f = x;
    /* |x| > 1024, Inf or NaN: reduced as 0 (the conversion below stays defined), returned as NaN */
    outside = 0u - (uint32_t)((v.u & 0x7fffffffu) > 0x44800000u);
    /* sin, |x| < 2^-12: sin x rounds to x, and x keeps the sign of -0 that the reduction's sums lose */
    tiny = 0u - (uint32_t)((q == 0u) & ((v.u & 0x7fffffffu) < 0x39800000u));
    v.u &= ~outside;
    /* k = round(x 2/pi): the sum is positive on [-1024, 1024], so the conversion floors it */
    k = (int32_t)(v.f * 0.636619772f + 652.5f) - 652;
    n = (float)k;
    a = v.f - n * 1.5708008f;
    b = n * -4.454516e-06f;
    h = a - b;
    l = ((a - h) - b) - n * 6.0771006e-11f;
    t = h + l;
    l = l - (t - h);
    h = t;
    h2 = h * h;
    s.f = h + (h * (h2 * (-0.16666655f + h2 * (0.008332157f + h2 * -0.00019514647f))) + l);
    hz = 0.5f * h2;
    w = 1.0f - hz;
    c.f = w + (((1.0f - w) - hz) + (h2 * h2 * (0.041666646f + h2 * (-0.001388731f + h2 * 2.4432431e-05f)) - h * l));
    /* quadrant 0..3 of x + q pi/2: sin r, cos r, -sin r, -cos r */
    quadrant = (uint32_t)k + q;
    odd = 0u - (quadrant & 1u);
    y.u = ((s.u & ~odd) | (c.u & odd)) ^ ((quadrant & 2u) << 30);
    y.u = (y.u & ~(outside | tiny)) | (0x7fc00000u & outside) | (v.u & tiny);
    return y.f;
}
