/* Fixed C of every generated model: the decision at the model's operating threshold (chosen on
 * validation data by `train`, carried in the manifest).  traversable[c] = 1 where the margin
 * logit1 - logit0 of cell c exceeds TK_THRESHOLD, computed in float32 as tk_f32 writes the logits;
 * TK_THRESHOLD is a float32 value, so a float or a double comparison of a float margin agree.  A
 * cell with a non-finite input (TK_NONFINITE_INPUT: NaN, or an Inf clipped) is 0, never traversable.
 * Returns the flags of tk_f32, OR-ed over the batch.  Placeholders: see contract.h.
 */
#include "contract.h"
#include "classify.h"
#define TK_THRESHOLD 0.0f
/* ---- copied into the generated file from here on ---- */
int tk_classify_f32_batch(const float *TK_RESTRICT x, unsigned char *TK_RESTRICT traversable, size_t n)
{
    int flags = 0;
    size_t c;
    for (c = 0; c < n; ++c) {
        float logits[TK_N_OUT];
        const int f = tk_f32(x + c * TK_N_IN, logits);
        traversable[c] = (unsigned char)((f & TK_NONFINITE_INPUT) == 0 && logits[1] - logits[0] > TK_THRESHOLD);
        flags |= f;
    }
    return flags;
}
