/* Fixed C of every generated fixed-point model: the batch entry points around the generated
 * tk_cell_q (one cell's zq codes -> its margin in Q(TK_OUT_FRAC) and flags).  tk_classify_q_batch
 * decides at TK_THRESHOLD_Q: margin_q > TK_THRESHOLD_Q exactly when margin > the model's threshold
 * (the threshold floored to the margin's step); a cell with a non-finite input is never traversable,
 * nor, with TK_OOD_UNKNOWN (export --ood unknown), a cell outside the model's domain.
 * Placeholders: see contract.h.
 */
#include "contract_q.h"
int tk_cell_q(const int16_t *TK_RESTRICT zq, int32_t *TK_RESTRICT margin_q);
/* ---- copied into the generated file from here on ---- */
int tk_q_batch(const int16_t *TK_RESTRICT zq, int32_t *TK_RESTRICT margin_q, size_t n)
{
    int flags = 0;
    size_t c;
    for (c = 0; c < n; ++c) {
        flags |= tk_cell_q(zq + c * TK_N_IN, margin_q + c);
    }
    return flags;
}

int tk_classify_q_batch(const int16_t *TK_RESTRICT zq, unsigned char *TK_RESTRICT traversable, size_t n)
{
    int flags = 0;
    size_t c;
    for (c = 0; c < n; ++c) {
        int32_t margin;
        const int f = tk_cell_q(zq + c * TK_N_IN, &margin);
        traversable[c] = (unsigned char)((f & TK_UNDECIDED) == 0 && margin > TK_THRESHOLD_Q);
        flags |= f;
    }
    return flags;
}
