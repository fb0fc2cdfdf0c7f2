/* tests/test_cfeatures_f32.py: the feature extractor's single-precision functions
 * (templates/features/f32/{log,cbrt,angle,widen}.c and runtime/exp.c, expanded by the test into
 * f32_math.inc with the prefix tk) over arrays. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "f32_math.inc"

void tk_many_log(const float *x, float *y, size_t n);
void tk_many_cbrt(const float *x, float *y, size_t n);
void tk_many_angle(const float *n3, float *y, size_t n);
void tk_many_widen(const float *x, double *y, size_t n);

void tk_many_log(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = tk_feat_log_f32(x[i]);
    }
}

void tk_many_cbrt(const float *x, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = tk_feat_cbrt_f32(x[i]);
    }
}

void tk_many_angle(const float *n3, float *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = tk_feat_angle_f32(n3[3 * i], n3[3 * i + 1], n3[3 * i + 2]);
    }
}

void tk_many_widen(const float *x, double *y, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        y[i] = tk_feat_widen(x[i]);
    }
}
