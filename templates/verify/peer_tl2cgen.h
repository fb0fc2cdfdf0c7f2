/* The batch entry point of an XGBoost model compiled to C by tl2cgen (its main.c and header.h):
 * one call classifies a whole frame, as NAME_f32_batch does for the generated TravKAN C.
 * Built beside tl2cgen's sources by travkan_codegen.evaluation.peers. */
#ifndef PEER_TL2CGEN_H
#define PEER_TL2CGEN_H

#include <stddef.h>

/* PEER_TL2CGEN_CDEF_BEGIN (cffi parses this block) */
int peer_tl2cgen_f32_batch(const float *x, float *margin, size_t n);
/* PEER_TL2CGEN_CDEF_END */

#endif
