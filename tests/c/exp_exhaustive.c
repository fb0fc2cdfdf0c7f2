/* tests/test_exp_f32.py (-m slow): tk_exp_f32 (templates/runtime/exp.c, expanded by the test into
 * exp_f32.inc) on every float in [-86.6, 88.7] against exp in double; prints the count and the
 * largest error in ulp of the correctly rounded float, "max_ulp <value>". */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "exp_f32.inc"

int main(void)
{
    double worst = 0.0;
    float worst_x = 0.0f;
    long count = 0;
    uint32_t sign;
    for (sign = 0; sign < 2u; ++sign) {
        uint32_t u;
        for (u = 0; u < 0x7f800000u; ++u) {
            const uint32_t bits = u | (sign << 31);
            float x;
            double exact;
            float rounded;
            double ulp;
            double err;
            memcpy(&x, &bits, sizeof x);
            if (x < -86.6f || x > 88.7f) {
                break; /* magnitudes only grow with u */
            }
            exact = exp((double)x);
            rounded = (float)exact;
            ulp = (double)nextafterf(rounded, INFINITY) - (double)rounded;
            err = fabs((double)tk_exp_f32(x) - exact) / ulp;
            ++count;
            if (err > worst) {
                worst = err;
                worst_x = x;
            }
        }
    }
    printf("checked %ld floats; max_ulp %.4f at x = %.9g\n", count, worst, (double)worst_x);
    return 0;
}
