/* Shared by the Cortex-M check's programs (scripts/firmware/cortexm.py): key=value lines on the
 * board console, an FNV-1a hash of result bits (so that the host and the emulated core can be
 * compared exactly), the embedded data (bench_data.S: the file the check chose, via .incbin) and
 * the instruction-count calibration of the board's cycle counter. */
#ifndef BENCH_H
#define BENCH_H
#include <stddef.h>
#include <stdint.h>

#include "board.h"

extern const unsigned char bench_data[], bench_data_end[];

static inline uint64_t bench_hash(uint64_t h, const void *p, size_t n)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; ++i) {
        h = (h ^ b[i]) * 0x100000001b3u;
    }
    return h;
}

#define BENCH_HASH0 0xcbf29ce484222325u

static inline void bench_kv(const char *key, uint64_t value)
{
    board_puts(key);
    board_puts("=");
    board_put_u64(value);
    board_puts(" ");
}

static inline void bench_kx(const char *key, uint64_t value)
{
    board_puts(key);
    board_puts("=");
    board_put_hex64(value);
    board_puts(" ");
}

/* Cycles of a loop of exactly 2 * BENCH_CALIBRATION_LOOPS + 1 instructions (subs; bne; and the
 * mov), so that the check can turn cycles into instructions (-icount shift=0: 1 ns each). */
#define BENCH_CALIBRATION_LOOPS 100000u
static inline uint64_t bench_calibration_cycles(void)
{
#if defined(__arm__)
    uint64_t t0, t1;
    uint32_t n = BENCH_CALIBRATION_LOOPS;
    t0 = board_cycles();
    __asm__ volatile("mov r0, %0\n1:\n\tsubs r0, r0, #1\n\tbne 1b" : : "r"(n) : "r0", "cc");
    t1 = board_cycles();
    return t1 - t0;
#else
    return 0u;
#endif
}

#endif
