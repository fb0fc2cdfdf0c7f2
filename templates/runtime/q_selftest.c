/* Fixed C of every generated fixed-point model built with -DTK_WITH_SELFTEST: runs the embedded golden
 * codes through tk_q_batch and counts every flag and margin that differs from its golden value (the
 * integer model is exact: the goldens come from its NumPy definition, quant/evaluate.py); the worst
 * margin difference is reported in margin units (0 when every margin is exact).  Placeholders: see
 * contract.h.
 *
 * Needs from the generated file: TK_N_GOLDEN, the tables tk_golden_zq [TK_N_GOLDEN * TK_N_IN],
 * tk_golden_margin, tk_golden_flags [TK_N_GOLDEN], and GEN_OUT_STEP (2^-TK_OUT_FRAC, a double literal).
 */
#include "contract_q.h"
#define TK_N_GOLDEN 8
#define GEN_OUT_STEP 5.9604644775390625e-08
extern const int16_t tk_golden_zq[TK_N_GOLDEN * TK_N_IN];
extern const int32_t tk_golden_margin[TK_N_GOLDEN];
extern const int tk_golden_flags[TK_N_GOLDEN];
int tk_selftest(double *max_abs_err);
/* ---- copied into the generated file from here on ---- */
int tk_selftest(double *max_abs_err)
{
    int failures = 0;
    int64_t worst = 0;
    size_t v;
    for (v = 0; v < TK_N_GOLDEN; ++v) {
        int32_t margin;
        int64_t diff;
        const int flags = tk_q_batch(&tk_golden_zq[v * TK_N_IN], &margin, 1u);
        failures += flags != tk_golden_flags[v];
        failures += margin != tk_golden_margin[v];
        diff = (int64_t)margin - tk_golden_margin[v];
        diff = diff < 0 ? -diff : diff;
        worst = diff > worst ? diff : worst;
    }
    if (max_abs_err != NULL) {
        *max_abs_err = (double)worst * GEN_OUT_STEP;
    }
    return failures;
}
