/* The Cortex-M check, a fixed-point model (export --precision fixed, the NAME_q_batch API): the
 * embedded cells (bench_data: int16 rows of PROBE_N_IN zq codes, quantised on the host by the model's
 * own NAME_quantize_f32) through one NAME_q_batch call, timed with the board's cycle counter, then
 * NAME_classify_q_batch over the same cells and rows that exercise the input policy (a non-finite
 * code, codes beyond the clip, zeros).  Integer arithmetic only: every result bit must equal the host
 * build's.  Prints one line of key=value pairs. */
#include "bench.h"
#include "probe.h"

#ifndef BENCH_MAX_CELLS
#define BENCH_MAX_CELLS 8192
#endif
#define BENCH_HOSTILE_ROWS 4
#define K(s) PROBE_CAT(PROBE_UNAME, s)

static int32_t margin[BENCH_MAX_CELLS + BENCH_HOSTILE_ROWS];
static unsigned char decided[BENCH_MAX_CELLS];
static int16_t hostile[BENCH_HOSTILE_ROWS * PROBE_N_IN];

int main(void)
{
    const int16_t *zq = (const int16_t *)(const void *)bench_data;
    const size_t n = (size_t)(bench_data_end - bench_data) / (sizeof(int16_t) * PROBE_N_IN);
    uint64_t calibration, t0, t1;
    size_t i, go = 0;
    int flags, classify_flags, hostile_flags;
    board_timer_start();
    calibration = bench_calibration_cycles();
    if (n > BENCH_MAX_CELLS) {
        board_puts("bench: more cells than BENCH_MAX_CELLS\n");
        return 1;
    }
    t0 = board_cycles();
    flags = PROBE_SYM(_q_batch)(zq, margin, n);
    t1 = board_cycles();
    classify_flags = PROBE_SYM(_classify_q_batch)(zq, decided, n);
    for (i = 0; i < n; ++i) {
        go += decided[i];
    }
    for (i = 0; i < BENCH_HOSTILE_ROWS * PROBE_N_IN; ++i) {
        hostile[i] = zq[i % PROBE_N_IN];
    }
    hostile[0 * PROBE_N_IN] = K(_ZQ_NONFINITE);
    for (i = 0; i < PROBE_N_IN; ++i) {
        hostile[1 * PROBE_N_IN + i] = (int16_t)(i % 2u ? -32767 : 32767);
        hostile[2 * PROBE_N_IN + i] = 0;
    }
    hostile[3 * PROBE_N_IN + PROBE_N_IN / 2u] = (int16_t)(K(_CLIP_Q) + 1);
    hostile_flags = PROBE_SYM(_q_batch)(hostile, margin + n, BENCH_HOSTILE_ROWS);
    board_puts("bench ");
    bench_kv("cells", n);
    bench_kv("cycles", t1 - t0);
    bench_kv("calibration", calibration);
    bench_kv("flags", (uint64_t)flags);
    bench_kv("classify_flags", (uint64_t)classify_flags);
    bench_kv("go", go);
    bench_kx("margins", bench_hash(BENCH_HASH0, margin, n * sizeof(int32_t)));
    bench_kx("decided", bench_hash(BENCH_HASH0, decided, n));
    bench_kv("hostile_flags", (uint64_t)hostile_flags);
    bench_kx("hostile_margins", bench_hash(BENCH_HASH0, margin + n, BENCH_HOSTILE_ROWS * sizeof(int32_t)));
    board_puts("\n");
    return 0;
}
