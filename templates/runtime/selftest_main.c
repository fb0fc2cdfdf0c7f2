/* Fixed C of every generated model built with -DTK_WITH_SELFTEST -DTK_SELFTEST_MAIN: a main that
 * runs the self-test, or with --eval reads TK_N_IN numbers per cell from stdin and prints the f64
 * logits and flags (the firmware checks' cross-architecture probe).  Placeholders: see contract.h.
 */
#include "contract.h"
int tk_selftest(double *max_abs_err);
/* ---- copied into the generated file from here on ---- */
#include <stdio.h>
#include <string.h>

/* `prog` runs the self-test; `prog --eval` reads TK_N_IN numbers per cell from stdin and
 * prints the f64 logits (%.17g) and the flags, one cell per line. */
int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--eval") == 0) {
        double x[TK_N_IN];
        double y[TK_N_OUT];
        for (;;) {
            size_t i;
            size_t j;
            int flags;
            for (i = 0; i < TK_N_IN; ++i) {
                if (scanf("%lf", &x[i]) != 1) {
                    return 0;
                }
            }
            flags = tk_f64(x, y);
            for (j = 0; j < TK_N_OUT; ++j) {
                printf("%.17g ", y[j]);
            }
            printf("%d\n", flags);
        }
    } else {
        double err = 0.0;
        const int failures = tk_selftest(&err);
        printf("tk selftest: %s (%d failures, max abs err %.3g)\n", failures ? "FAIL" : "PASS", failures, err);
        return failures ? 1 : 0;
    }
}
