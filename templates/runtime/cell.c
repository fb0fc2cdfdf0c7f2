/* Fixed C of every generated model, once per precision: the input policy (NaN -> logits 0 and
 * TK_NONFINITE_INPUT; +-Inf and large values clipped to +-REAL_CLIP with TK_INPUT_CLIPPED; the
 * non-finite test is an integer bit test, so -ffast-math cannot fold it away), the normalisation
 * z = (x - mean) * inv_std, and the public entry points (one cell, a row-major batch, and
 * prenormalised input).  Placeholders: see contract.h.
 *
 * Needs from the generated file: the tables tk_mean_fp / tk_inv_std_fp [TK_N_IN] and
 * tk_forward_fp (normalised inputs -> logits through every layer, returns TK_OUT_OF_GRID or 0).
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
int tk_forward_fp(const fp_real *TK_RESTRICT z, fp_real *TK_RESTRICT y);
/* ---- copied into the generated file from here on ---- */
/* NaN anywhere: logits 0 and only the non-finite flag (bit test on the representation) */
static int tk_nan_row_fp(fp_real *y)
{
    size_t j;
    for (j = 0; j < TK_N_OUT; ++j) {
        y[j] = REAL_ZERO;
    }
    return TK_NONFINITE_INPUT;
}

static int tk_cell_fp(const fp_real *TK_RESTRICT x, fp_real *TK_RESTRICT y)
{
    fp_real z[TK_N_IN];
    int flags = 0;
    size_t i;
    for (i = 0; i < TK_N_IN; ++i) {
        union {
            fp_real value;
            fp_bits bits;
        } u;
        u.value = x[i];
        if ((u.bits & REAL_EXP_MASK) == REAL_EXP_MASK) {
            if ((u.bits & REAL_MANT_MASK) != 0u) {
                return tk_nan_row_fp(y);
            }
            flags |= TK_CLIPPED_OR_NONFINITE;
            z[i] = (u.bits >> REAL_SIGN_SHIFT) != 0u ? -REAL_CLIP : REAL_CLIP;
        } else {
            fp_real v = (x[i] - tk_mean_fp[i]) * tk_inv_std_fp[i];
            if (v > REAL_CLIP) {
                v = REAL_CLIP;
                flags |= TK_INPUT_CLIPPED;
            } else if (v < -REAL_CLIP) {
                v = -REAL_CLIP;
                flags |= TK_INPUT_CLIPPED;
            }
            z[i] = v;
        }
    }
    return flags | tk_forward_fp(z, y);
}

int tk_fp(const fp_real *TK_RESTRICT x, fp_real *TK_RESTRICT logits)
{
    return tk_cell_fp(x, logits);
}

int tk_fp_batch(const fp_real *TK_RESTRICT x, fp_real *TK_RESTRICT logits, size_t n)
{
    int flags = 0;
    size_t c;
    for (c = 0; c < n; ++c) {
        flags |= tk_cell_fp(x + c * TK_N_IN, logits + c * TK_N_OUT);
    }
    return flags;
}

int tk_fp_prenormalized(const fp_real *TK_RESTRICT z, fp_real *TK_RESTRICT logits)
{
    size_t i;
    for (i = 0; i < TK_N_IN; ++i) {
        union {
            fp_real value;
            fp_bits bits;
        } u;
        u.value = z[i];
        if ((u.bits & REAL_EXP_MASK) == REAL_EXP_MASK) {
            return tk_nan_row_fp(logits);
        }
    }
    return tk_forward_fp(z, logits);
}
