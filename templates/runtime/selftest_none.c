/* Fixed C of a generated model exported with --selftest-vectors 0: the self-test entry point
 * exists (the header declares it) and passes trivially.  Placeholders: see contract.h.
 */
#include "contract.h"
int tk_selftest(double *max_abs_err);
/* ---- copied into the generated file from here on ---- */
int tk_selftest(double *max_abs_err)
{
    if (max_abs_err != NULL) {
        *max_abs_err = 0.0;
    }
    return 0;
}
