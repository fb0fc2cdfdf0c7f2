/* Board support for the QEMU models of the Arm MPS2 boards that travkan-codegen's firmware check
 * runs on (qemu-system-arm -M mps2-an385 | mps2-an386 | mps2-an500): start-up (startup.c),
 * console and exit through semihosting (semihost.c), and a cycle counter from SysTick (systick.c).
 * No heap, no libc beyond what the compiler calls (memcpy, memset).
 *
 * On a real board replace semihost.c by a UART driver and set BOARD_CPU_HZ to the core clock
 * (README.md "On a real board").
 */
#ifndef BOARD_H
#define BOARD_H
#include <stdint.h>

/* The MPS2 FPGA images clock the core (and SysTick) at 25 MHz. */
#ifndef BOARD_CPU_HZ
#define BOARD_CPU_HZ 25000000u
#endif

/* Start the SysTick counter (the core clock, 24 bits, wraps counted by its interrupt). */
void board_timer_start(void);
/* Core clock cycles since board_timer_start().  Under qemu-system-arm -icount shift=0 each
 * instruction takes 1 ns of virtual time, so at 25 MHz one tick is 40 instructions. */
uint64_t board_cycles(void);

/* Console: a NUL-terminated string, an unsigned number in decimal, a 64-bit pattern in hex. */
void board_puts(const char *s);
void board_put_u64(uint64_t v);
void board_put_hex64(uint64_t v);

/* End the program: QEMU exits with 0 for status 0, 1 otherwise. */
void board_exit(int status) __attribute__((noreturn));

#endif
