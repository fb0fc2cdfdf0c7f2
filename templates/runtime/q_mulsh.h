/* Fixed C of a generated fixed-point model whose kernels have a 64-bit multiply and shift (the sine
 * core's Horner steps): tk_mulsh, (a * b + r) >> s in 64 bits (its result fits int32: quant/ops.py
 * proves every range), one function so that a size-optimised build keeps one copy.
 * Placeholders: see contract.h.
 */
#include "contract_q.h"
/* ---- copied into the generated file from here on ---- */
/* (a * b + r) >> s in 64 bits, the kernels' wide step (its result fits int32); never inlined in the
 * compact build, where one copy of it is smaller than its expansion at every use */
#if defined(TK_COMPACT) && defined(__GNUC__)
__attribute__((noinline))
#endif
static int32_t tk_mulsh(int32_t a, int32_t b, int64_t r, unsigned s)
{
    return (int32_t)(((int64_t)a * b + r) >> s);
}
