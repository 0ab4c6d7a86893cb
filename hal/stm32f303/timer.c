/*
 * Microsecond clock and epoch tick, both on TIM2 (the F303's 32-bit general-purpose timer).
 *
 * TIM2 counts at 1 MHz (prescaler = TIM2 clock / 1 MHz - 1) and wraps every 2^32 us (71.6 min).
 * stm32_now_us() extends it to 64 bits: it remembers the last value read and counts a wrap
 * whenever the counter went backwards. That is correct as long as it runs at least once per
 * wrap period; the epoch interrupt calls it every tick, so it always does.
 *
 * The epoch tick is channel 1 in output-compare (frozen) mode: each interrupt moves CCR1 one
 * period ahead, so the tick has no cumulative drift against the clock. If the interrupt was
 * served more than one period late (it should not be: it runs from SRAM and nothing masks
 * interrupts for long), the compare value would lie in the past and the next match would come
 * only after a 71-minute wrap; the handler detects that, re-arms one period from now and counts
 * the lost slots (stm32_ticks_skipped()).
 */
#include <stdint.h>

#include "hal/err.h"
#include "irq.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

static volatile uint32_t s_hi;      /* wraps of the 32-bit counter */
static volatile uint32_t s_last;    /* last counter value seen */
static volatile uint32_t s_ticks;   /* epoch ticks since start (ISR writes) */
static uint32_t s_ticks_seen;       /* ticks consumed by stm32_tick_wait */
static volatile uint32_t s_skipped;
static uint32_t s_period_us = 5000u;

/* The counter read and the wrap bookkeeping, with interrupts masked so the ISR and the main
 * loop cannot interleave between reading s_last and writing it. */
STM32_RAMFUNC static void clock_sample(uint32_t *hi, uint32_t *lo)
{
    const uint32_t primask = stm32_irq_save();
    const uint32_t c = TIM2->CNT;
    if (c < s_last) {
        s_hi = s_hi + 1u;
    }
    s_last = c;
    *hi = s_hi;
    *lo = c;
    stm32_irq_restore(primask);
}

uint64_t stm32_now_us(void)
{
    uint32_t hi, lo;
    clock_sample(&hi, &lo);
    return ((uint64_t)hi << 32) | lo;
}

uint32_t stm32_us32(void)
{
    return TIM2->CNT;
}

void stm32_delay_us(uint32_t us)
{
    const uint32_t start = TIM2->CNT;
    while ((uint32_t)(TIM2->CNT - start) < us) {
    }
}

STM32_RAMFUNC void TIM2_IRQHandler(void)
{
    if ((TIM2->SR & TIM_SR_CC1IF) != 0u) {
        TIM2->SR = ~TIM_SR_CC1IF; /* rc_w0: writing 1 elsewhere leaves the other flags */
        uint32_t hi, now;
        clock_sample(&hi, &now);
        (void)hi;
        uint32_t next = TIM2->CCR1 + s_period_us;
        if ((int32_t)(next - now) <= 0) {
            /* late by more than a period: re-arm from now, count what was lost */
            s_skipped = s_skipped + (now - TIM2->CCR1) / s_period_us;
            next = now + s_period_us;
        }
        TIM2->CCR1 = next;
        s_ticks = s_ticks + 1u;
    }
}

int stm32_timer_init(uint32_t epoch_hz)
{
    const stm32_clocks_t *clk = stm32_clocks();
    if (epoch_hz == 0u || epoch_hz > 10000u || clk->tim_apb1_hz % 1000000u != 0u) {
        return IBB_EINVAL;
    }
    s_period_us = 1000000u / epoch_hz;

    RCC->APB1ENR |= RCC_APB1_TIM2;
    (void)RCC->APB1ENR;
    TIM2->CR1 = 0u;
    TIM2->PSC = clk->tim_apb1_hz / 1000000u - 1u;
    TIM2->ARR = 0xFFFFFFFFu;
    TIM2->CNT = 0u;
    TIM2->CR1 = TIM_CR1_URS;  /* the UG below must not raise an update interrupt */
    TIM2->EGR = TIM_EGR_UG;   /* load the prescaler now, not at the first overflow */
    TIM2->SR = 0u;
    TIM2->CCMR1 = 0u;         /* channel 1: output compare, frozen (no pin) */
    TIM2->CCR1 = s_period_us;
    TIM2->DIER = TIM_DIER_CC1IE;
    s_hi = 0u;
    s_last = 0u;
    s_ticks = 0u;
    s_ticks_seen = 0u;
    stm32_nvic_enable(STM32_IRQ_TIM2, 2u);
    TIM2->CR1 |= TIM_CR1_CEN;
    return IBB_OK;
}

uint32_t stm32_tick_wait(void)
{
    stm32_irq_disable();
    while (s_ticks == s_ticks_seen) {
        /* WFI wakes on a pending interrupt even with PRIMASK set; the handler runs once
         * interrupts are enabled again, so no tick can slip between the test and the sleep. */
        stm32_wfi();
        stm32_irq_enable();
        stm32_irq_disable();
    }
    const uint32_t t = s_ticks;
    stm32_irq_enable();
    const uint32_t n = t - s_ticks_seen;
    s_ticks_seen = t;
    return n;
}

uint32_t stm32_ticks_skipped(void)
{
    return s_skipped;
}
