/* Fixed C of every generated feature extractor: the zero-filled outputs of a call that fails or
 * finds nothing.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
static void tk_feat_zero(double *features, unsigned char *valid)
{
    size_t k;
    if (features != NULL) {
        for (k = 0; k < (size_t)GEN_CELLS_U * GEN_DIM_U; ++k) {
            features[k] = 0.0;
        }
    }
    if (valid != NULL) {
        for (k = 0; k < GEN_CELLS_U; ++k) {
            valid[k] = 0u;
        }
    }
}
