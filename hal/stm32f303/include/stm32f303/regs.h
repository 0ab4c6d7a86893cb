/*
 * STM32F303xC register definitions: only what this board support uses, written in the project
 * (Debian ships no CMSIS and no ST device headers). Addresses, offsets and bit positions follow
 * ST's RM0316 (STM32F303xB/C reference manual) and the ARMv7-M architecture reference manual;
 * the interrupt numbers were cross-checked against the STM32F3 table used by Zephyr
 * (soc/arm/st_stm32/stm32f3/soc_irq.h). Not checked on silicon here: no board attached.
 *
 * Style: one struct per peripheral, members in register order, reserved gaps named. Every
 * register is a volatile uint32_t; the SPI data register also gets an 8-bit access macro because
 * the F3 SPI packs two frames into a 16-bit access (see SPI_DR8).
 */
#ifndef IBB_STM32F303_REGS_H
#define IBB_STM32F303_REGS_H

#include <stdint.h>

#define STM32_REG volatile uint32_t

/* ---------------------------------------------------------------- Cortex-M4 core ------------ */
typedef struct {
    STM32_REG CPUID, ICSR, VTOR, AIRCR, SCR, CCR;
    volatile uint8_t SHPR[12];
    STM32_REG SHCSR, CFSR, HFSR, DFSR, MMFAR, BFAR, AFSR;
} stm32_scb_t;
#define SCB ((stm32_scb_t *)0xE000ED00u)
#define SCB_CPACR (*(STM32_REG *)0xE000ED88u)
#define SCB_CPACR_CP10_CP11_FULL (0xFu << 20)
#define SCB_AIRCR_VECTKEY (0x05FAu << 16)
#define SCB_AIRCR_SYSRESETREQ (1u << 2)
#define SCB_CCR_DIV_0_TRP (1u << 4)
#define SCB_SHCSR_USGFAULTENA (1u << 18)
#define SCB_SHCSR_BUSFAULTENA (1u << 17)
#define SCB_SHCSR_MEMFAULTENA (1u << 16)

typedef struct {
    STM32_REG ISER[8];
    uint32_t reserved0[24];
    STM32_REG ICER[8];
    uint32_t reserved1[24];
    STM32_REG ISPR[8];
    uint32_t reserved2[24];
    STM32_REG ICPR[8];
    uint32_t reserved3[24];
    STM32_REG IABR[8];
    uint32_t reserved4[56];
    volatile uint8_t IP[240];
} stm32_nvic_t;
#define NVIC ((stm32_nvic_t *)0xE000E100u)
#define NVIC_PRIO_BITS 4u /* STM32F3: priority in the upper nibble of each IP byte */

/* Debug MCU: freeze the watchdog and TIM2 while the core is halted by a debugger. */
#define DBGMCU_APB1_FZ (*(STM32_REG *)0xE0042008u)
#define DBGMCU_APB1_FZ_TIM2 (1u << 0)
#define DBGMCU_APB1_FZ_IWDG (1u << 12)

/* Device electronic signature (RM0316 section 34). */
#define STM32_UID_BASE 0x1FFFF7ACu      /* 96-bit unique ID, three words */
#define STM32_FLASH_SIZE_KB (*(volatile uint16_t *)0x1FFFF7CCu)

/* Interrupt numbers (position in the vector table after the 16 system exceptions). */
enum stm32_irqn {
    STM32_IRQ_TIM2 = 28,
    STM32_IRQ_I2C1_EV = 31,
    STM32_IRQ_I2C1_ER = 32,
    STM32_IRQ_SPI1 = 35,
    STM32_IRQ_USART1 = 37,
    STM32_IRQ_USART2 = 38,
    STM32_IRQ_USART3 = 39,
    STM32_IRQ_FPU = 81,
    STM32_IRQ_COUNT = 82
};

/* ---------------------------------------------------------------- RCC ------------------------ */
typedef struct {
    STM32_REG CR, CFGR, CIR, APB2RSTR, APB1RSTR, AHBENR, APB2ENR, APB1ENR, BDCR, CSR, AHBRSTR, CFGR2, CFGR3;
} stm32_rcc_t;
#define RCC ((stm32_rcc_t *)0x40021000u)

#define RCC_CR_HSION (1u << 0)
#define RCC_CR_HSIRDY (1u << 1)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_HSEBYP (1u << 18)
#define RCC_CR_CSSON (1u << 19)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)

#define RCC_CFGR_SW_MASK (3u << 0)
#define RCC_CFGR_SW_HSI (0u << 0)
#define RCC_CFGR_SW_PLL (2u << 0)
#define RCC_CFGR_SWS_MASK (3u << 2)
#define RCC_CFGR_SWS_PLL (2u << 2)
#define RCC_CFGR_HPRE_MASK (0xFu << 4)   /* 0: AHB = SYSCLK */
#define RCC_CFGR_PPRE1_MASK (7u << 8)
#define RCC_CFGR_PPRE1_DIV2 (4u << 8)
#define RCC_CFGR_PPRE2_MASK (7u << 11)   /* 0: APB2 = AHB */
#define RCC_CFGR_PLLSRC_HSE_PREDIV (1u << 16) /* 0: HSI/2 */
#define RCC_CFGR_PLLXTPRE (1u << 17)
#define RCC_CFGR_PLLMUL_MASK (0xFu << 18)
#define RCC_CFGR_PLLMUL(x) ((uint32_t)((x) - 2u) << 18) /* x2 .. x16 */
#define RCC_CFGR2_PREDIV_MASK (0xFu << 0) /* 0: /1 */

#define RCC_CFGR3_USART1SW_MASK (3u << 0)
#define RCC_CFGR3_USART1SW_SYSCLK (1u << 0)
#define RCC_CFGR3_I2C1SW_SYSCLK (1u << 4) /* 0: HSI (8 MHz), what this board uses */
#define RCC_CFGR3_USART2SW_MASK (3u << 16) /* 0: PCLK1 */

#define RCC_AHBENR_FLITF (1u << 4)
#define RCC_AHBENR_GPIOA (1u << 17)
#define RCC_AHBENR_GPIOB (1u << 18)
#define RCC_AHBENR_GPIOC (1u << 19)
#define RCC_AHBENR_GPIOD (1u << 20)
#define RCC_AHBENR_GPIOE (1u << 21)
#define RCC_AHBENR_ADC12 (1u << 28)

#define RCC_APB2_SYSCFG (1u << 0)
#define RCC_APB2_SPI1 (1u << 12)
#define RCC_APB2_USART1 (1u << 14)

#define RCC_APB1_TIM2 (1u << 0)
#define RCC_APB1_USART2 (1u << 17)
#define RCC_APB1_USART3 (1u << 18)
#define RCC_APB1_I2C1 (1u << 21)
#define RCC_APB1_PWR (1u << 28)

/* RCC_CSR reset flags (cleared by RMVF). */
#define RCC_CSR_RMVF (1u << 24)
#define RCC_CSR_OBLRSTF (1u << 25)
#define RCC_CSR_PINRSTF (1u << 26)
#define RCC_CSR_PORRSTF (1u << 27)
#define RCC_CSR_SFTRSTF (1u << 28)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_WWDGRSTF (1u << 30)
#define RCC_CSR_LPWRRSTF (1u << 31)

/* ---------------------------------------------------------------- Flash interface ------------ */
typedef struct {
    STM32_REG ACR, KEYR, OPTKEYR, SR, CR, AR;
    uint32_t reserved0;
    STM32_REG OBR, WRPR;
} stm32_flash_t;
#define FLASH ((stm32_flash_t *)0x40022000u)
#define FLASH_ACR_LATENCY_MASK (7u << 0)
#define FLASH_ACR_LATENCY_2WS (2u << 0) /* 48 < SYSCLK <= 72 MHz */
#define FLASH_ACR_PRFTBE (1u << 4)
#define FLASH_KEY1 0x45670123u
#define FLASH_KEY2 0xCDEF89ABu
#define FLASH_SR_BSY (1u << 0)
#define FLASH_SR_PGERR (1u << 2)
#define FLASH_SR_WRPRTERR (1u << 4)
#define FLASH_SR_EOP (1u << 5)
#define FLASH_CR_PG (1u << 0)
#define FLASH_CR_PER (1u << 1)
#define FLASH_CR_STRT (1u << 6)
#define FLASH_CR_LOCK (1u << 7)
#define FLASH_PAGE_SIZE 2048u

/* ---------------------------------------------------------------- GPIO ----------------------- */
typedef struct {
    STM32_REG MODER, OTYPER, OSPEEDR, PUPDR, IDR, ODR, BSRR, LCKR;
    STM32_REG AFR[2];
    STM32_REG BRR;
} stm32_gpio_t;
#define GPIOA ((stm32_gpio_t *)0x48000000u)
#define GPIOB ((stm32_gpio_t *)0x48000400u)
#define GPIOC ((stm32_gpio_t *)0x48000800u)
#define GPIOD ((stm32_gpio_t *)0x48000C00u)
#define GPIOE ((stm32_gpio_t *)0x48001000u)
/* The RCC_AHBENR clock-enable bit of a GPIO port: the ports are 1 KB apart from GPIOA and their
 * bits consecutive from RCC_AHBENR_GPIOA (RM0316 3.2.2, 9.4.6). */
static inline uint32_t stm32_gpio_enable_bit(const stm32_gpio_t *port)
{
    return RCC_AHBENR_GPIOA << (((uintptr_t)port - (uintptr_t)GPIOA) >> 10);
}
#define GPIO_MODE_INPUT 0u
#define GPIO_MODE_OUTPUT 1u
#define GPIO_MODE_AF 2u
#define GPIO_MODE_ANALOG 3u
#define GPIO_PULL_NONE 0u
#define GPIO_PULL_UP 1u
#define GPIO_PULL_DOWN 2u
#define GPIO_SPEED_HIGH 3u

/* ---------------------------------------------------------------- TIM2 (32-bit) -------------- */
typedef struct {
    STM32_REG CR1, CR2, SMCR, DIER, SR, EGR, CCMR1, CCMR2, CCER, CNT, PSC, ARR, RCR;
    STM32_REG CCR1, CCR2, CCR3, CCR4, BDTR, DCR, DMAR;
} stm32_tim_t;
#define TIM2 ((stm32_tim_t *)0x40000000u)
#define TIM_CR1_CEN (1u << 0)
#define TIM_CR1_URS (1u << 2)
#define TIM_DIER_CC1IE (1u << 1)
#define TIM_SR_UIF (1u << 0)
#define TIM_SR_CC1IF (1u << 1)
#define TIM_EGR_UG (1u << 0)

/* ---------------------------------------------------------------- I2C (v2, TIMINGR) ---------- */
typedef struct {
    STM32_REG CR1, CR2, OAR1, OAR2, TIMINGR, TIMEOUTR, ISR, ICR, PECR, RXDR, TXDR;
} stm32_i2c_t;
#define I2C1 ((stm32_i2c_t *)0x40005400u)
#define I2C_CR1_PE (1u << 0)
#define I2C_CR1_ANFOFF (1u << 12)
#define I2C_CR2_SADD_SHIFT 0u
#define I2C_CR2_RD_WRN (1u << 10)
#define I2C_CR2_START (1u << 13)
#define I2C_CR2_STOP (1u << 14)
#define I2C_CR2_NBYTES_SHIFT 16u
#define I2C_CR2_AUTOEND (1u << 25)
#define I2C_ISR_TXE (1u << 0)
#define I2C_ISR_TXIS (1u << 1)
#define I2C_ISR_RXNE (1u << 2)
#define I2C_ISR_NACKF (1u << 4)
#define I2C_ISR_STOPF (1u << 5)
#define I2C_ISR_TC (1u << 6)
#define I2C_ISR_BERR (1u << 8)
#define I2C_ISR_ARLO (1u << 9)
#define I2C_ISR_OVR (1u << 10)
#define I2C_ISR_BUSY (1u << 15)
#define I2C_ICR_ALL 0x3F38u /* ADDRCF NACKCF STOPCF BERRCF ARLOCF OVRCF PECCF TIMOUTCF ALERTCF */

/* ---------------------------------------------------------------- SPI ------------------------ */
typedef struct {
    STM32_REG CR1, CR2, SR, DR, CRCPR, RXCRCR, TXCRCR, I2SCFGR, I2SPR;
} stm32_spi_t;
#define SPI1 ((stm32_spi_t *)0x40013000u)
#define SPI_CR1_CPHA (1u << 0)
#define SPI_CR1_CPOL (1u << 1)
#define SPI_CR1_MSTR (1u << 2)
#define SPI_CR1_BR(x) ((uint32_t)(x) << 3) /* fPCLK / 2^(x+1) */
#define SPI_CR1_SPE (1u << 6)
#define SPI_CR1_SSI (1u << 8)
#define SPI_CR1_SSM (1u << 9)
#define SPI_CR2_DS_8BIT (7u << 8)
#define SPI_CR2_FRXTH (1u << 12) /* RXNE at 8 bits in the FIFO: required for 8-bit frames */
#define SPI_SR_RXNE (1u << 0)
#define SPI_SR_TXE (1u << 1)
#define SPI_SR_OVR (1u << 6)
#define SPI_SR_BSY (1u << 7)
#define SPI_DR8(spi) (*(volatile uint8_t *)&(spi)->DR)

/* ---------------------------------------------------------------- USART (v2, ISR/ICR) -------- */
typedef struct {
    STM32_REG CR1, CR2, CR3, BRR, GTPR, RTOR, RQR, ISR, ICR, RDR, TDR;
} stm32_usart_t;
#define USART1 ((stm32_usart_t *)0x40013800u)
#define USART2 ((stm32_usart_t *)0x40004400u)
#define USART3 ((stm32_usart_t *)0x40004800u)
#define USART_CR1_UE (1u << 0)
#define USART_CR1_RE (1u << 2)
#define USART_CR1_TE (1u << 3)
#define USART_CR1_RXNEIE (1u << 5)
#define USART_CR1_TXEIE (1u << 7)
#define USART_CR3_EIE (1u << 0)
#define USART_ISR_PE (1u << 0)
#define USART_ISR_FE (1u << 1)
#define USART_ISR_NF (1u << 2)
#define USART_ISR_ORE (1u << 3)
#define USART_ISR_RXNE (1u << 5)
#define USART_ISR_TC (1u << 6)
#define USART_ISR_TXE (1u << 7)
#define USART_ICR_PECF (1u << 0)
#define USART_ICR_FECF (1u << 1)
#define USART_ICR_NCF (1u << 2)
#define USART_ICR_ORECF (1u << 3)

/* ---------------------------------------------------------------- IWDG ----------------------- */
typedef struct {
    STM32_REG KR, PR, RLR, SR, WINR;
} stm32_iwdg_t;
#define IWDG ((stm32_iwdg_t *)0x40003000u)
#define IWDG_KEY_RELOAD 0xAAAAu
#define IWDG_KEY_UNLOCK 0x5555u
#define IWDG_KEY_START 0xCCCCu

/* ---------------------------------------------------------------- ADC1 (RM0316 15.6) -------- */
typedef struct {
    STM32_REG ISR, IER, CR, CFGR, RESERVED0, SMPR1, SMPR2, RESERVED1, TR1, TR2, TR3, RESERVED2;
    STM32_REG SQR1, SQR2, SQR3, SQR4, DR;
} stm32_adc_t;
#define ADC1 ((stm32_adc_t *)0x50000000u)
#define ADC12_CCR (*(STM32_REG *)0x50000308u) /* ADC1/ADC2 common control register */
#define ADC_ISR_ADRDY (1u << 0)
#define ADC_ISR_EOC (1u << 2)
#define ADC_ISR_OVR (1u << 4)
#define ADC_CR_ADEN (1u << 0)
#define ADC_CR_ADSTART (1u << 2)
#define ADC_CR_ADVREGEN_MASK (3u << 28)
#define ADC_CR_ADVREGEN_ON (1u << 28)
#define ADC_CR_ADCALDIF (1u << 30)
#define ADC_CR_ADCAL (1u << 31)
#define ADC_CFGR_OVRMOD (1u << 12)
#define ADC_SMPR2_SMP16_SHIFT 18u        /* sampling time of channel 16 (temperature sensor) */
#define ADC_SQR1_SQ1_SHIFT 6u
#define ADC12_CCR_CKMODE_HCLK_DIV2 (2u << 16)
#define ADC12_CCR_CKMODE_MASK (3u << 16)
#define ADC12_CCR_TSEN (1u << 23)
#define ADC_CH_TEMPSENSOR 16u

/* ---------------------------------------------------------------- intrinsics ----------------- */
static inline void stm32_dsb(void) { __asm__ volatile("dsb" ::: "memory"); }
static inline void stm32_isb(void) { __asm__ volatile("isb" ::: "memory"); }
static inline void stm32_wfi(void) { __asm__ volatile("wfi" ::: "memory"); }
static inline void stm32_irq_enable(void) { __asm__ volatile("cpsie i" ::: "memory"); }
static inline void stm32_irq_disable(void) { __asm__ volatile("cpsid i" ::: "memory"); }
static inline uint32_t stm32_irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask)::"memory");
    return primask;
}
static inline void stm32_irq_restore(uint32_t primask)
{
    __asm__ volatile("msr primask, %0" ::"r"(primask) : "memory");
}
static inline uint32_t stm32_get_msp(void)
{
    uint32_t sp;
    __asm__ volatile("mrs %0, msp" : "=r"(sp));
    return sp;
}
static inline void stm32_nvic_enable(enum stm32_irqn irq, uint8_t prio)
{
    NVIC->IP[irq] = (uint8_t)(prio << (8u - NVIC_PRIO_BITS));
    NVIC->ISER[(uint32_t)irq >> 5] = 1u << ((uint32_t)irq & 31u);
}

#endif /* IBB_STM32F303_REGS_H */
