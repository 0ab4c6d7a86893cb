/*
 * QEMU mps2-an386 (Cortex-M4F) memory map, as QEMU 7.2's hw/arm/mps2.c models the AN386 FPGA image:
 *   SSRAM1 4 MB @ 0x00000000 (code; the vector table is fetched from 0 at reset, VTOR = 0),
 *   SSRAM2/3 4 MB @ 0x20000000 (data).
 * This image is a test bench, not the product: it holds the host register models, a 64 KB RAM
 * flash, log reading and file writing besides the firmware, so it is far larger than the STM32F303
 * image. Its budgets are not the product's; the product's memory figures come from
 * ibb-firmware.elf (tools/ibb/bench_perf.py).
 *
 * Stack: 64 KB at the top of the data RAM. The runner paints a window below its stack pointer
 * before each epoch (main.c) and measures how deep the firmware went.
 * Heap: newlib's stdio (fopen/fprintf of the output files, outside the firmware) allocates its
 * FILE structures; _sbrk (syscalls.c) hands out the region between .bss and the stack.
 */
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}

ENTRY(Reset_Handler)

__stack_size = 64K;

SECTIONS
{
    .isr_vector ORIGIN(CODE) :
    {
        KEEP(*(.isr_vector))
    } > CODE

    .text :
    {
        . = ALIGN(4);
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > CODE

    .init_array (NOLOAD) : { *(.preinit_array*) *(.init_array*) *(.fini_array*) } > CODE
    ASSERT(SIZEOF(.init_array) == 0, "constructors present but startup.c does not run them")

    .data :
    {
        . = ALIGN(4);
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > CODE
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM

    /* Not zeroed at reset (startup.c clears .bss only) and not part of the image QEMU reloads on a
     * system reset: what the watchdog test image keeps across its reset (wdt_test.c). */
    .noinit (NOLOAD) :
    {
        . = ALIGN(4);
        *(.noinit .noinit.*)
        . = ALIGN(4);
    } > RAM

    . = ALIGN(8);
    __heap_start = .;
    end = .;
    __heap_end = ORIGIN(RAM) + LENGTH(RAM) - __stack_size;
    __stack_bottom = __heap_end;
    __stack_top = ORIGIN(RAM) + LENGTH(RAM);
    ASSERT(__heap_start < __heap_end, "RAM full: no room for the heap")

    .ARM.attributes 0 : { *(.ARM.attributes) }
}
