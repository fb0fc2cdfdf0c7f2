/* The batch entry point of a scikit-learn MLP converted to C by emlearn (its generated
 * emlearn_mlp.c, run by emlearn's eml_net.h): one call classifies a whole frame, as
 * NAME_f32_batch does for the generated TravKAN C. Built beside emlearn's source by
 * travkan_codegen.evaluation.peers. */
#ifndef PEER_EMLEARN_H
#define PEER_EMLEARN_H

#include <stddef.h>

/* PEER_EMLEARN_CDEF_BEGIN (cffi parses this block) */
int peer_emlearn_f32_batch(const float *mean, const float *inv_std, size_t d, const float *x, float *proba,
                           size_t n);
/* PEER_EMLEARN_CDEF_END */

#endif
