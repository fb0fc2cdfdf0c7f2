/* Firmware-link probe of a model (fwcheck.m4_build): calls only NAME_f32_batch, so --gc-sections
 * drops the rest; without -DPROBE_CALL it is the baseline image the model's size is measured from. */
#include <stddef.h>
#include "probe.h"
volatile float PROBE_SYM(_probe_in)[PROBE_N_IN];
volatile float PROBE_SYM(_probe_out)[PROBE_N_OUT];
volatile int PROBE_SYM(_probe_rc);
int main(void)
{
    float x[PROBE_N_IN];
    float y[PROBE_N_OUT];
    size_t i;
    for (i = 0; i < PROBE_N_IN; ++i) { x[i] = PROBE_SYM(_probe_in)[i]; }
#ifdef PROBE_CALL
    PROBE_SYM(_probe_rc) = PROBE_SYM(_f32_batch)(x, y, 1);
#else
    for (i = 0; i < PROBE_N_OUT; ++i) { y[i] = x[i % PROBE_N_IN]; }
    PROBE_SYM(_probe_rc) = 0;
#endif
    for (i = 0; i < PROBE_N_OUT; ++i) { PROBE_SYM(_probe_out)[i] = y[i]; }
    return 0;
}
