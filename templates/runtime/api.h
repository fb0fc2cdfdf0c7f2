/* Fixed part of every generated NAME.h: the return flags and the entry points, inside the
 * header's cffi cdef block (integer macros and prototypes only: verify/cffi_build.py reads it).
 * Placeholders as in contract.h: tk_/TK_ become the --name prefix.
 */
#include <stddef.h>
/* ---- copied into the generated file from here on ---- */
#define TK_OK 0
#define TK_NONFINITE_INPUT 1
#define TK_OUT_OF_GRID 2
#define TK_INPUT_CLIPPED 4
#define TK_OUT_OF_DOMAIN 8
int tk_f32(const float *x, float *logits);
int tk_f32_batch(const float *x, float *logits, size_t n);
int tk_f32_prenormalized(const float *z, float *logits);
int tk_f64(const double *x, double *logits);
int tk_f64_batch(const double *x, double *logits, size_t n);
int tk_f64_prenormalized(const double *z, double *logits);
const char *tk_info(void);
