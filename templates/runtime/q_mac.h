/* Fixed C of every generated fixed-point model: the node sums' multiply-accumulate tk_mac, acc + c * x
 * (int64 acc, int32 c and x): SMLAL on Armv7-M (Cortex-M3, M4, M7), which a compiler given a constant c
 * would otherwise expand into shifts and adds; -DTK_NO_ASM: the portable C. Exact (no product or sum
 * can overflow: quant/model.py proves every range), so both give the same bits.
 * Placeholders: see contract.h.
 */
#include "contract_q.h"
/* ---- copied into the generated file from here on ---- */
#if (defined(__ARM_ARCH_7M__) || defined(__ARM_ARCH_7EM__)) && defined(__GNUC__) && !defined(TK_NO_ASM)
static int64_t tk_mac(int64_t acc, int32_t c, int32_t x)
{
    __asm__("smlal %Q0, %R0, %1, %2" : "+r"(acc) : "r"(c), "r"(x));
    return acc;
}
#else
static int64_t tk_mac(int64_t acc, int32_t c, int32_t x)
{
    return acc + (int64_t)c * x;
}
#endif
