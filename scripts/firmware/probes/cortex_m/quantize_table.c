/* The Cortex-M check, host side: a float32 feature table (argv[1]: rows of PROBE_N_IN raw features)
 * into the zq codes a fixed-point model reads (argv[2]: int16 rows), by the model's own
 * NAME_quantize_f32 (build with -DNAME_WITH_FLOAT_HELPERS), so the board runs only integer code. */
#include <stdio.h>

#include "probe.h"

int main(int argc, char **argv)
{
    float x[PROBE_N_IN];
    int16_t zq[PROBE_N_IN];
    FILE *in, *out;
    int ok = 1;
    if (argc != 3) {
        return 2;
    }
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (in == NULL || out == NULL) {
        return 1;
    }
    while (fread(x, sizeof x, 1, in) == 1) {
        (void)PROBE_SYM(_quantize_f32)(x, zq, 1);
        ok &= fwrite(zq, sizeof zq, 1, out) == 1;
    }
    ok &= fclose(in) == 0;
    ok &= fclose(out) == 0;
    return ok ? 0 : 1;
}
