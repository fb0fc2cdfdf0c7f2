/* The Cortex-M check, the feature extractor (NAME_features_*): the embedded scan (bench_data:
 * float32 points of PROBE_STRIDE fields) through NAME_features_f32 (the extractor alone) and
 * NAME_features_classify_scan with the model BENCH_MODEL (its NAME_f32_batch; a probe model of
 * constant logits without one), each timed with the board's cycle counter; then hostile scans: five
 * points with NaN, +-Inf or 1e38 among real ones, every point in one cell, zero points, and the argument
 * errors (short and misaligned workspace, NULL points).  Prints key=value lines; the hashes let the
 * check compare the result bits with the host build of this same file. */
#include <math.h>
#include <string.h>

#include "bench.h"
#include "probe.h"

#define K(s) PROBE_CAT(PROBE_UNAME, s) /* K(_CELLS) is NAME_CELLS */
#define CELLS K(_CELLS)
#define DIM K(_DIM)
#define STRIDE K(_POINT_STRIDE)
#ifndef BENCH_MAX_POINTS
#define BENCH_MAX_POINTS 131072
#endif
#define HOSTILE_POINTS 2000u

#ifdef BENCH_MODEL
#include BENCH_MODEL_HEADER
#define MODEL_FN PROBE_CAT(BENCH_MODEL, _f32_batch)
#else
static int probe_model_f32(const float *x, float *logits, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        logits[2 * i] = 0.0f;
        logits[2 * i + 1] = x[i * DIM] > x[i * DIM + 1] ? 1.0f : -1.0f;
    }
    return 0;
}
#define MODEL_FN probe_model_f32
#endif

static uint64_t ws[K(_CLASSIFY_WORKSPACE_BYTES)(BENCH_MAX_POINTS) / 8u + 1u];
static double feats[CELLS * DIM];
static float prob[CELLS];
static unsigned char valid[CELLS];
static float hostile[HOSTILE_POINTS * STRIDE];

static uint64_t finite_features(void)
{
    size_t i;
    for (i = 0; i < (size_t)CELLS * DIM; ++i) {
        uint64_t b;
        memcpy(&b, &feats[i], sizeof b);
        if ((b & 0x7ff0000000000000u) == 0x7ff0000000000000u) {
            return 0u;
        }
    }
    return 1u;
}

static void report(const char *what, int rc, const PROBE_SYM(_scan_stats) *st)
{
    board_puts(what);
    board_puts(" ");
    bench_kv("rc", (uint64_t)(rc + 16));  /* + 16: the negative codes print as small numbers */
    bench_kv("nonfinite", st->n_nonfinite);
    bench_kv("outside", st->n_outside);
    bench_kv("valid_cells", st->n_valid_cells);
    bench_kv("finite", finite_features());
    bench_kx("features", bench_hash(BENCH_HASH0, feats, sizeof feats));
    board_puts("\n");
}

int main(void)
{
    const float *pts = (const float *)(const void *)bench_data;
    const size_t n = (size_t)(bench_data_end - bench_data) / (sizeof(float) * STRIDE);
    PROBE_SYM(_scan_stats) st;
    uint64_t calibration, t0, t1, t2, t3, decisions = BENCH_HASH0;
    size_t i, go = 0;
    int rc_features, rc_frame, rc;
    board_timer_start();
    calibration = bench_calibration_cycles();
    if (n > BENCH_MAX_POINTS) {
        board_puts("bench: more points than BENCH_MAX_POINTS\n");
        return 1;
    }
    t0 = board_cycles();
    rc_features = PROBE_SYM(_f32)(pts, n, ws, sizeof ws, feats, valid, &st);
    t1 = board_cycles();
    report("features", rc_features, &st);
    t2 = board_cycles();
    rc_frame = PROBE_SYM(_classify_scan)(pts, n, ws, sizeof ws, MODEL_FN, prob, valid, &st);
    t3 = board_cycles();
    for (i = 0; i < CELLS; ++i) {
        /* within 2.5e-4 of 1/2 (a margin within 1e-3 of 0) a tie, as bench_model.c's */
        const unsigned char g = (unsigned char)(prob[i] > 0.5f);
        const unsigned char d = fabsf(prob[i] - 0.5f) <= 2.5e-4f ? 2u : g;
        go += g;
        decisions = bench_hash(decisions, &d, 1);
    }
    board_puts("bench ");
    bench_kv("points", n);
    bench_kv("features_cycles", t1 - t0);
    bench_kv("frame_cycles", t3 - t2);
    bench_kv("calibration", calibration);
    bench_kv("rc", (uint64_t)(rc_frame + 16));
    bench_kv("valid_cells", st.n_valid_cells);
    bench_kv("traversable", go);
    bench_kx("decisions", decisions);
    bench_kx("prob", bench_hash(BENCH_HASH0, prob, sizeof prob));
    bench_kx("valid", bench_hash(BENCH_HASH0, valid, sizeof valid));
    bench_kv("workspace_bytes", K(_CLASSIFY_WORKSPACE_BYTES)(n));
    bench_kv("points_bytes", n * STRIDE * sizeof(float));
    board_puts("\n");

    /* hostile: real points with NaN, +-Inf and 1e38 ones among them */
    for (i = 0; i < HOSTILE_POINTS * STRIDE; ++i) {
        hostile[i] = pts[i % (n * STRIDE > 0 ? n * STRIDE : 1u)];
    }
    hostile[10 * STRIDE] = NAN;
    hostile[20 * STRIDE + 1] = INFINITY;
    hostile[30 * STRIDE + 2] = -INFINITY;
    hostile[40 * STRIDE] = 1e38f;
    hostile[40 * STRIDE + 1] = 1e38f;
    hostile[50 * STRIDE + 2] = 1e38f;
    rc = PROBE_SYM(_f32)(hostile, HOSTILE_POINTS, ws, sizeof ws, feats, valid, &st);
    report("hostile_points", rc, &st);
    rc = PROBE_SYM(_classify_scan)(hostile, HOSTILE_POINTS, ws, sizeof ws, MODEL_FN, prob, valid, &st);
    board_puts("hostile_classify ");
    bench_kv("rc", (uint64_t)(rc + 16));
    bench_kv("nonfinite", st.n_nonfinite);
    bench_kx("prob", bench_hash(BENCH_HASH0, prob, sizeof prob));
    board_puts("\n");
    /* every point in one cell: the scan's first point inside the annulus (4 to 30 m), repeated
     * with millimetre steps in z */
    for (i = 0; i + 1u < n; ++i) {
        const float r2 = pts[i * STRIDE] * pts[i * STRIDE] + pts[i * STRIDE + 1] * pts[i * STRIDE + 1];
        if (r2 > 16.0f && r2 < 900.0f) {
            break;
        }
    }
    memcpy(hostile, pts + i * STRIDE, STRIDE * sizeof(float));
    for (i = 1; i < HOSTILE_POINTS; ++i) {
        memcpy(hostile + i * STRIDE, hostile, STRIDE * sizeof(float));
        hostile[i * STRIDE + 2] += 1e-3f * (float)(i % 7u);
    }
    rc = PROBE_SYM(_f32)(hostile, HOSTILE_POINTS, ws, sizeof ws, feats, valid, &st);
    report("one_cell", rc, &st);
    rc = PROBE_SYM(_f32)(hostile, 0, ws, sizeof ws, feats, valid, &st);
    report("zero_points", rc, &st);
    /* argument errors: a workspace one byte short, misaligned, NULL points */
    rc = PROBE_SYM(_f32)(hostile, HOSTILE_POINTS, ws, K(_WORKSPACE_BYTES)(HOSTILE_POINTS) - 1u, feats, valid, &st);
    board_puts("errors ");
    bench_kv("short", (uint64_t)(rc + 16));
    rc = PROBE_SYM(_f32)(hostile, HOSTILE_POINTS, (unsigned char *)ws + 4, sizeof ws - 8u, feats, valid, &st);
    bench_kv("misaligned", (uint64_t)(rc + 16));
    rc = PROBE_SYM(_f32)(NULL, HOSTILE_POINTS, ws, sizeof ws, feats, valid, &st);
    bench_kv("null", (uint64_t)(rc + 16));
    board_puts("\n");
    return 0;
}
