/* Firmware-link probe of a library artifact such as the feature extractor (fwcheck.m4_build):
 * with -DPROBE_CALL it keeps every declared function; without, it is the baseline image. */
#include "probe.h"
typedef void (*PROBE_SYM(_probe_fn))(void);
#define PROBE_REF(f) (PROBE_SYM(_probe_fn))&f,
int main(void)
{
#ifdef PROBE_CALL
    PROBE_SYM(_probe_fn) volatile all[] = {PROBE_FUNCTIONS};
    return all[0] == 0;
#else
    return 0;
#endif
}
