/* Shared by the probes: fwcheck.py points them at an artifact NAME.c/NAME.h with
 *   -DPROBE_HEADER="NAME.h" -DPROBE_NAME=NAME
 * plus -DPROBE_N_IN=.. -DPROBE_N_OUT=.. for a model (the NAME_f32_batch API; with -DPROBE_FIXED, NAME_q_batch) or
 * -DPROBE_FUNCTIONS="PROBE_REF(NAME_a) PROBE_REF(NAME_b) ..." for a library (every declared function).
 */
#ifndef PROBE_H
#define PROBE_H
#include PROBE_HEADER
#define PROBE_CAT_(a, b) a##b
#define PROBE_CAT(a, b) PROBE_CAT_(a, b)
#define PROBE_SYM(suffix) PROBE_CAT(PROBE_NAME, suffix) /* PROBE_SYM(_info) is NAME_info */
#endif
