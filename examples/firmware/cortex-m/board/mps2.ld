/* Memory map of the QEMU MPS2 boards (mps2-an385, mps2-an386, mps2-an500): 4 MB of ZBT SSRAM at 0
 * for code and read-only data (the embedded scan too), 4 MB at 0x20000000 for data, bss and the
 * stack.  A real board: set FLASH and RAM to its memories (README.md "On a real board"). */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(Reset_Handler)
STACK_SIZE = DEFINED(STACK_SIZE) ? STACK_SIZE : 16K;

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(8);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    .data :
    {
        __data_start = .;
        *(.data*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);
    .bss (NOLOAD) :
    {
        __bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM
    .stack (NOLOAD) : { . = ALIGN(8); . += STACK_SIZE; } > RAM
    __stack_top = ORIGIN(RAM) + LENGTH(RAM);
    ASSERT(__bss_end + STACK_SIZE <= __stack_top, "RAM overflow: data, bss and the stack do not fit")
}
