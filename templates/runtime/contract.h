/* Lint stand-in for a generated model NAME.c around the fixed fragments in templates/runtime/.
 * Never copied into generated code: each fragment includes it so that it compiles on its own,
 *   cc -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -c FRAGMENT.c
 * (add -DLINT_F64 for the double flavour; tests/test_fixed_c.py does both with gcc and clang).
 *
 * A fragment is C whose placeholders emit/env.py (fixed_c) replaces, identifier by identifier,
 * when a template includes it (everything after the "copied into the generated file" line):
 *   tk_x, TK_X     the --name prefix: travkan_lite_x, TRAVKAN_LITE_X (tk alone: the name)
 *   a _fp part     the precision: tk_cell_fp -> travkan_lite_cell_f32 (once per precision)
 *   fp_x, REAL_X   the precision's type, libm function and literals (emit/c.py Precision.tokens)
 *   GEN_X          a literal fixed at generation time (the emitter's token table)
 * An fp_, REAL_ or GEN_ placeholder without a value is an error at generation time. Here the
 * placeholders are macros with float32 (or -DLINT_F64 float64) stand-in values, TK_ macros
 * stand in for the generated header, and each fragment's own prelude (before that line) declares
 * what it needs from the generated code around it; where a _fp name meets a name spelled with
 * both precisions, the prelude maps it as the renderer would.
 */
#ifndef TK_RUNTIME_CONTRACT_H
#define TK_RUNTIME_CONTRACT_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* a fragment's static functions are called by the generated code around it, absent here */
#pragma GCC diagnostic ignored "-Wunused-function"

#ifdef LINT_F64
typedef double fp_real;
typedef uint64_t fp_bits;
#define fp_exp exp
#define REAL_ZERO 0.0
#define REAL_ONE 1.0
#define REAL_CLIP 5.0
#define REAL_EXP_MASK 0x7ff0000000000000u
#define REAL_MANT_MASK 0x000fffffffffffffu
#define REAL_SIGN_SHIFT 63
#define REAL_ABS_MASK 0x7fffffffffffffffu
#define REAL_CLIP_BITS 0x4014000000000000u
#else
typedef float fp_real;
typedef uint32_t fp_bits;
#define fp_exp expf
#define REAL_ZERO 0.0f
#define REAL_ONE 1.0f
#define REAL_CLIP 5.0f
#define REAL_EXP_MASK 0x7f800000u
#define REAL_MANT_MASK 0x007fffffu
#define REAL_SIGN_SHIFT 31
#define REAL_ABS_MASK 0x7fffffffu
#define REAL_CLIP_BITS 0x40a00000u
#endif

/* from the generated NAME.h and the top of NAME.c */
#define TK_RESTRICT restrict
#define TK_N_IN 5
#define TK_N_OUT 2
#include "api.h"
#define TK_CLIPPED_OR_NONFINITE (TK_NONFINITE_INPUT | TK_INPUT_CLIPPED)
#define TK_BLOCK 4u
#define TK_ROW_NAN 256
#ifndef TK_SCALAR_CORE
#define TK_SCALAR_CORE 0
#endif

#endif
