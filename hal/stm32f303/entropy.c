/*
 * Noise for the console's challenge nonces (console_hooks_t.random) on a chip without a random
 * generator: ADC1 converts the internal temperature sensor (channel 16) with a short sampling time,
 * and the two least significant bits of each 12-bit result, which thermal and quantisation noise
 * keep moving, are collected; each output byte takes four conversions and is mixed with the low
 * byte of the TIM2 microsecond counter. The console hashes these bytes with its own pool (byte
 * arrival times, poll clock, a counter: firmware/console/console_auth.c), so they add to the
 * nonce's unpredictability and are never used raw.
 *
 * What it is worth (docs/security.md): not measured on a board here. The low bits of an ADC
 * reading of a slowly changing voltage are a commonly used weak source; their entropy per sample
 * depends on the chip, temperature and supply noise, and an attacker who controls the supply or
 * the temperature can bias them. TIM2 runs from the same clock as the CPU and the ADC, so it adds
 * little. Nothing here is suitable for generating keys: the device key is provisioned from outside.
 *
 * ADC start-up (RM0316 15.3.6-15.3.9), once, at the first call: clock HCLK/2 (36 MHz, synchronous),
 * voltage regulator on (10 us), single-ended calibration, enable, temperature sensor on (its
 * start-up: 10 us). A conversion with 19.5 sampling cycles takes 32 ADC cycles, ~0.9 us. Every wait
 * is bounded by TIM2.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

#define ADC_WAIT_US 200u
#define ADC_SMP_19_5 4u    /* SMPx code for 19.5 ADC clock cycles */

static int s_adc_rc = 1;   /* 1: not started yet; then IBB_OK or the start-up error */

/* Also bounded by a loop count, should TIM2 not run (its start-up failed): at 72 MHz a loop pass
 * takes more than 50 ns, so the cap is above 1 ms. */
#define SPIN_CAP 20000u

static void delay_us(uint32_t us)
{
    const uint32_t t0 = TIM2->CNT;
    for (uint32_t n = 0; (uint32_t)(TIM2->CNT - t0) <= us && n < SPIN_CAP; n++) {
    }
}

/* Wait until (reg & mask) == want, at most ADC_WAIT_US. */
static int wait_bits(volatile uint32_t *reg, uint32_t mask, uint32_t want)
{
    const uint32_t t0 = TIM2->CNT;
    for (uint32_t n = 0; (*reg & mask) != want; n++) {
        if ((uint32_t)(TIM2->CNT - t0) > ADC_WAIT_US || n >= SPIN_CAP) {
            return IBB_ETIMEDOUT;
        }
    }
    return IBB_OK;
}

__attribute__((noinline)) static int adc_start(void) /* out of line: -8 B (measured; LTO inlined it) */
{
    RCC->AHBENR |= RCC_AHBENR_ADC12;
    (void)RCC->AHBENR;
    ADC12_CCR = (ADC12_CCR & ~ADC12_CCR_CKMODE_MASK) | ADC12_CCR_CKMODE_HCLK_DIV2 | ADC12_CCR_TSEN;
    /* Regulator: from the reset state (10) through 00 to 01, then 10 us. */
    ADC1->CR &= ~ADC_CR_ADVREGEN_MASK;
    ADC1->CR |= ADC_CR_ADVREGEN_ON;
    delay_us(10u);
    ADC1->CR &= ~ADC_CR_ADCALDIF;
    ADC1->CR |= ADC_CR_ADCAL;
    int rc = wait_bits(&ADC1->CR, ADC_CR_ADCAL, 0u);
    if (rc != IBB_OK) {
        return rc;
    }
    delay_us(1u); /* ADEN may be set 4 ADC clock cycles after ADCAL cleared */
    ADC1->ISR = ADC_ISR_ADRDY;
    ADC1->CR |= ADC_CR_ADEN;
    rc = wait_bits(&ADC1->ISR, ADC_ISR_ADRDY, ADC_ISR_ADRDY);
    if (rc != IBB_OK) {
        return rc;
    }
    ADC1->CFGR = ADC_CFGR_OVRMOD; /* 12-bit, right-aligned, single conversion, overwrite on overrun */
    ADC1->SMPR2 = (ADC1->SMPR2 & ~(7u << ADC_SMPR2_SMP16_SHIFT)) | (ADC_SMP_19_5 << ADC_SMPR2_SMP16_SHIFT);
    ADC1->SQR1 = ADC_CH_TEMPSENSOR << ADC_SQR1_SQ1_SHIFT; /* one conversion (L = 0): channel 16 */
    delay_us(10u); /* temperature sensor start-up */
    return IBB_OK;
}

static int convert(uint32_t *out)
{
    ADC1->ISR = ADC_ISR_EOC | ADC_ISR_OVR;
    ADC1->CR |= ADC_CR_ADSTART;
    const int rc = wait_bits(&ADC1->ISR, ADC_ISR_EOC, ADC_ISR_EOC);
    if (rc != IBB_OK) {
        return rc;
    }
    *out = ADC1->DR; /* reading DR clears EOC */
    return IBB_OK;
}

int stm32_entropy(void *ctx, uint8_t *buf, size_t n)
{
    (void)ctx;
    if (buf == NULL && n > 0u) {
        return IBB_EINVAL;
    }
    if (s_adc_rc == 1) {
        s_adc_rc = adc_start();
    }
    if (s_adc_rc != IBB_OK) {
        return s_adc_rc;
    }
    for (size_t i = 0; i < n; i++) {
        uint32_t acc = 0;
        for (unsigned j = 0; j < 4u; j++) {
            uint32_t v = 0;
            const int rc = convert(&v);
            if (rc != IBB_OK) {
                return rc;
            }
            acc = (acc << 2) | (v & 3u);
        }
        buf[i] = (uint8_t)(acc ^ TIM2->CNT);
    }
    return IBB_OK;
}
