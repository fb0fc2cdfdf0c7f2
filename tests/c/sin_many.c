/* tests/test_sin_f32.py: tk_sin_f32 (templates/runtime/sin.c, expanded by the test into sin_f32.inc)
 * over an array of n floats, n a multiple of 4, in blocks of four as the generated block loops call
 * it: sin(x + q pi/2), q = 0 for sin, 1 for cos. */
#include <stddef.h>
#include <stdint.h>

#include "sin_f32.inc"

void tk_sin_many(const float *restrict x, float *restrict y, size_t n, uint32_t q);

void tk_sin_many(const float *restrict x, float *restrict y, size_t n, uint32_t q)
{
    size_t i;
    size_t j;
    for (i = 0; i < n; i += 4u) {
        for (j = 0; j < 4u; ++j) {
            y[i + j] = tk_sin_f32(x[i + j], q);
        }
    }
}
