/* emlearn's network takes the features the MLP was trained on: z = (x - mean) * inv_std per
 * column (the training mean and 1/std, the normaliser every model in the comparison has). This
 * loop standardises each row of x (n rows of d floats, row-major) and stores emlearn's output,
 * P(traversable) from the logistic output unit. Returns 0, or -1 when d is larger than the row
 * buffer or emlearn rejects the row (its NaN result: d differs from the network's inputs). */
#include <stdint.h>

#include "peer_emlearn.h"

/* emlearn's generated entry point (emlearn_mlp.c has no header of its own) */
float emlearn_mlp_regress1(const float *features, int32_t n_features);

#define PEER_EMLEARN_MAX_FEATURES 256

int peer_emlearn_f32_batch(const float *mean, const float *inv_std, size_t d, const float *x, float *proba,
                           size_t n)
{
    float z[PEER_EMLEARN_MAX_FEATURES];
    size_t i, j;

    if (d > PEER_EMLEARN_MAX_FEATURES) {
        return -1;
    }
    for (i = 0; i < n; ++i) {
        float p;
        for (j = 0; j < d; ++j) {
            z[j] = (x[i * d + j] - mean[j]) * inv_std[j];
        }
        p = emlearn_mlp_regress1(z, (int32_t)d);
        if (p != p) {
            return -1;
        }
        proba[i] = p;
    }
    return 0;
}
