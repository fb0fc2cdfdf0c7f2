/* The Cortex-M check: an artifact's embedded self-test (NAME_selftest, built with
 * -DNAME_WITH_SELFTEST) on the board.  Prints "selftest fails=N err=BITS"; exits with its status. */
#include <string.h>

#include "bench.h"
#include "probe.h"

int main(void)
{
    double err = 0.0;
    uint64_t bits;
    int fails = PROBE_SYM(_selftest)(&err);
    memcpy(&bits, &err, sizeof bits);
    board_puts("selftest ");
    bench_kv("fails", (uint64_t)fails);
    bench_kx("err", bits);
    board_puts("\n");
    return fails != 0;
}
