/* Fixed C of a generated fixed-point model with scalings, wide products or Horner steps (quant/ops.py
 * MulHi): tk_mulhi, the floored high word of a 32 x 32-bit product shifted right by s more -- one
 * SMULL (Armv7-M) or SMMUL (Armv7E-M), and an ASR. Exact (the operands are int32), so every compiler
 * gives the same bits.  Placeholders: see contract.h.
 */
#include "contract_q.h"
/* ---- copied into the generated file from here on ---- */
/* (a * b) >> (32 + s): never inlined in the compact build */
#if defined(TK_COMPACT) && defined(__GNUC__)
__attribute__((noinline))
#endif
static int32_t tk_mulhi(int32_t a, int32_t b, unsigned s)
{
    return (int32_t)(((int64_t)a * b) >> (32u + s));
}
