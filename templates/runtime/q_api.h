/* Fixed part of every generated fixed-point NAME.h: the entry points, inside the header's cffi cdef
 * block (integer macros and prototypes only).  Placeholders as in contract.h.
 */
#include <stddef.h>
#include <stdint.h>
/* ---- copied into the generated file from here on ---- */
#define TK_OK 0
#define TK_NONFINITE_INPUT 1
#define TK_OUT_OF_GRID 2
#define TK_INPUT_CLIPPED 4
#define TK_OUT_OF_DOMAIN 8
int tk_q_batch(const int16_t *zq, int32_t *margin_q, size_t n);
int tk_classify_q_batch(const int16_t *zq, unsigned char *traversable, size_t n);
const char *tk_info(void);
