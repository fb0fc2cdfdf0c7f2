/* Fixed part of every generated NAME.h: the decision entry point, inside the header's cffi cdef
 * block (prototypes only); NAME_THRESHOLD itself is defined outside that block (a float macro).
 * Placeholders as in contract.h.
 */
#include <stddef.h>
/* ---- copied into the generated file from here on ---- */
int tk_classify_f32_batch(const float *x, unsigned char *traversable, size_t n);
