/* tests/test_sin_f32.py (-m slow): sin and cos by tk_sin_f32 (templates/runtime/sin.c, expanded by
 * the test into sin_f32.inc) on every float in [-1024, 1024] against sin and cos in double; prints
 * the count and, per function, the largest error in ulp of the correctly rounded float,
 * "sin max_ulp <value> ..." and "cos max_ulp <value> ...". */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "sin_f32.inc"

static double ulp_error(float got, double exact)
{
    const float rounded = (float)exact;
    const float mag = fabsf(rounded);
    const double ulp = (double)nextafterf(mag, INFINITY) - (double)mag;
    return fabs((double)got - exact) / ulp;
}

int main(void)
{
    double worst_sin = 0.0;
    double worst_cos = 0.0;
    float at_sin = 0.0f;
    float at_cos = 0.0f;
    long count = 0;
    uint32_t sign;
    for (sign = 0; sign < 2u; ++sign) {
        uint32_t u;
        for (u = 0; u <= 0x44800000u; ++u) { /* 0x44800000: 1024 */
            const uint32_t bits = u | (sign << 31);
            float x;
            double e;
            memcpy(&x, &bits, sizeof x);
            e = ulp_error(tk_sin_f32(x, 0u), sin((double)x));
            if (e > worst_sin) {
                worst_sin = e;
                at_sin = x;
            }
            e = ulp_error(tk_sin_f32(x, 1u), cos((double)x));
            if (e > worst_cos) {
                worst_cos = e;
                at_cos = x;
            }
            ++count;
        }
    }
    printf("checked %ld floats; sin max_ulp %.4f at x = %.9g; cos max_ulp %.4f at x = %.9g\n", count, worst_sin,
           (double)at_sin, worst_cos, (double)at_cos);
    return 0;
}
