/* A batch function over the generated model tkm's prenormalised entry point: what a model
 * emitted without its normalisation looks like to classify_scan (tests/test_cfeatures_parity.py,
 * with -DTKCLS_FEATURES_CLASSIFY_NORMALIZE). */
#include <stddef.h>
#include "tkm.h"
int tkw_f64_batch(const double *z, double *y, size_t n);
int tkw_f64_batch(const double *z, double *y, size_t n)
{
    size_t i;
    int rc = 0;
    for (i = 0; i < n; ++i) {
        rc |= tkm_f64_prenormalized(z + i * TKM_N_IN, y + 2 * i);
    }
    return rc;
}
