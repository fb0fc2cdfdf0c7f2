/* fwstub.h -- HAND-WRITTEN STAND-IN for a travkan-codegen C artifact (test fixture only).
 * Shaped like the emitted API (docs/architecture.md "Emitted code", codegen.md 2.2) so the
 * firmware checks (scripts/firmware_check.sh) have something to run on before and beside
 * the real generated/ files. Tiny "lite"-style model: 4 inputs -> 3 hidden -> 2 logits.
 * build with: -std=c99 -O2 -ffp-contract=off   (-ffast-math voids the parity guarantees) */
#ifndef FWSTUB_H
#define FWSTUB_H
#include <stddef.h>
#ifdef __cplusplus
extern "C" {
#define FWSTUB_RESTRICT
#else
#define FWSTUB_RESTRICT restrict
#endif
#define FWSTUB_FORM            "lite"
#define FWSTUB_N_IN            4
#define FWSTUB_N_OUT           2
#define FWSTUB_STACK_BYTES     256
#define FWSTUB_OK              0
#define FWSTUB_NONFINITE_INPUT 1  /* bit flags, OR-ed over the batch */
#define FWSTUB_OUT_OF_GRID     2
int fwstub_f32(const float *FWSTUB_RESTRICT x, float *FWSTUB_RESTRICT logits);
int fwstub_f32_batch(const float *FWSTUB_RESTRICT x, float *FWSTUB_RESTRICT logits, size_t n);
int fwstub_f64(const double *FWSTUB_RESTRICT x, double *FWSTUB_RESTRICT logits);
int fwstub_f64_batch(const double *FWSTUB_RESTRICT x, double *FWSTUB_RESTRICT logits, size_t n);
const char *fwstub_info(void);
#ifdef FWSTUB_WITH_SELFTEST
int fwstub_selftest(double *max_abs_err);
#endif
#ifdef __cplusplus
}
#endif
#endif
