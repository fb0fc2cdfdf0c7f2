/* Fixed C of a generated fixed-point model with int16 x int16 terms (the unrolled sums pair them):
 * tk_dual, acc + c0 * a + c1 * b for int16 values a, b (in int32 variables) and int16 coefficients
 * c0, c1 -- one SMLALD (the ACLE intrinsic __smlald, a 64-bit accumulate) on Armv7E-M (Cortex-M4,
 * M7: __ARM_FEATURE_DSP), two tk_mac elsewhere or with -DTK_NO_DSP; the same bits either way.
 * The compact build's sums are all tk_mac.  Placeholders: see contract.h.
 */
#include "contract_q.h"
int64_t tk_mac(int64_t acc, int32_t c, int32_t x);
/* ---- copied into the generated file from here on ---- */
#ifndef TK_COMPACT
#if defined(__ARM_FEATURE_DSP) && defined(__ARM_FEATURE_SIMD32) && defined(__GNUC__) && !defined(TK_NO_DSP)
#include <arm_acle.h>
static int64_t tk_dual(int64_t acc, int32_t a, int32_t b, int32_t c0, int32_t c1)
{
    return __smlald((int16x2_t)((uint32_t)(uint16_t)a | ((uint32_t)(uint16_t)b << 16)),
                    (int16x2_t)((uint32_t)(uint16_t)c0 | ((uint32_t)(uint16_t)c1 << 16)), acc);
}
#else
static int64_t tk_dual(int64_t acc, int32_t a, int32_t b, int32_t c0, int32_t c1)
{
    return tk_mac(tk_mac(acc, c0, a), c1, b);
}
#endif
#endif
