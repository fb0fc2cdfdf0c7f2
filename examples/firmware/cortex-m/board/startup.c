/* Start-up for the Cortex-M3/M4F/M7 MPS2 boards: the vector table, .data copied from flash and
 * .bss zeroed (symbols of mps2.ld), the FPU enabled where the core has one, then main(); its return
 * value ends the program (board_exit).  A fault prints its name and exits with status 1. */
#include <stdint.h>

#include "board.h"

extern uint32_t __data_load[], __data_start[], __data_end[], __bss_start[], __bss_end[], __stack_top[];
int main(void);
void Reset_Handler(void);
void SysTick_Handler(void);
static void fault(const char *what);

static void NMI_Handler(void) { fault("NMI"); }
static void HardFault_Handler(void) { fault("HardFault"); }
static void MemManage_Handler(void) { fault("MemManage"); }
static void BusFault_Handler(void) { fault("BusFault"); }
static void UsageFault_Handler(void) { fault("UsageFault"); }
static void Other_Handler(void) { fault("unexpected exception"); }

typedef void (*board_handler)(void);

/* Cortex-M vector table: the initial stack pointer, then reset and the system exceptions. */
__attribute__((section(".vectors"), used)) static const struct {
    uint32_t *stack_top;
    board_handler handler[15];
} board_vectors = {
    __stack_top,
    {Reset_Handler, NMI_Handler, HardFault_Handler, MemManage_Handler, BusFault_Handler, UsageFault_Handler, 0, 0, 0,
     0, Other_Handler, Other_Handler, 0, Other_Handler, SysTick_Handler},
};

static void fault(const char *what)
{
    board_puts("fault: ");
    board_puts(what);
    board_puts("\n");
    board_exit(1);
}

void Reset_Handler(void)
{
    uint32_t *src = __data_load, *dst = __data_start;
    while (dst < __data_end) {
        *dst++ = *src++;
    }
    for (dst = __bss_start; dst < __bss_end; ++dst) {
        *dst = 0u;
    }
#if defined(__ARM_FP)
    /* CPACR: full access to coprocessors 10 and 11 (the FPU) */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    board_exit(main());
}
