/* Fixed C of every generated model: the decision at the model's operating threshold (chosen on
 * validation data by `train`, carried in the manifest).  traversable[c] = 1 where the margin
 * logit1 - logit0 of cell c exceeds TK_THRESHOLD, computed in float32 as tk_f32 writes the logits;
 * TK_THRESHOLD is a float32 value, so a float or a double comparison of a float margin agree.  A
 * cell with a non-finite input (TK_NONFINITE_INPUT: NaN, or an Inf clipped) is 0, never traversable;
 * with TK_OOD_UNKNOWN 1 (export --ood unknown) a cell outside the model's domain
 * (TK_OUT_OF_DOMAIN) is 0 as well: unknown, so not traversable.
 * Returns the flags of tk_f32, OR-ed over the batch; cells go in blocks of TK_BLOCK, as in
 * tk_f32_batch.  Placeholders: see contract.h.
 */
#include "contract.h"
#include "classify.h"
#define TK_THRESHOLD 0.0f
#define TK_OOD_UNKNOWN 1
#define TK_UNDECIDED (TK_NONFINITE_INPUT | (TK_OOD_UNKNOWN ? TK_OUT_OF_DOMAIN : 0))
void tk_block_f32(const float *TK_RESTRICT x, size_t n, float *TK_RESTRICT logits, int *TK_RESTRICT row_flags);
/* ---- copied into the generated file from here on ---- */
int tk_classify_f32_batch(const float *TK_RESTRICT x, unsigned char *TK_RESTRICT traversable, size_t n)
{
    int flags = 0;
    size_t c0;
    for (c0 = 0; c0 < n; c0 += TK_BLOCK) {
        float logits[TK_N_OUT * TK_BLOCK];
        int row_flags[TK_BLOCK];
        const size_t rows = n - c0 < TK_BLOCK ? n - c0 : TK_BLOCK;
        size_t c;
        tk_block_f32(x + c0 * TK_N_IN, rows, logits, row_flags);
        for (c = 0; c < rows; ++c) {
            const float *y = logits + c * TK_N_OUT;
            traversable[c0 + c] = (unsigned char)((row_flags[c] & TK_UNDECIDED) == 0 && y[1] - y[0] > TK_THRESHOLD);
            flags |= row_flags[c];
        }
    }
    return flags;
}
