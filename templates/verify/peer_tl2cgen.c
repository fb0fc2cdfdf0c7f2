/* tl2cgen generates predict() for one row of union Entry; this is the loop around it that a
 * firmware integration writes: copy a row of x (n rows of get_num_feature() floats, row-major)
 * into the entry array, NaN as missing (xgboost's convention), and keep the raw margin
 * (pred_margin = 1: no sigmoid), which is what xgboost's predict_type="margin" returns.
 * Returns 0, or -1 when the model has more features than the row buffer holds. */
#include "header.h"
#include "peer_tl2cgen.h"

#if N_TARGET != 1 || MAX_N_CLASS != 1
#error "peer_tl2cgen: a binary classifier has one target and one margin"
#endif

#define PEER_TL2CGEN_MAX_FEATURES 256

int peer_tl2cgen_f32_batch(const float *x, float *margin, size_t n)
{
    union Entry row[PEER_TL2CGEN_MAX_FEATURES];
    const int32_t n_features = get_num_feature();
    size_t d, i, j;

    if (n_features < 0 || n_features > PEER_TL2CGEN_MAX_FEATURES) {
        return -1;
    }
    d = (size_t)n_features;
    for (i = 0; i < n; ++i) {
        float out = 0.0f;
        for (j = 0; j < d; ++j) {
            const float v = x[i * d + j];
            if (v != v) {
                row[j].missing = -1;
            } else {
                row[j].fvalue = v;
            }
        }
        predict(row, 1, &out);
        margin[i] = out;
    }
    return 0;
}
