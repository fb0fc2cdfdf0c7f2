/* The Cortex-M check, host side: the feature table of the embedded scan (bench_data) by the
 * extractor's float32 path, as the model benches embed it: float32 rows of the valid cells, in cell
 * order, written to argv[1].  The float32 path gives the same bits on every core, so the table is
 * the one the board's extractor would compute. */
#include <stdio.h>

#include "bench.h"
#include "probe.h"

#define K(s) PROBE_CAT(PROBE_UNAME, s)
#ifndef BENCH_MAX_POINTS
#define BENCH_MAX_POINTS 131072
#endif

static uint64_t ws[K(_WORKSPACE_BYTES)(BENCH_MAX_POINTS) / 8u + 1u];
static double feats[K(_CELLS) * K(_DIM)];
static unsigned char valid[K(_CELLS)];

int main(int argc, char **argv)
{
    const float *pts = (const float *)(const void *)bench_data;
    const size_t n = (size_t)(bench_data_end - bench_data) / (sizeof(float) * K(_POINT_STRIDE));
    size_t c, k;
    FILE *out;
    int rc;
    if (argc != 2 || n > BENCH_MAX_POINTS) {
        return 2;
    }
    rc = PROBE_SYM(_f32)(pts, n, ws, sizeof ws, feats, valid, NULL);
    out = fopen(argv[1], "wb");
    if (rc < 0 || out == NULL) {
        return 1;
    }
    for (c = 0; c < K(_CELLS); ++c) {
        for (k = 0; valid[c] && k < K(_DIM); ++k) {
            const float v = (float)feats[c * K(_DIM) + k];
            fwrite(&v, sizeof v, 1, out);
        }
    }
    return fclose(out) != 0;
}
