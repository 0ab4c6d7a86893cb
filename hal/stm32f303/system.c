/*
 * System clock, watchdog and device identity.
 *
 * Clock tree (RM0316 section 9): the STM32F3DISCOVERY feeds the F303 an 8 MHz clock from the
 * ST-LINK's MCO, not a crystal, so the HSE must run in bypass mode (HSEBYP set before HSEON).
 *   HSE 8 MHz -> PREDIV /1 -> PLL x9 = 72 MHz SYSCLK; AHB /1 = 72 MHz; APB1 /2 = 36 MHz
 *   (its maximum), APB2 /1 = 72 MHz. Flash: 2 wait states (48 < HCLK <= 72 MHz) and prefetch,
 *   set before the switch. TIM2 runs at 2 x PCLK1 = 72 MHz because APB1 is divided.
 * The I2C1 kernel clock stays on the 8 MHz HSI (the RM0316 timing tables are given for it) and
 * USART1 is switched to SYSCLK so its rate does not depend on the APB2 prescaler.
 */
#include <stdint.h>

#include "stm32f303/board.h"
#include "stm32f303/regs.h"

#define HSE_STARTUP_LOOPS 200000u /* ~100 ms at 8 MHz HSI; a bypassed HSE is ready at once */
#define PLL_LOCK_LOOPS 200000u
#define SWITCH_LOOPS 200000u

static stm32_clocks_t s_clocks;

static bool wait_set(volatile uint32_t *reg, uint32_t mask, uint32_t value, uint32_t loops)
{
    while (loops-- > 0u) {
        if ((*reg & mask) == value) {
            return true;
        }
    }
    return false;
}

void stm32_clock_init(stm32_clocks_t *out)
{
    stm32_clocks_t c = {8000000u, 8000000u, 8000000u, 8000000u, 8000000u, false, false};

    /* Make sure we run from the HSI with the PLL off (true after reset; also after a debugger
     * reset that left the PLL on). */
    RCC->CR |= RCC_CR_HSION;
    (void)wait_set(&RCC->CR, RCC_CR_HSIRDY, RCC_CR_HSIRDY, HSE_STARTUP_LOOPS);
    RCC->CFGR = (RCC->CFGR & ~RCC_CFGR_SW_MASK) | RCC_CFGR_SW_HSI;
    (void)wait_set(&RCC->CFGR, RCC_CFGR_SWS_MASK, 0u, SWITCH_LOOPS);
    RCC->CR &= ~RCC_CR_PLLON;
    (void)wait_set(&RCC->CR, RCC_CR_PLLRDY, 0u, PLL_LOCK_LOOPS);

    /* Wait states first: raising the clock with too few corrupts instruction fetches. */
    FLASH->ACR = (FLASH->ACR & ~FLASH_ACR_LATENCY_MASK) | FLASH_ACR_LATENCY_2WS | FLASH_ACR_PRFTBE;

    RCC->CR &= ~RCC_CR_HSEON;
    RCC->CR |= RCC_CR_HSEBYP; /* only writable while HSEON = 0 */
    RCC->CR |= RCC_CR_HSEON;
    c.hse_ok = wait_set(&RCC->CR, RCC_CR_HSERDY, RCC_CR_HSERDY, HSE_STARTUP_LOOPS);

    uint32_t cfgr = RCC->CFGR;
    cfgr &= ~(RCC_CFGR_HPRE_MASK | RCC_CFGR_PPRE1_MASK | RCC_CFGR_PPRE2_MASK |
              RCC_CFGR_PLLSRC_HSE_PREDIV | RCC_CFGR_PLLXTPRE | RCC_CFGR_PLLMUL_MASK);
    cfgr |= RCC_CFGR_PPRE1_DIV2;
    uint32_t pll_hz;
    if (c.hse_ok) {
        RCC->CFGR2 &= ~RCC_CFGR2_PREDIV_MASK;          /* HSE / 1 */
        cfgr |= RCC_CFGR_PLLSRC_HSE_PREDIV | RCC_CFGR_PLLMUL(9u);
        pll_hz = 72000000u;
    } else {
        RCC->CR &= ~(RCC_CR_HSEON);
        RCC->CR &= ~(RCC_CR_HSEBYP);
        cfgr |= RCC_CFGR_PLLMUL(16u);                    /* HSI / 2 x 16 */
        pll_hz = 64000000u;
    }
    RCC->CFGR = cfgr;
    /* APB1 is /2 from here on, also if the PLL fails and SYSCLK stays on the HSI. */
    c.pclk1_hz = c.sysclk_hz / 2u;
    c.tim_apb1_hz = c.sysclk_hz;

    RCC->CR |= RCC_CR_PLLON;
    c.pll_ok = wait_set(&RCC->CR, RCC_CR_PLLRDY, RCC_CR_PLLRDY, PLL_LOCK_LOOPS);
    if (c.pll_ok) {
        RCC->CFGR = (RCC->CFGR & ~RCC_CFGR_SW_MASK) | RCC_CFGR_SW_PLL;
        c.pll_ok = wait_set(&RCC->CFGR, RCC_CFGR_SWS_MASK, RCC_CFGR_SWS_PLL, SWITCH_LOOPS);
    }
    if (c.pll_ok) {
        c.sysclk_hz = pll_hz;
        c.hclk_hz = pll_hz;
        c.pclk1_hz = pll_hz / 2u;
        c.pclk2_hz = pll_hz;
        c.tim_apb1_hz = pll_hz; /* 2 x PCLK1 */
    }

    /* Kernel clocks: USART1 from SYSCLK, USART2 from PCLK1, I2C1 from the HSI (defaults for
     * the last two, written out so a warm start cannot inherit something else). */
    uint32_t cfgr3 = RCC->CFGR3;
    cfgr3 &= ~(RCC_CFGR3_USART1SW_MASK | RCC_CFGR3_USART2SW_MASK | RCC_CFGR3_I2C1SW_SYSCLK);
    cfgr3 |= RCC_CFGR3_USART1SW_SYSCLK;
    RCC->CFGR3 = cfgr3;

    s_clocks = c;
    if (out != 0) {
        *out = c;
    }
}

const stm32_clocks_t *stm32_clocks(void)
{
    return &s_clocks;
}

/* Also changes the timeout of a running watchdog (the IWDG cannot be stopped once started). */
void stm32_iwdg_start(uint32_t timeout_ms)
{
    /* LSI ~40 kHz / 32 = 1250 Hz -> 0.8 ms per count, 12-bit reload (max ~3.3 s). */
    uint32_t reload = (timeout_ms * 5u) / 4u;
    if (reload < 1u) {
        reload = 1u;
    }
    if (reload > 0xFFFu) {
        reload = 0xFFFu;
    }
    DBGMCU_APB1_FZ |= DBGMCU_APB1_FZ_IWDG | DBGMCU_APB1_FZ_TIM2;
    IWDG->KR = IWDG_KEY_START; /* also starts the LSI */
    IWDG->KR = IWDG_KEY_UNLOCK;
    IWDG->PR = 3u;             /* /32 */
    IWDG->RLR = reload;
    for (uint32_t n = 0; n < 100000u && IWDG->SR != 0u; n++) {
        /* PVU/RVU: the new values are being moved into the LSI domain */
    }
    IWDG->KR = IWDG_KEY_RELOAD;
}

void stm32_iwdg_kick(void)
{
    IWDG->KR = IWDG_KEY_RELOAD;
}

static char hex_digit(uint32_t v)
{
    v &= 0xFu;
    return (char)(v < 10u ? '0' + v : 'A' + (v - 10u));
}

void stm32_device_id(char out[16])
{
    const volatile uint32_t *uid = (const volatile uint32_t *)STM32_UID_BASE;
    /* The 96 bits carry the die's wafer coordinates, wafer number and lot number (RM0316 34.1);
     * fold them into 48 bits for a printable id. Unique enough to tell boards apart, not a
     * cryptographic identity. */
    const uint32_t hi = uid[0] ^ uid[2];
    const uint32_t lo = uid[1] & 0xFFFFu;
    out[0] = 'F';
    out[1] = '3';
    out[2] = '-';
    for (int i = 0; i < 8; i++) {
        out[3 + i] = hex_digit(hi >> (28 - 4 * i));
    }
    for (int i = 0; i < 4; i++) {
        out[11 + i] = hex_digit(lo >> (12 - 4 * i));
    }
    out[15] = '\0';
}
