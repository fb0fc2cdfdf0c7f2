/* Fixed part of every generated C file with e^x or the model's block loops: whether it is built for
 * an in-order core without SIMD.  Placeholders: see contract.h.
 */
#include "contract.h"
#undef TK_SCALAR_CORE
/* ---- copied into the generated file from here on ---- */
/* 1 on an in-order core without SIMD (Cortex-M, but the M-profile vector extension): e^x's clamps,
 * the normalisation pass's row test, the model-domain test and the fitted-range test and clamp as
 * branches, fewer instructions there; 0 elsewhere: branch-free, so the compiler vectorises them.
 * Both give the same bits.  Defining TK_SCALAR_CORE to 0 or 1 overrides. */
#ifndef TK_SCALAR_CORE
#if defined(__ARM_ARCH_PROFILE) && __ARM_ARCH_PROFILE == 'M' && !defined(__ARM_FEATURE_MVE)
#define TK_SCALAR_CORE 1
#else
#define TK_SCALAR_CORE 0
#endif
#endif
