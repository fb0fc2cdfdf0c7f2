/* Lint stand-in for a generated fixed-point model NAME.c (emit/integer.py, templates/model_q.c.j2)
 * around the fixed fragments q_*.c / q_*.h here. Never copied into generated code: each fragment
 * includes it so that it compiles on its own with the strict flags (tests/test_fixed_c.py); the
 * placeholders are those of contract.h (tk_/TK_ become the --name prefix).
 */
#ifndef TK_RUNTIME_CONTRACT_Q_H
#define TK_RUNTIME_CONTRACT_Q_H

#include <stddef.h>
#include <stdint.h>

/* a fragment's static functions are called by the generated code around it, absent here */
#pragma GCC diagnostic ignored "-Wunused-function"

/* from the generated NAME.h and the top of NAME.c */
#define TK_RESTRICT restrict
#define TK_N_IN 5
#define TK_IN_FRAC 12
#define TK_OUT_FRAC 24
#define TK_CLIP_Q 20480
#define TK_THRESHOLD_Q 0
#define TK_OOD_UNKNOWN 1
#define TK_ZQ_NONFINITE -32768
#define TK_OK 0
#define TK_NONFINITE_INPUT 1
#define TK_OUT_OF_GRID 2
#define TK_INPUT_CLIPPED 4
#define TK_OUT_OF_DOMAIN 8
#define TK_UNDECIDED (TK_NONFINITE_INPUT | (TK_OOD_UNKNOWN ? TK_OUT_OF_DOMAIN : 0))
int tk_q_batch(const int16_t *zq, int32_t *margin_q, size_t n);
int tk_classify_q_batch(const int16_t *zq, unsigned char *traversable, size_t n);
int tk_quantize_f32(const float *x, int16_t *zq, size_t n);
const char *tk_info(void);

#endif
