/* Fixed C of every generated feature extractor: the non-finite tests of the points' fields, as
 * integer bit tests that -ffast-math cannot fold away.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* Bit tests survive -ffast-math, where isfinite() may be folded to 1 (codegen.md 1.4). */
static int tk_feat_finite_f32(float v)
{
    union { float f; uint32_t u; } b;
    b.f = v;
    return (b.u & 0x7f800000u) != 0x7f800000u;
}

static int tk_feat_finite_f64(double v)
{
    union { double f; uint64_t u; } b;
    b.f = v;
    return (b.u & 0x7ff0000000000000u) != 0x7ff0000000000000u;
}
