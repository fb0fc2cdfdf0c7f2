/* Fixed C of every generated fixed-point model built with -DTK_WITH_SELFTEST -DTK_SELFTEST_MAIN (which
 * implies TK_WITH_FLOAT_HELPERS): a main that runs the self-test, or with --eval reads TK_N_IN raw
 * features per cell from stdin, quantises them (tk_quantize_f32) and prints the margin (%.17g, from
 * margin_q) and the flags, one cell per line (the firmware checks' cross-architecture probe).
 * Placeholders: see contract.h.
 *
 * Needs from the generated file: GEN_OUT_STEP (2^-TK_OUT_FRAC, a double literal).
 */
#include "contract_q.h"
#define GEN_OUT_STEP 5.9604644775390625e-08
int tk_selftest(double *max_abs_err);
/* ---- copied into the generated file from here on ---- */
#include <stdio.h>
#include <string.h>

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--eval") == 0) {
        for (;;) {
            float x[TK_N_IN];
            int16_t zq[TK_N_IN];
            int32_t margin;
            int flags;
            size_t i;
            for (i = 0; i < TK_N_IN; ++i) {
                double v;
                if (scanf("%lf", &v) != 1) {
                    return 0;
                }
                x[i] = (float)v;
            }
            flags = tk_quantize_f32(x, zq, 1u);
            flags |= tk_q_batch(zq, &margin, 1u);
            printf("%.17g %d\n", (double)margin * GEN_OUT_STEP, flags);
        }
    } else {
        double err = 0.0;
        const int failures = tk_selftest(&err);
        printf("tk selftest: %s (%d failures, max abs err %.3g)\n", failures ? "FAIL" : "PASS", failures, err);
        return failures ? 1 : 0;
    }
}
