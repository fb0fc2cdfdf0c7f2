/* Every entry point of an emitted feature extractor named tkdrv on deterministic data (no libc
 * randomness): a tilted ground ring with posts, zero points, all outside, NaN/Inf, a short
 * workspace, classify_scan with a toy model (tests/test_cfeatures_build.py: sanitizers, qemu). */
#include "tkdrv_features.h"
#include <math.h>
#include <stdio.h>
#include <string.h>
#define N_PTS 20000u
#define STRIDE TKDRV_FEATURES_POINT_STRIDE
static float pts[N_PTS * STRIDE];
static uint64_t ws[TKDRV_FEATURES_CLASSIFY_WORKSPACE_BYTES(N_PTS) / 8u + 1u];
static double feats[TKDRV_FEATURES_CELLS * TKDRV_FEATURES_DIM];
static unsigned char valid[TKDRV_FEATURES_CELLS];
static float prob[TKDRV_FEATURES_CELLS];
static uint32_t lcg(uint32_t *s) { *s = *s * 1664525u + 1013904223u; return *s >> 8; }
static float unif(uint32_t *s) { return (float)lcg(s) / 16777216.0f; }
static int toy_model(const float *x, float *logits, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        logits[2 * i] = 0.0f;
        logits[2 * i + 1] = -x[i * TKDRV_FEATURES_DIM + 8u];  /* steep cells (large angle) not traversable */
    }
    return 0;
}
int main(void)
{
    uint32_t s = 12345u, i, k;
    tkdrv_features_scan_stats st;
    double sum = 0.0;
    int rc;
    for (i = 0; i < N_PTS; ++i) {
        float r = 3.5f + 30.0f * unif(&s), a = 6.2831853f * unif(&s);
        float *p = pts + (size_t)i * STRIDE;
        p[0] = r * cosf(a);
        p[1] = r * sinf(a);
        p[2] = (i % 7u == 0u) ? 2.0f * unif(&s) - 1.7f : -1.73f + 0.02f * p[0] + 0.01f * unif(&s);
        for (k = 3; k < STRIDE; ++k) {
            p[k] = unif(&s);
        }
    }
    rc = tkdrv_features_f32(pts, N_PTS, ws, sizeof ws, feats, valid, &st);
    for (i = 0; i < TKDRV_FEATURES_CELLS * TKDRV_FEATURES_DIM; ++i) {
        sum += feats[i];
    }
    printf("full rc=%d valid=%lu checksum=%.17g\n", rc, (unsigned long)st.n_valid_cells, sum);
    for (i = 0; i < TKDRV_FEATURES_CELLS; ++i) {
        if (valid[i]) {
            printf("cell %lu", (unsigned long)i);
            for (k = 0; k < TKDRV_FEATURES_DIM; ++k) {
                printf(" %.17g", feats[(size_t)i * TKDRV_FEATURES_DIM + k]);
            }
            printf("\n");
            break;
        }
    }
    rc = tkdrv_features_f32(pts, 0, ws, sizeof ws, feats, valid, &st);
    printf("zero rc=%d\n", rc);
    pts[0] = NAN; pts[STRIDE + 2u] = INFINITY;
    rc = tkdrv_features_f32(pts, N_PTS, ws, sizeof ws, feats, valid, &st);
    printf("nonfinite rc=%d skipped=%lu\n", rc, (unsigned long)st.n_nonfinite);
    rc = tkdrv_features_f32(pts, N_PTS, ws, TKDRV_FEATURES_WORKSPACE_BYTES(N_PTS) - 1u, feats, valid, &st);
    printf("small rc=%d\n", rc);
    for (i = 0; i < N_PTS; ++i) {
        pts[(size_t)i * STRIDE] = 100.0f;
        pts[(size_t)i * STRIDE + 2u] = -1.7f;
    }
    rc = tkdrv_features_f32(pts, N_PTS, ws, sizeof ws, feats, valid, &st);
    printf("outside rc=%d outside=%lu\n", rc, (unsigned long)st.n_outside);
    s = 12345u;
    for (i = 0; i < N_PTS; ++i) {
        float r = 3.5f + 30.0f * unif(&s), a = 6.2831853f * unif(&s);
        pts[(size_t)i * STRIDE] = r * cosf(a);
        pts[(size_t)i * STRIDE + 1u] = r * sinf(a);
    }
    rc = tkdrv_features_classify_scan(pts, N_PTS, ws, sizeof ws, toy_model, prob, valid, &st);
    sum = 0.0;
    for (i = 0; i < TKDRV_FEATURES_CELLS; ++i) {
        sum += (double)prob[i];
    }
    printf("classify rc=%d valid=%lu psum=%.9g\n", rc, (unsigned long)st.n_valid_cells, sum);
    return 0;
}
