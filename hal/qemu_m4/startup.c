/*
 * Reset and vector table of the QEMU mps2-an386 image (Cortex-M4F).
 *
 * Built with -ffreestanding -fno-tree-loop-distribute-patterns (CMakeLists.txt), so the .data copy
 * and .bss zero loops stay loops (no memcpy/memset before .data exists).
 *
 * Order at reset: FPU on (CPACR CP10/CP11 full access; this file uses no float register),
 * .data copied, .bss zeroed, main(), and its return value becomes QEMU's exit status through
 * SYS_EXIT_EXTENDED. No interrupt is enabled: the replay is a plain loop.
 * A fault prints the stacked PC on the semihosting console and exits with status 3, so a run
 * under a test never hangs.
 */
#include <stdint.h>

#include "semihost.h"

int main(void);
void Reset_Handler(void);
void qemu_fault_report(const uint32_t *frame, uint32_t ipsr);

extern uint32_t __data_start[], __data_end[], __data_load[];
extern uint32_t __bss_start[], __bss_end[];
extern uint32_t __stack_top[];

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define CPACR_CP10_CP11_FULL (0xFu << 20)

typedef void (*qemu_vector_t)(void);

typedef struct {
    uint32_t *initial_sp;
    qemu_vector_t handlers[15];
} qemu_vector_table_t;

static void fault_handler(void);
/* An image may handle the NMI itself (the watchdog test, wdt_test.c); by default it is a fault. */
void NMI_Handler(void) __attribute__((weak, alias("fault_handler")));

__attribute__((section(".isr_vector"), used)) static const qemu_vector_table_t s_vectors = {
    .initial_sp = __stack_top,
    .handlers = {
        Reset_Handler, NMI_Handler, fault_handler /* HardFault */, fault_handler /* MemManage */,
        fault_handler /* BusFault */, fault_handler /* UsageFault */, 0, 0, 0, 0, fault_handler /* SVC */,
        fault_handler /* DebugMon */, 0, fault_handler /* PendSV */, fault_handler /* SysTick */,
    },
};

void Reset_Handler(void)
{
    SCB_CPACR |= CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory");

    const uint32_t *src = __data_load;
    for (uint32_t *dst = __data_start; dst < __data_end; dst++, src++) {
        *dst = *src;
    }
    for (uint32_t *dst = __bss_start; dst < __bss_end; dst++) {
        *dst = 0u;
    }
    sh_exit(main());
}

static void put_hex(char *out, uint32_t v)
{
    for (int i = 7; i >= 0; i--) {
        const uint32_t d = v & 0xFu;
        out[i] = (char)(d < 10u ? '0' + d : 'a' + d - 10u);
        v >>= 4;
    }
}

void qemu_fault_report(const uint32_t *frame, uint32_t ipsr)
{
    char msg[] = "ibb-qemu: fault: exception 0x........ at pc 0x........ lr 0x........\n";
    put_hex(&msg[29], ipsr);
    put_hex(&msg[46], frame[6]);
    put_hex(&msg[60], frame[5]);
    sh_write0(msg);
    sh_exit(3);
}

__attribute__((naked)) static void fault_handler(void)
{
    __asm__ volatile("tst lr, #4\n\t"
                     "ite eq\n\t"
                     "mrseq r0, msp\n\t"
                     "mrsne r0, psp\n\t"
                     "mrs r1, ipsr\n\t"
                     "b qemu_fault_report\n\t");
}
