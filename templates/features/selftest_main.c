/* Fixed C of every generated feature extractor built with -DTK_FEATURES_WITH_SELFTEST
 * -DTK_FEATURES_SELFTEST_MAIN: a main that runs the self-test.  Placeholders: see contract.h.
 */
#include "contract.h"
int tk_features_selftest(double *max_rel_err);
/* ---- copied into the generated file from here on ---- */
#include <stdio.h>
int main(void)
{
    double err = 0.0;
    int fails = tk_features_selftest(&err);
    printf("tk_features selftest: %s, GEN_ST_CELLS cells x GEN_DIM features, max rel err %.3g\n",
           fails ? "FAIL" : "ok", err);
    return fails != 0;
}
