/* Fixed C of every generated feature extractor: the float64 path's non-finite test of the points'
 * fields, an integer bit test that -ffast-math cannot fold away (the float32 path's test, with
 * its bound, is f32/bin.c's).  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* Bit tests survive -ffast-math, where isfinite() may be folded to 1 (codegen.md 1.4). */
static int tk_feat_finite_f64(double v)
{
    union { double f; uint64_t u; } b;
    b.f = v;
    return (b.u & 0x7ff0000000000000u) != 0x7ff0000000000000u;
}
