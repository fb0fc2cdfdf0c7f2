/* Firmware-link probe of a fixed-point model (fwcheck.m4_build, measure_m0plus): calls only
 * NAME_q_batch, so --gc-sections drops the rest; without -DPROBE_CALL it is the baseline image the
 * model's size is measured from. */
#include <stddef.h>
#include <stdint.h>
#include "probe.h"
volatile int16_t PROBE_SYM(_probe_in)[PROBE_N_IN];
volatile int32_t PROBE_SYM(_probe_out);
volatile int PROBE_SYM(_probe_rc);
int main(void)
{
    int16_t zq[PROBE_N_IN];
    int32_t margin;
    size_t i;
    for (i = 0; i < PROBE_N_IN; ++i) { zq[i] = PROBE_SYM(_probe_in)[i]; }
#ifdef PROBE_CALL
    PROBE_SYM(_probe_rc) = PROBE_SYM(_q_batch)(zq, &margin, 1);
#else
    margin = zq[0];
    PROBE_SYM(_probe_rc) = 0;
#endif
    PROBE_SYM(_probe_out) = margin;
    return 0;
}
