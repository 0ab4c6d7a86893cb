/*
 * STM32F303VC memory map (hardware.md; RM0316 section 3):
 *   flash 256 KB @ 0x08000000, 2 KB pages; SRAM 40 KB @ 0x20000000; CCM RAM 8 KB @ 0x10000000.
 *
 * Flash: the first 222 KB hold the program; one 2 KB page above it holds the device key; the
 * last 32 KB (16 pages) are reserved for non-volatile data. The linker places nothing in the key
 * page or the data region (no output section is assigned to KEYSLOT or NVDATA):
 *   0x08037800 .. 0x08037FFF   2 KB  (1 page)   device key, written once   __ibb_key_*
 *                                               (hal/stm32f303/key_slot.c; its own hal_flash_t,
 *                                               not reachable through the data region's)
 *   0x08038000 .. 0x0803EFFF  28 KB (14 pages)  event records        __ibb_nv_events_*
 *   0x0803F000 .. 0x0803FFFF   4 KB  (2 pages)  calibration, two     __ibb_nv_calib_*
 *                                               pages so one valid copy survives a power
 *                                               loss during an erase
 * hal_flash_t (board.c) covers the whole reserved region, offset 0 = __ibb_nv_start.
 *
 * CCM (8 KB): CPU-only data at the top (.ccm_bss: the two large UART rings, hal/stm32f303/board.c),
 * the stack below it, taking all the rest (at least 4 KB, checked), growing down to 0x10000000.
 * Why the stack in CCM, and at its bottom:
 *   - an overflow runs off the bottom of CCM into unmapped address space and faults (a bus
 *     fault on the stacking that escalates to a lock-up; the watchdog then resets the box)
 *     instead of silently overwriting data (.bss in SRAM, or the CCM data above the stack);
 *   - CCM is zero-wait and on its own bus, and it cannot be reached by DMA, which this firmware
 *     does not use: neither the stack nor .ccm_bss ever needs DMA (keep it that way: only data
 *     that the CPU alone touches may go to .ccm_bss);
 *   - the static stack bound (docs/performance.md) must stay below the stack's size (the bench
 *     reports the margin, stack_region_margin_bytes); data moved into CCM shrinks the stack.
 * .ccm_bss is zeroed by Reset_Handler like .bss; it is static RAM and counted as such
 * (ram_static_bytes in docs/performance.md).
 * No heap: there is no heap region, and the build fails if malloc/free/_sbrk are linked
 * (hal/stm32f303/post_build.cmake). `end` is defined only so that newlib's _sbrk, if something
 * drags it in, links and is then reported by that check with its name.
 */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 222K
    KEYSLOT (r) : ORIGIN = 0x08037800, LENGTH = 2K
    NVDATA (r)  : ORIGIN = 0x08038000, LENGTH = 32K
    SRAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 40K
    CCM (rw)    : ORIGIN = 0x10000000, LENGTH = 8K
}

ENTRY(Reset_Handler)

IBB_STACK_MIN_BYTES = 4K;

__ibb_nv_start = ORIGIN(NVDATA);
__ibb_nv_end = ORIGIN(NVDATA) + LENGTH(NVDATA);
__ibb_nv_events_start = __ibb_nv_start;
__ibb_nv_events_end = __ibb_nv_start + 28K;
__ibb_nv_calib_start = __ibb_nv_events_end;
__ibb_nv_calib_end = __ibb_nv_end;
__ibb_key_start = ORIGIN(KEYSLOT);
__ibb_key_end = ORIGIN(KEYSLOT) + LENGTH(KEYSLOT);
ASSERT(ORIGIN(FLASH) + LENGTH(FLASH) <= __ibb_key_start, "program region overlaps the key page")
ASSERT(__ibb_key_end <= __ibb_nv_start, "key page overlaps the data region")
ASSERT(__ibb_key_start % 2048 == 0, "key page not on a 2 KB page boundary")

SECTIONS
{
    .isr_vector ORIGIN(FLASH) :
    {
        KEEP(*(.isr_vector))
    } > FLASH

    .text :
    {
        . = ALIGN(4);
        *(.text .text.*)
        *(.glue_7) *(.glue_7t) *(.vfp11_veneer) *(.v4_bx)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    /* Static constructors are not run by startup.c (C only): make sure there are none. */
    .init_array (NOLOAD) : { *(.preinit_array*) *(.init_array*) *(.fini_array*) } > FLASH
    ASSERT(SIZEOF(.init_array) == 0, "constructors present but startup.c does not run them")

    /* SRAM copy of the vector table (startup.c), at the start of SRAM for its 512-byte
     * alignment; filled by Reset_Handler, so not loaded. */
    .ram_vectors ORIGIN(SRAM) (NOLOAD) :
    {
        KEEP(*(.ram_vectors))
    } > SRAM

    .data :
    {
        . = ALIGN(4);
        __data_start = .;
        *(.ramfunc .ramfunc.*)
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > SRAM AT > FLASH
    __data_load = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        __bss_start = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > SRAM

    /* Kept across a reset (the fault record): not zeroed, not loaded. */
    .noinit (NOLOAD) :
    {
        . = ALIGN(4);
        *(.noinit .noinit.*)
        . = ALIGN(4);
    } > SRAM
    end = .;
    __sram_used_end = .;

    .stack (NOLOAD) :
    {
        . = ALIGN(8);
        __stack_bottom = .;
        . = (ORIGIN(CCM) + LENGTH(CCM) - SIZEOF(.ccm_bss)) & ~7;   /* all CCM below the data, 8-aligned */
        __stack_top = .;
    } > CCM
    ASSERT(__stack_bottom == ORIGIN(CCM), "the stack must start at the bottom of CCM (overflow faults)")
    ASSERT(__stack_top - __stack_bottom >= IBB_STACK_MIN_BYTES, "CCM data leaves less than 4 KB of stack")

    .ccm_bss (NOLOAD) :
    {
        . = ALIGN(4);
        __ccm_bss_start = .;
        *(.ccm_bss .ccm_bss.*)
        . = ALIGN(4);
        __ccm_bss_end = .;
    } > CCM
    ASSERT(__ccm_bss_end <= ORIGIN(CCM) + LENGTH(CCM), "CCM data overflows CCM")

    /DISCARD/ :
    {
        *(.ARM.attributes.discard)
    }

    .ARM.attributes 0 : { *(.ARM.attributes) }
}
