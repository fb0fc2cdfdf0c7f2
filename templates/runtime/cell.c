/* Fixed C of every generated model, once per precision: the input policy (NaN -> logits 0 and
 * TK_NONFINITE_INPUT; +-Inf and large values clipped to +-REAL_CLIP with TK_INPUT_CLIPPED; the
 * non-finite test is an integer bit test, so -ffast-math cannot fold it away), the normalisation
 * z = (x - mean) * inv_std, and the public entry points (one cell, a row-major batch, and
 * prenormalised input).  Cells go through the layers in blocks of TK_BLOCK, feature-major, so the
 * compiler vectorises across cells; a block's inputs are normalised in one branch-free pass, and
 * only a row with a non-finite or clipped input takes the exact per-row policy again.
 * Placeholders: see contract.h.
 *
 * Needs from the generated file: the tables tk_mean_fp / tk_inv_std_fp [TK_N_IN] and
 * tk_forward_fp (a block of normalised inputs -> logits through every layer, feature-major, the
 * inputs clamped in place where a layer needs it; ORs TK_OUT_OF_DOMAIN and TK_OUT_OF_GRID into
 * flags[c]).
 */
#include "contract.h"
#ifdef LINT_F64 /* as the _fp rule renders them, so api.h's prototypes check the definitions */
#define tk_fp tk_f64
#define tk_fp_batch tk_f64_batch
#define tk_fp_prenormalized tk_f64_prenormalized
#else
#define tk_fp tk_f32
#define tk_fp_batch tk_f32_batch
#define tk_fp_prenormalized tk_f32_prenormalized
#endif
extern const fp_real tk_mean_fp[TK_N_IN];
extern const fp_real tk_inv_std_fp[TK_N_IN];
void tk_forward_fp(fp_real *TK_RESTRICT z, fp_real *TK_RESTRICT y, int *TK_RESTRICT flags);
/* ---- copied into the generated file from here on ---- */
/* The exact policy for row x, into column c of the block z: its flags, or TK_ROW_NAN (column 0). */
static int tk_row_fp(const fp_real *TK_RESTRICT x, fp_real *TK_RESTRICT z, size_t c)
{
    int flags = 0;
    size_t i;
    size_t j;
    for (i = 0; i < TK_N_IN; ++i) {
        union {
            fp_real value;
            fp_bits bits;
        } u;
        u.value = x[i];
        if ((u.bits & REAL_EXP_MASK) == REAL_EXP_MASK) {
            if ((u.bits & REAL_MANT_MASK) != 0u) {
                for (j = 0; j < TK_N_IN; ++j) {
                    z[j * TK_BLOCK + c] = REAL_ZERO;
                }
                return TK_ROW_NAN;
            }
            flags |= TK_CLIPPED_OR_NONFINITE;
            z[i * TK_BLOCK + c] = (u.bits >> REAL_SIGN_SHIFT) != 0u ? -REAL_CLIP : REAL_CLIP;
        } else {
            fp_real v = (x[i] - tk_mean_fp[i]) * tk_inv_std_fp[i];
            if (v > REAL_CLIP) {
                v = REAL_CLIP;
                flags |= TK_INPUT_CLIPPED;
            } else if (v < -REAL_CLIP) {
                v = -REAL_CLIP;
                flags |= TK_INPUT_CLIPPED;
            }
            z[i * TK_BLOCK + c] = v;
        }
    }
    return flags;
}

/* n <= TK_BLOCK rows of x -> their logits (row-major) and each row's flags */
static void tk_block_fp(const fp_real *TK_RESTRICT x, size_t n, fp_real *TK_RESTRICT logits,
                        int *TK_RESTRICT row_flags)
{
    fp_real z[TK_N_IN * TK_BLOCK];
    fp_real y[TK_N_OUT * TK_BLOCK];
    int flags[TK_BLOCK];
    size_t i;
    size_t c;
    if (n == TK_BLOCK) {
        /* flags[c] first marks the rows to redo */
        for (c = 0; c < TK_BLOCK; ++c) {
            flags[c] = 0;
        }
        for (i = 0; i < TK_N_IN; ++i) {
            const fp_real mean = tk_mean_fp[i];
            const fp_real inv_std = tk_inv_std_fp[i];
            for (c = 0; c < TK_BLOCK; ++c) {
                /* |v| > clip, +-Inf and NaN in one integer test of v's magnitude bits (positive
                 * floats order as their bits); a non-finite x makes v Inf, or NaN where inv_std is 0 */
                union {
                    fp_real value;
                    fp_bits bits;
                } v;
                v.value = (x[c * TK_N_IN + i] - mean) * inv_std;
#if TK_SCALAR_CORE
                if ((v.bits & REAL_ABS_MASK) > REAL_CLIP_BITS) {
                    flags[c] = 1;
                }
#else
                flags[c] |= (int)((v.bits & REAL_ABS_MASK) > REAL_CLIP_BITS);
#endif
                z[i * TK_BLOCK + c] = v.value;
            }
        }
        for (c = 0; c < TK_BLOCK; ++c) {
            flags[c] = flags[c] ? tk_row_fp(x + c * TK_N_IN, z, c) : 0;
        }
    } else {
        for (c = 0; c < TK_BLOCK; ++c) {
            if (c < n) {
                flags[c] = tk_row_fp(x + c * TK_N_IN, z, c);
            } else {
                for (i = 0; i < TK_N_IN; ++i) {
                    z[i * TK_BLOCK + c] = REAL_ZERO;
                }
                flags[c] = 0;
            }
        }
    }
    tk_forward_fp(z, y, flags);
    for (c = 0; c < n; ++c) {
        const int nan_row = (flags[c] & TK_ROW_NAN) != 0;
        size_t j;
        for (j = 0; j < TK_N_OUT; ++j) {
            logits[c * TK_N_OUT + j] = nan_row ? REAL_ZERO : y[j * TK_BLOCK + c];
        }
        row_flags[c] = nan_row ? TK_NONFINITE_INPUT : flags[c];
    }
}

int tk_fp(const fp_real *TK_RESTRICT x, fp_real *TK_RESTRICT logits)
{
    int flags;
    tk_block_fp(x, 1u, logits, &flags);
    return flags;
}

int tk_fp_batch(const fp_real *TK_RESTRICT x, fp_real *TK_RESTRICT logits, size_t n)
{
    int flags = 0;
    size_t c0;
    for (c0 = 0; c0 < n; c0 += TK_BLOCK) {
        int row_flags[TK_BLOCK];
        const size_t rows = n - c0 < TK_BLOCK ? n - c0 : TK_BLOCK;
        size_t c;
        tk_block_fp(x + c0 * TK_N_IN, rows, logits + c0 * TK_N_OUT, row_flags);
        for (c = 0; c < rows; ++c) {
            flags |= row_flags[c];
        }
    }
    return flags;
}

int tk_fp_prenormalized(const fp_real *TK_RESTRICT z, fp_real *TK_RESTRICT logits)
{
    fp_real block[TK_N_IN * TK_BLOCK];
    fp_real y[TK_N_OUT * TK_BLOCK];
    int flags[TK_BLOCK] = {0};
    size_t i;
    size_t j;
    for (i = 0; i < TK_N_IN * TK_BLOCK; ++i) {
        block[i] = REAL_ZERO;
    }
    for (i = 0; i < TK_N_IN; ++i) {
        union {
            fp_real value;
            fp_bits bits;
        } u;
        u.value = z[i];
        if ((u.bits & REAL_EXP_MASK) == REAL_EXP_MASK) {
            for (j = 0; j < TK_N_OUT; ++j) {
                logits[j] = REAL_ZERO;
            }
            return TK_NONFINITE_INPUT;
        }
        block[i * TK_BLOCK] = z[i];
    }
    tk_forward_fp(block, y, flags);
    for (j = 0; j < TK_N_OUT; ++j) {
        logits[j] = y[j * TK_BLOCK];
    }
    return flags[0];
}
