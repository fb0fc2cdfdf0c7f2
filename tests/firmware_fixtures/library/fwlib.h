/* fwlib.h -- HAND-WRITTEN test fixture: a "library" artifact (no NAME_f32_batch model API), shaped
 * like the generated feature extractor: float64 work, a self-test, a provenance string. */
#ifndef FWLIB_H
#define FWLIB_H
#include <stddef.h>
#ifdef __cplusplus
extern "C" {
#endif
#define FWLIB_STACK_BYTES 256
/* Mean and (population) standard deviation of n values; returns 1 when n == 0. */
int fwlib_moments(const float *x, size_t n, double *mean, double *std);
const char *fwlib_info(void);
#ifdef FWLIB_WITH_SELFTEST
int fwlib_selftest(double *max_rel_err);
#endif
#ifdef __cplusplus
}
#endif
#endif
