/* The board interface (examples/firmware/cortex-m/board/board.h) on the host, so that the Cortex-M
 * check's programs build natively and print the same result lines (no cycle counter: 0). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "board.h"

void board_timer_start(void)
{
}

uint64_t board_cycles(void)
{
    return 0u;
}

void board_puts(const char *s)
{
    fputs(s, stdout);
}

void board_put_u64(uint64_t v)
{
    printf("%llu", (unsigned long long)v);
}

void board_put_hex64(uint64_t v)
{
    printf("%016llx", (unsigned long long)v);
}

void board_exit(int status)
{
    fflush(stdout);
    exit(status);
}
