/* Cycle counter from SysTick: the 24-bit down-counter on the core clock, its wraps counted by the
 * SysTick interrupt (the one writable global of the board support, never of generated code). */
#include <stdint.h>

#include "board.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define SYST_RELOAD 0x00FFFFFFu

static volatile uint32_t board_systick_wraps;

void SysTick_Handler(void);
void SysTick_Handler(void)
{
    board_systick_wraps += 1u;
}

void board_timer_start(void)
{
    SYST_CSR = 0u;
    SYST_RVR = SYST_RELOAD;
    SYST_CVR = 0u;
    board_systick_wraps = 0u;
    SYST_CSR = 7u;  /* core clock, interrupt on wrap, enabled */
    while (SYST_CVR == 0u) {
        /* the first tick loads the reload value */
    }
}

uint64_t board_cycles(void)
{
    uint32_t wraps, value;
    do {
        wraps = board_systick_wraps;
        value = SYST_CVR;
    } while (wraps != board_systick_wraps);
    return (uint64_t)wraps * (SYST_RELOAD + 1u) + (SYST_RELOAD - value);
}
