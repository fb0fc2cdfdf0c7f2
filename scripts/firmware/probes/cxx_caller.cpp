// A C++ caller of a C artifact (fwcheck.check_cxx_header): the header included twice (its include
// guards), then a call through the model API (float or fixed point), or the address of every declared
// function, each of which must resolve to a C-linkage definition (the header's extern "C" guards).
#include "probe.h"
#include PROBE_HEADER
int main()
{
#if defined(PROBE_FIXED)
    int16_t zq[PROBE_N_IN] = {0};
    int32_t margin;
    int rc = PROBE_SYM(_q_batch)(zq, &margin, 1);
    (void)rc;
    return PROBE_SYM(_info)() == 0;
#elif defined(PROBE_N_IN)
    float x[PROBE_N_IN] = {0};
    float y[PROBE_N_OUT];
    int rc = PROBE_SYM(_f32_batch)(x, y, 1);
    (void)rc;
    return PROBE_SYM(_info)() == 0;
#else
    typedef void (*fn)(void);
#define PROBE_REF(f) reinterpret_cast<fn>(&f),
    fn volatile all[] = {PROBE_FUNCTIONS};
    return all[0] == 0;
#endif
}
