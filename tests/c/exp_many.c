/* tests/test_exp_f32.py: tk_exp_f32 (templates/runtime/exp.c, expanded by the test into
 * exp_f32.inc) over an array of n floats, n a multiple of 4, in blocks of four as the generated
 * block loops call it. */
#include <stddef.h>
#include <stdint.h>

#include "exp_f32.inc"

void tk_exp_many(const float *restrict x, float *restrict y, size_t n);

void tk_exp_many(const float *restrict x, float *restrict y, size_t n)
{
    size_t i;
    size_t j;
    for (i = 0; i < n; i += 4u) {
        for (j = 0; j < 4u; ++j) {
            y[i + j] = tk_exp_f32(x[i + j]);
        }
    }
}
