/* Fixed C of every generated model built with -DTK_WITH_SELFTEST: runs the embedded golden vectors
 * through both precisions and counts failures (flags of the f64 path exact, the f32 path's
 * clipped/non-finite flags, each logit within its tolerance).  Placeholders: see contract.h.
 *
 * Needs from the generated file: TK_N_GOLDEN and the golden tables (inputs, special-value
 * injections {kind: 1 NaN, 2 +Inf, 3 -Inf; column}, float64 reference logits, tolerances, flags).
 */
#include "contract.h"
#define TK_N_GOLDEN 8
extern const double tk_golden_x[TK_N_GOLDEN * TK_N_IN];
extern const int tk_golden_special[TK_N_GOLDEN * 2];
extern const double tk_golden_y[TK_N_GOLDEN * TK_N_OUT];
extern const double tk_golden_tol32[TK_N_GOLDEN * TK_N_OUT];
extern const double tk_golden_tol64[TK_N_GOLDEN * TK_N_OUT];
extern const int tk_golden_flags[TK_N_GOLDEN];
int tk_selftest(double *max_abs_err);
/* ---- copied into the generated file from here on ---- */
static double tk_special_value(int kind)
{
    return kind == 1 ? (double)NAN : kind == 2 ? HUGE_VAL : -HUGE_VAL;
}

int tk_selftest(double *max_abs_err)
{
    int failures = 0;
    double worst = 0.0;
    size_t v;
    for (v = 0; v < TK_N_GOLDEN; ++v) {
        float x32[TK_N_IN];
        double x64[TK_N_IN];
        float y32[TK_N_OUT];
        double y64[TK_N_OUT];
        const int kind = tk_golden_special[2u * v];
        const int col = tk_golden_special[2u * v + 1u];
        int f32;
        int f64;
        size_t i;
        size_t j;
        for (i = 0; i < TK_N_IN; ++i) {
            x64[i] = tk_golden_x[v * TK_N_IN + i];
            x32[i] = (float)tk_golden_x[v * TK_N_IN + i];
        }
        if (kind != 0) {
            x64[col] = tk_special_value(kind);
            x32[col] = (float)tk_special_value(kind);
        }
        f32 = tk_f32(x32, y32);
        f64 = tk_f64(x64, y64);
        if (f64 != tk_golden_flags[v]) {
            ++failures;
        }
        if ((f32 & TK_CLIPPED_OR_NONFINITE) != (tk_golden_flags[v] & TK_CLIPPED_OR_NONFINITE)) {
            ++failures;
        }
        for (j = 0; j < TK_N_OUT; ++j) {
            const double want = tk_golden_y[v * TK_N_OUT + j];
            const double e64 = fabs(y64[j] - want);
            const double e32 = fabs((double)y32[j] - want);
            if (!(e64 <= tk_golden_tol64[v * TK_N_OUT + j])) {
                ++failures;
            }
            if (!(e32 <= tk_golden_tol32[v * TK_N_OUT + j])) {
                ++failures;
            }
            worst = e64 > worst ? e64 : worst;
            worst = e32 > worst ? e32 : worst;
        }
    }
    if (max_abs_err != NULL) {
        *max_abs_err = worst;
    }
    return failures;
}
