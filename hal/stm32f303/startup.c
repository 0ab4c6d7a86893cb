/*
 * Reset, vector table and fault capture for the STM32F303.
 *
 * Built with -ffreestanding -fno-tree-loop-distribute-patterns (hal/stm32f303/CMakeLists.txt):
 * gcc would otherwise turn the .data copy and .bss zero loops into memcpy/memset calls.
 *
 * Order at reset:
 *  1. FPU on (CPACR CP10/CP11 full access) before any code that may use a float register;
 *     this file itself uses none.
 *  2. Paint the unused stack (CCM) with a pattern, so stm32_stack_unused() can report the
 *     high-water mark.
 *  3. Copy .data (which includes .ramfunc, the code that must run from SRAM), zero .bss and
 *     .ccm_bss (the CPU-only data above the stack in CCM).
 *  4. Copy the vector table to SRAM and point VTOR at it: during a flash page erase every fetch
 *     from flash stalls for 20-40 ms, including vector fetches; with the table and the tick/UART
 *     handlers in SRAM those interrupts keep being served and no receiver byte is lost.
 *  5. main().
 *
 * The vector table is a struct of one data pointer (initial stack) and an array of function
 * pointers, so it is valid ISO C under -Wpedantic (no object-to-function pointer casts).
 */
#include <stdbool.h>
#include <stdint.h>

#include "irq.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

int main(void);

/* Linker script symbols (stm32f303.ld). */
extern uint32_t __data_start[], __data_end[], __data_load[];
extern uint32_t __bss_start[], __bss_end[];
extern uint32_t __ccm_bss_start[], __ccm_bss_end[];
extern uint32_t __stack_bottom[], __stack_top[];

#define STACK_PAINT 0xA5A5A5A5u
#define FAULT_MAGIC 0x1BB0FA17u

typedef void (*stm32_vector_t)(void);

typedef struct {
    uint32_t *initial_sp;
    stm32_vector_t handlers[15u + STM32_IRQ_COUNT];
} stm32_vector_table_t;

static void default_handler(void);

void NMI_Handler(void) __attribute__((weak, alias("default_handler")));
void MemManage_Handler(void) __attribute__((weak, alias("default_handler")));
void BusFault_Handler(void) __attribute__((weak, alias("default_handler")));
void UsageFault_Handler(void) __attribute__((weak, alias("default_handler")));
void SVC_Handler(void) __attribute__((weak, alias("default_handler")));
void DebugMon_Handler(void) __attribute__((weak, alias("default_handler")));
void PendSV_Handler(void) __attribute__((weak, alias("default_handler")));
void SysTick_Handler(void) __attribute__((weak, alias("default_handler")));
void TIM2_IRQHandler(void) __attribute__((weak, alias("default_handler")));
void USART1_IRQHandler(void) __attribute__((weak, alias("default_handler")));
void USART2_IRQHandler(void) __attribute__((weak, alias("default_handler")));

#define D default_handler
__attribute__((section(".isr_vector"), used)) static const stm32_vector_table_t s_vectors = {
    .initial_sp = __stack_top,
    .handlers = {
        Reset_Handler, NMI_Handler, HardFault_Handler, MemManage_Handler, BusFault_Handler,
        UsageFault_Handler, 0, 0, 0, 0, SVC_Handler, DebugMon_Handler, 0, PendSV_Handler,
        SysTick_Handler,
        /* IRQ 0..9: WWDG PVD TAMP_STAMP RTC_WKUP FLASH RCC EXTI0 EXTI1 EXTI2_TSC EXTI3 */
        D, D, D, D, D, D, D, D, D, D,
        /* 10..19: EXTI4 DMA1_CH1..CH7 ADC1_2 USB_HP_CAN_TX */
        D, D, D, D, D, D, D, D, D, D,
        /* 20..27: USB_LP_CAN_RX0 CAN_RX1 CAN_SCE EXTI9_5 TIM1_BRK_TIM15 TIM1_UP_TIM16
         *         TIM1_TRG_COM_TIM17 TIM1_CC */
        D, D, D, D, D, D, D, D,
        /* 28: TIM2 */
        TIM2_IRQHandler,
        /* 29..36: TIM3 TIM4 I2C1_EV I2C1_ER I2C2_EV I2C2_ER SPI1 SPI2 */
        D, D, D, D, D, D, D, D,
        /* 37: USART1, 38: USART2 */
        USART1_IRQHandler, USART2_IRQHandler,
        /* 39..49: USART3 EXTI15_10 RTC_ALARM USB_WKUP TIM8_BRK TIM8_UP TIM8_TRG_COM TIM8_CC
         *         ADC3 (48, 49 reserved) */
        D, D, D, D, D, D, D, D, D, D, D,
        /* 50..59: (50 reserved) SPI3 UART4 UART5 TIM6_DAC TIM7 DMA2_CH1..CH4 */
        D, D, D, D, D, D, D, D, D, D,
        /* 60..69: DMA2_CH5 ADC4 (62, 63 reserved) COMP1_2_3 COMP4_5_6 COMP7 (67..69 reserved) */
        D, D, D, D, D, D, D, D, D, D,
        /* 70..79: (70..73 reserved) USB_HP USB_LP USB_WKUP_RMP (77..79 reserved) */
        D, D, D, D, D, D, D, D, D, D,
        /* 80: reserved, 81: FPU */
        D, D,
    },
};
#undef D

/* The SRAM copy, placed first in SRAM by the linker script (section .ram_vectors) so the
 * alignment costs no padding. VTOR needs the table aligned to its size rounded up to a power
 * of two: 98 words -> 512 bytes. */
static stm32_vector_table_t s_ram_vectors __attribute__((section(".ram_vectors"), aligned(512)));

static stm32_fault_record_t s_fault __attribute__((section(".noinit")));
static uint32_t s_reset_flags;

void Reset_Handler(void)
{
    SCB_CPACR |= SCB_CPACR_CP10_CP11_FULL;
    stm32_dsb();
    stm32_isb();

    /* Paint from the bottom of the stack up to a little below the current stack pointer. */
    const uint32_t sp = stm32_get_msp();
    for (volatile uint32_t *p = __stack_bottom; (uint32_t)p + 64u < sp; p++) {
        *p = STACK_PAINT;
    }

    const uint32_t *src = __data_load;
    for (uint32_t *dst = __data_start; dst < __data_end; dst++, src++) {
        *dst = *src;
    }
    for (uint32_t *dst = __bss_start; dst < __bss_end; dst++) {
        *dst = 0u;
    }
    for (uint32_t *dst = __ccm_bss_start; dst < __ccm_bss_end; dst++) {
        *dst = 0u; /* CPU-only data above the stack in CCM (stm32f303.ld) */
    }

    s_ram_vectors.initial_sp = s_vectors.initial_sp;
    for (uint32_t i = 0; i < sizeof(s_vectors.handlers) / sizeof(s_vectors.handlers[0]); i++) {
        s_ram_vectors.handlers[i] = s_vectors.handlers[i];
    }
    stm32_dsb();
    SCB->VTOR = (uint32_t)&s_ram_vectors;
    stm32_dsb();
    stm32_isb();

    s_reset_flags = RCC->CSR;
    RCC->CSR |= RCC_CSR_RMVF;

    (void)main();
    for (;;) {
        stm32_wfi();
    }
}

static uint32_t fault_check(const stm32_fault_record_t *f)
{
    return ~(f->magic ^ f->count ^ f->pc ^ f->lr ^ f->psr ^ f->cfsr ^ f->hfsr ^ f->bfar ^ f->mmfar);
}

void stm32_system_reset(void)
{
    stm32_dsb();
    SCB->AIRCR = SCB_AIRCR_VECTKEY | SCB_AIRCR_SYSRESETREQ;
    stm32_dsb();
    for (;;) {
    }
}

/* Called from the trampolines below with the exception stack frame (r0 r1 r2 r3 r12 lr pc
 * xpsr) and the IPSR. The frame is only read when it lies inside the stack: after a stack
 * overflow it does not, and reading it would fault again. */
void stm32_fault_capture(const uint32_t *frame, uint32_t ipsr);
__attribute__((used)) void stm32_fault_capture(const uint32_t *frame, uint32_t ipsr)
{
    const uint32_t count = (s_fault.magic == FAULT_MAGIC && s_fault.check == fault_check(&s_fault))
                               ? s_fault.count + 1u
                               : 1u;
    s_fault.magic = FAULT_MAGIC;
    s_fault.count = count;
    const uint32_t f = (uint32_t)frame;
    if (f >= (uint32_t)__stack_bottom && f + 32u <= (uint32_t)__stack_top) {
        s_fault.lr = frame[5];
        s_fault.pc = frame[6];
        s_fault.psr = frame[7];
    } else {
        s_fault.lr = 0u;
        s_fault.pc = 0u;
        s_fault.psr = 0u;
    }
    s_fault.psr = (s_fault.psr & ~0x1FFu) | (ipsr & 0x1FFu); /* exception number in the low bits */
    s_fault.cfsr = SCB->CFSR;
    s_fault.hfsr = SCB->HFSR;
    s_fault.bfar = SCB->BFAR;
    s_fault.mmfar = SCB->MMFAR;
    s_fault.check = fault_check(&s_fault);
    /* A black box restarts rather than hangs; main() reports the record after the reset. */
    stm32_system_reset();
}

/* Pick the stack the exception frame was pushed to (EXC_RETURN bit 2), pass it and IPSR on. */
__attribute__((naked)) void HardFault_Handler(void)
{
    __asm__ volatile("tst lr, #4\n\t"
                     "ite eq\n\t"
                     "mrseq r0, msp\n\t"
                     "mrsne r0, psp\n\t"
                     "mrs r1, ipsr\n\t"
                     "b stm32_fault_capture\n\t");
}

/* An interrupt nobody enabled, or an unexpected exception: treated as a fault. */
__attribute__((naked)) static void default_handler(void)
{
    __asm__ volatile("tst lr, #4\n\t"
                     "ite eq\n\t"
                     "mrseq r0, msp\n\t"
                     "mrsne r0, psp\n\t"
                     "mrs r1, ipsr\n\t"
                     "b stm32_fault_capture\n\t");
}

bool stm32_fault_take(stm32_fault_record_t *out)
{
    const bool valid = s_fault.magic == FAULT_MAGIC && s_fault.check == fault_check(&s_fault);
    if (valid && out != 0) {
        *out = s_fault;
    }
    s_fault.magic = 0u;
    s_fault.check = 0u;
    return valid;
}

uint32_t stm32_reset_flags(void)
{
    return s_reset_flags;
}

uint32_t stm32_stack_unused(void)
{
    const volatile uint32_t *p = __stack_bottom;
    while (p < __stack_top && *p == STACK_PAINT) {
        p++;
    }
    return (uint32_t)((const volatile uint8_t *)p - (const volatile uint8_t *)__stack_bottom);
}
