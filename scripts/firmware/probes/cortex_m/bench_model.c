/* The Cortex-M check, a model artifact (the NAME_f32_batch API): the embedded cells (bench_data:
 * float32 rows of PROBE_N_IN raw features) through one NAME_f32_batch call, timed with the board's
 * cycle counter, then rows that exercise the input policy (NaN, +-Inf, 1e38, zero, a subnormal).
 * Prints one line of key=value pairs; the hashes let the check compare the result bits with the
 * host build of this same file (decisions: cells within BENCH_TIE of the threshold count as ties,
 * which libm's last bits may decide either way). */
#include <math.h>
#include <string.h>

#include "bench.h"
#include "probe.h"

#ifndef BENCH_MAX_CELLS
#define BENCH_MAX_CELLS 8192
#endif
#ifndef PROBE_THRESHOLD
#define PROBE_THRESHOLD 0.0f
#endif
#define BENCH_HOSTILE_ROWS 6
#define BENCH_TIE 1e-3f

static float logits[BENCH_MAX_CELLS * PROBE_N_OUT];
static float hostile[BENCH_HOSTILE_ROWS * PROBE_N_IN];

int main(void)
{
    const float *x = (const float *)(const void *)bench_data;
    const size_t n = (size_t)(bench_data_end - bench_data) / (sizeof(float) * PROBE_N_IN);
    uint64_t calibration, t0, t1, outputs, decisions = BENCH_HASH0, exact = BENCH_HASH0;
    size_t i, traversable = 0, ties = 0;
    int flags, hostile_flags;
    board_timer_start();
    calibration = bench_calibration_cycles();
    if (n > BENCH_MAX_CELLS) {
        board_puts("bench: more cells than BENCH_MAX_CELLS\n");
        return 1;
    }
    t0 = board_cycles();
    flags = PROBE_SYM(_f32_batch)(x, logits, n);
    t1 = board_cycles();
    outputs = bench_hash(BENCH_HASH0, logits, n * PROBE_N_OUT * sizeof(float));
    for (i = 0; i < n; ++i) {
        const float m = logits[i * PROBE_N_OUT + 1] - logits[i * PROBE_N_OUT];
        const unsigned char go = (unsigned char)(m > PROBE_THRESHOLD);
        /* a margin within BENCH_TIE of the threshold is a tie: libm's last bits may decide it */
        const unsigned char d = fabsf(m - PROBE_THRESHOLD) <= BENCH_TIE ? 2u : go;
        traversable += go;
        ties += d == 2u;
        exact = bench_hash(exact, &go, 1);
        decisions = bench_hash(decisions, &d, 1);
    }
    for (i = 0; i < BENCH_HOSTILE_ROWS * PROBE_N_IN; ++i) {
        hostile[i] = x[i % PROBE_N_IN];
    }
    hostile[0 * PROBE_N_IN] = NAN;
    hostile[1 * PROBE_N_IN + PROBE_N_IN / 2] = INFINITY;
    hostile[2 * PROBE_N_IN] = -INFINITY;
    for (i = 0; i < PROBE_N_IN; ++i) {
        hostile[3 * PROBE_N_IN + i] = 1e38f;
        hostile[4 * PROBE_N_IN + i] = 0.0f;
        hostile[5 * PROBE_N_IN + i] = 1e-40f;
    }
    hostile_flags = PROBE_SYM(_f32_batch)(hostile, logits, BENCH_HOSTILE_ROWS);
    board_puts("bench ");
    bench_kv("cells", n);
    bench_kv("cycles", t1 - t0);
    bench_kv("calibration", calibration);
    bench_kv("flags", (uint64_t)flags);
    bench_kv("traversable", traversable);
    bench_kv("ties", ties);
    bench_kx("decisions", decisions);
    bench_kx("decisions_exact", exact);
    bench_kx("logits", outputs);
    bench_kv("hostile_flags", (uint64_t)hostile_flags);
    bench_kx("hostile_logits", bench_hash(BENCH_HASH0, logits, BENCH_HOSTILE_ROWS * PROBE_N_OUT * sizeof(float)));
    board_puts("\n");
    return 0;
}
